"""Rig profiles: the TOML files that say which devices a bench has, where they are and its geometry.

Two are bundled with olident as package data, so they work from any folder: ``sim`` (the 2 m bench
simulated with fakes that speak the real protocols; no hardware) and ``bench-2m`` (the real 2 m bench:
a WT901WIFI, two RS485 lasers and two RMD motors on CAN). A lab starts its own from a copy::

    olident rigs --copy bench-2m my-rig.toml      # or rigs.copy("bench-2m", "my-rig.toml")

Everywhere a profile is asked for, a bare name (no ``/``, no ``.toml``) means a bundled profile and
anything else is a path.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from olident.errors import ProfileError
from olident.io.schemas import RIG_PROFILE, validate

DEFAULT = "sim"
MAX_BYTES = 1 << 20   # a profile is a few kB; refuse to parse anything huge (a device file, a log)


@dataclass(frozen=True)
class RigInfo:
    """One bundled profile: its name, its ``[rig] name`` and whether it is simulated."""
    name: str
    title: str
    simulated: bool


def _bundled() -> dict[str, resources.abc.Traversable]:
    return {f.name[:-5]: f for f in resources.files(__name__).iterdir() if f.name.endswith(".toml")}


def names() -> list[str]:
    """Names of the bundled profiles, sorted."""
    return sorted(_bundled())


def is_name(spec: str | Path) -> bool:
    """True when ``spec`` names a bundled profile rather than a file (no separator, no ``.toml``)."""
    s = str(spec)
    return "/" not in s and "\\" not in s and not s.endswith(".toml")


def text(spec: str | Path) -> tuple[str, str]:
    """The profile's TOML text and where it came from (``"bundled:sim"`` or the path)."""
    if is_name(spec):
        found = _bundled().get(str(spec))
        if found is None:
            raise ProfileError(f"no bundled rig profile {str(spec)!r}; bundled: {', '.join(names())} "
                               "(or give the path of a .toml file)")
        return found.read_text(encoding="utf-8"), f"bundled:{spec}"
    path = Path(spec)
    if not path.is_file():
        raise ProfileError(f"{path}: no such rig profile" + ("" if path.exists() else
                           f" (bundled profiles are named without .toml: {', '.join(names())})"))
    if path.stat().st_size > MAX_BYTES:
        raise ProfileError(f"{path}: {path.stat().st_size} bytes is too large for a rig profile")
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except (UnicodeDecodeError, OSError) as exc:
        raise ProfileError(f"{path}: cannot read the rig profile ({exc})") from None


def load(spec: str | Path = DEFAULT) -> dict:
    """Parse a rig profile (a bundled name or a path) into a dict.

    Parameters
    ----------
    spec : str or Path
        ``"sim"``, ``"bench-2m"`` or the path of a TOML file.

    Returns
    -------
    dict
        The profile's tables; ``profile["_source"]`` says where it came from.

    Raises
    ------
    ProfileError
        The profile does not exist, cannot be read or is not valid TOML.
    """
    body, source = text(spec)
    try:
        cfg = tomllib.loads(body)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{source}: not valid TOML ({exc})") from None
    validate(cfg, RIG_PROFILE, source, ProfileError)   # unknown keys, wrong types, ports, rates, lengths
    cfg["_source"] = source
    return cfg


def describe() -> list[RigInfo]:
    """Every bundled profile with its title, for ``olident rigs``."""
    out = []
    for name in names():
        rig = load(name).get("rig", {})
        out.append(RigInfo(name, str(rig.get("name", "")), bool(rig.get("simulated", False))))
    return out


def copy(name: str, dest: str | Path, *, overwrite: bool = False) -> Path:
    """Write an editable copy of bundled profile ``name`` to ``dest``.

    Raises
    ------
    ProfileError
        ``name`` is not bundled, or ``dest`` exists and ``overwrite`` is false.
    """
    body, _ = text(name) if is_name(name) else (None, None)
    if body is None:
        raise ProfileError(f"{name!r} is not the name of a bundled profile ({', '.join(names())})")
    dest = Path(dest)
    if dest.is_dir():
        dest = dest / f"{name}.toml"
    if dest.exists() and not overwrite:
        raise ProfileError(f"{dest} exists; choose another name or pass overwrite=True")
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_text(body, encoding="utf-8")
    except OSError as exc:
        raise ProfileError(f"{dest}: cannot write ({exc.strerror})") from None
    return dest


def dump(d: dict, prefix: str = "") -> str:
    """A profile dict as TOML text (tables, inline ``motors``, scalars); keys starting with _ are left out."""
    import json
    scalars, tables = [], []
    for k, v in d.items():
        if k.startswith("_"):
            continue
        if isinstance(v, dict) and k != "motors":
            tables.append((k, v))
        elif isinstance(v, dict):
            scalars.append(f"{k} = {{ " + ", ".join(f"{a} = {json.dumps(b)}" for a, b in v.items()) + " }")
        else:
            scalars.append(f"{k} = {json.dumps(v)}")
    text = "\n".join(scalars) + ("\n" if scalars else "")
    for k, v in tables:
        name = f"{prefix}{k}"
        text += f"\n[{name}]\n" + dump(v, name + ".")
    return text
