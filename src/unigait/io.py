"""The plan directory: writers and readers of its files (the output contract in the README).

    DIR/plan.json        metadata: versions, robot, parameters, events, phases, footholds, solver, verification
    DIR/trajectory.csv   1 kHz samples plus a row at every event time
    DIR/solution.json    spline knots and coefficients (re-evaluates exactly)
    DIR/robot.urdf, DIR/robot.toml   the robot, copied, so the directory stands alone

Everything is written into a temporary sibling directory and moved into place at the end, so an
interrupted or failed run never leaves something that looks like a plan.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from unigait import __version__
from unigait.errors import UnigaitError
from unigait.robot import Robot
from unigait.robot.spec import SIDES

FORMAT = "unigait-plan"
FORMAT_VERSION = 1
SAMPLE_RATE = 1000.0  # [Hz]
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")


class PlanFileError(UnigaitError):
    """A plan directory or one of its files that is missing, truncated or not unigait's."""


def csv_columns(joint_names) -> list[str]:
    cols = ["t", "phase", "base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw"]
    for n in joint_names:
        cols += [f"q_{n}", f"dq_{n}", f"ddq_{n}", f"tau_{n}"]
    cols += ["zmp_x", "zmp_y", "com_x", "com_y", "com_z"]
    for side in SIDES:
        cols += [f"{side}_{k}" for k in WRENCH]
    return cols


def sample_times(t0: float, t1: float, events: dict[str, float]) -> np.ndarray:
    """1 kHz grid over [t0, t1] plus every event time (duplicates within 1 us merged)."""
    n = int(np.floor((t1 - t0) * SAMPLE_RATE + 1e-9))
    t = np.concatenate([t0 + np.arange(n + 1) / SAMPLE_RATE, list(events.values()), [t1]])
    t = np.sort(t)
    keep = np.concatenate([[True], np.diff(t) > 1e-6])
    return t[keep]


def write_trajectory(path: Path, joint_names, samples) -> None:
    """trajectory.csv: the header, then one row per sample (t to 1 us, the phase, every other
    value to 9 significant digits), as ``csv.writer`` writes them (CRLF line ends; phase names
    need no quoting).  The numbers of a row are formatted by one %-format call (a cyclic step's
    file 0.070 -> 0.018 s against a csv.writer row of f-strings, the same bytes)."""
    n = len(joint_names)
    joints = np.stack([samples.q, samples.dq, samples.ddq, samples.tau], axis=2).reshape(len(samples.t), 4 * n)
    values = np.hstack([samples.base_p, samples.base_quat, joints, samples.zmp, samples.com,
                        *[samples.wrench[side] for side in SIDES]])
    row = ",".join(["%.9g"] * values.shape[1])
    field = {ph: _csv_field(ph) for ph in set(samples.phase)}
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerow(csv_columns(joint_names))
        fh.writelines(f"{t:.6f},{field[ph]}," + row % tuple(v) + "\r\n"
                      for t, ph, v in zip(samples.t, samples.phase, values.tolist()))


