"""Exceptions a user can act on.  The CLI turns them into a one-line message and exit status 2."""


class UnigaitError(Exception):
    """Base class of every error that is the user's input, not a bug in unigait."""


class RobotSpecError(UnigaitError):
    """A URDF or robot spec file that cannot describe a biped unigait can plan for."""


class ParameterError(UnigaitError):
    """A gait parameter outside its allowed range, or parameters that contradict each other."""


def read_toml(path, what: str, error: type[UnigaitError]) -> dict:
    """Parse a TOML file; ``error`` names the file when it is missing or malformed."""
    import tomllib
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise error(f"{what} not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None


def validation_message(err, where: str = "") -> str:
    """A pydantic ValidationError as lines 'where field.path: message (got value)'."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "parameters"
        got = f" (got {e['input']!r})" if "input" in e and not isinstance(e["input"], dict) else ""
        lines.append(f"{where}{loc}: {e['msg']}{got}")
    return "\n".join(lines)
