"""Small pieces the sub-commands share."""
from __future__ import annotations

import tomllib
from pathlib import Path


def load_toml(path: Path, error: type[Exception], what: str = "file") -> dict:
    """Parse a TOML file, turning a missing or malformed one into ``error`` with a clear message."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