def _csv_field(text: str) -> str:
    """``text`` as ``csv.writer`` writes a field (quoted where it holds a comma, quote or line end)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow([text])
    return buf.getvalue()


def read_trajectory(path: Path, joint_names) -> dict[str, np.ndarray]:
    """Columns by name (numeric arrays; 'phase' a list of str).  PlanFileError if the header is
    wrong, a row is short or a value is not a number.  A file with no quoted field (every file
    unigait writes) is split into lines and commas directly, the records ``csv.reader`` gives;
    any other goes through ``csv.reader``."""
    if not path.is_file():
        raise PlanFileError(f"{path}: trajectory file missing")
    cols = csv_columns(joint_names)
    with open(path, newline="") as fh:
        text = fh.read()
    lines = _plain_records(text)
    if lines is None:
        rows = list(csv.reader(io.StringIO(text, newline="")))
        head, body = (rows[0] if rows else None), rows[1:]
    else:
        head, body = (lines[0].split(",") if lines else None), lines[1:]
    if head != cols:
        raise PlanFileError(f"{path}: header does not match the plan's joints (expected {len(cols)} columns)")
    if not body:
        raise PlanFileError(f"{path}: no samples")
    for i, r in enumerate(body):
        n = len(r) if lines is None else (r.count(",") + 1 if r else 0)
        if n != len(cols):
            raise PlanFileError(f"{path}: row {i + 2} has {n} of {len(cols)} columns (truncated?)")
    m = len(cols) - 1  # the numbers of a row: all but the phase (column 1)
    if lines is None:
        phase, fields = [r[1] for r in body], [x for r in body for x in (r[0], *r[2:])]
    else:  # one string of the rows, split at every comma: the phases are every (m + 1)-th field
        fields = ",".join(body).split(",")
        phase = fields[1::m + 1]
        del fields[1::m + 1]
    try:  # every number at once (numpy parses the strings); a bad one is then found by column
        values = np.array(fields, dtype=float).reshape(len(body), m)
    except ValueError:
        for j, c in enumerate(cols):
            try:
                if c != "phase":
                    np.array(fields[j - (j > 1)::m], dtype=float)
            except ValueError:
                raise PlanFileError(f"{path}: column {c!r} holds a value that is not a number") from None
        raise
    data: dict[str, np.ndarray] = {}
    for j, c in enumerate(cols):
        data[c] = phase if c == "phase" else values[:, j - (j > 1)].copy()
    return data


#: Characters that make a file's records differ from its lines split at commas: csv's quote and
#: NUL, and the line breaks of ``str.splitlines`` that csv does not break at.
_NOT_PLAIN = '"\0\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029'


def _plain_records(text: str) -> list[str] | None:
    """The lines of ``text``, each a record of ``csv.reader`` whose fields are its comma-separated
    parts (an empty line an empty record), or None where that may not hold (a character of
    ``_NOT_PLAIN``, or a line longer than csv's field size limit)."""
    if any(ch in text for ch in _NOT_PLAIN):
        return None
    lines = text.splitlines()
    if lines and max(map(len, lines)) > csv.field_size_limit():
        return None
    return lines


def copy_robot(robot: Robot, dest: Path) -> dict:
    """robot.urdf and robot.toml (its urdf key pointing at the copy)."""
    shutil.copyfile(robot.urdf.path, dest / "robot.urdf")
    text = robot.spec_path.read_text()
    text, n = re.subn(r'^(\s*urdf\s*=\s*)".*?"', r'\1"robot.urdf"', text, count=1, flags=re.M)
    if n != 1:
        raise PlanFileError(f"{robot.spec_path}: cannot find its urdf = \"...\" line to rewrite")
    (dest / "robot.toml").write_text(text)
    return {"urdf": "robot.urdf", "spec": "robot.toml"}


def robot_section(robot: Robot) -> dict:
    return {
        "name": robot.name,
        "joint_names": list(robot.joint_names),
        "total_mass": robot.total_mass,
        "mirror_index": robot.mirror_index.tolist(),
        "mirror_sign": robot.mirror_sign.tolist(),
        "feet": {
            side: {
                "link": robot.legs[side].foot_link,
                "joints": list(robot.legs[side].joints),
                "sole": {"center": robot.legs[side].sole.center.tolist(), "R": robot.legs[side].sole.R.tolist(),
                         "length": robot.legs[side].sole.length, "width": robot.legs[side].sole.width},
            }
            for side in SIDES
        },
    }


def write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=1, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def read_plan(directory: Path) -> dict:
    directory = Path(directory)
    if not directory.is_dir():
        raise PlanFileError(f"{directory}: not a directory")
    path = directory / "plan.json"
    if not path.is_file():
        raise PlanFileError(f"{directory}: not a plan directory (no plan.json)")
    try:
        plan = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc})") from None
    if plan.get("format") != FORMAT:
        raise PlanFileError(f"{path}: not a unigait plan (format {plan.get('format')!r})")
    return plan


@contextmanager
def staged_directory(out: Path):
    """Yield a fresh temporary directory next to ``out``; on success it replaces ``out``
    atomically (an old plan there is removed only after the new one is in place)."""
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


__all__ = ["FORMAT", "FORMAT_VERSION", "PlanFileError", "csv_columns", "sample_times", "write_trajectory",
           "read_trajectory", "copy_robot", "robot_section", "write_json", "read_plan", "staged_directory",
           "__version__"]
