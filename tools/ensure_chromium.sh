#!/usr/bin/env bash
# Make sure headless Chromium is available for the report's browser test (tests/test_report.py).
# Installs Debian's `chromium` package (and a basic font) with apt-get when it is missing and we
# are root; otherwise says what is missing and leaves the decision to the test (it fails under CI).
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    exit 0
fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "ensure_chromium: chromium is not installed and this is not a root Debian shell;" \
         "install the 'chromium' package to run the report's browser test" >&2
    exit 0
fi
echo "ensure_chromium: installing Debian's chromium package" >&2
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null; }; then
    # not fatal here: the browser test itself fails under CI when chromium is missing
    echo "ensure_chromium: installing chromium failed" >&2
fi
