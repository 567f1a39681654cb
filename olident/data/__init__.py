"""The sample data that ships with olident: ``data/`` in the repository, ``olident/data/samples/``
once installed, so that every example runs from any folder.

- ``free-vibration/run1.csv … run5.csv``: five simulated free decays of the paper's bench (6.6 kg,
  k = 6468 N/m, c = 12.54 N·s/m), the IMU's vertical acceleration at 200 Hz;
- ``seismometer/Q1.txt …``: four real decays of a pendulum seismometer (MIT licence, see its
  ``SOURCE.md`` and ``LICENSE``);
- ``trajectory/STRATEGY-K/``: six simulated trajectory trials (Recording folders);
- ``formats/``: simulated records as other tools write them (a TDMS and a MAT file, a CSV with
  stamps in ms, a ten-minute monitoring log), one per ``olident fit --help`` example.

``path("free-vibration/run1.csv")`` is one of them, ``names()`` lists them and ``copy(dest)``
copies them all (``olident data --copy DIR``). README.md in this folder says how each was made.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from olident.errors import InputError, ParameterError

GROUPS = {"free-vibration": "simulated free decays of the paper's bench (6.6 kg, 200 Hz IMU)",
          "seismometer": "real pendulum-seismometer decays, 10 Hz (MIT licence)",
          "trajectory": "simulated trajectory trials, two per strategy (Recording folders)",
          "formats": "simulated records in other formats: TDMS, MAT, ms stamps, a long log, WitMotion captures"}
_NOT_SAMPLES = {"__init__.py", "__pycache__"}
RECORD_SUFFIXES = (".csv", ".txt", ".tdms", ".mat", ".bin")


def root() -> Path:
    """The folder the samples are in: the installed package's ``samples/`` (a real folder: a wheel
    is installed unpacked), or the repository's ``data/`` in a source checkout."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "samples", here.parents[1] / "data"):
        if (candidate / "free-vibration").is_dir():
            return candidate
    raise InputError(f"the sample data is missing: neither {here / 'samples'} nor {here.parents[1] / 'data'} "
                     "holds it (reinstall olident)")


def path(name: str) -> Path:
    """A sample file or folder by its name relative to the samples' folder, e.g.
    ``"free-vibration/run1.csv"`` or ``"trajectory/adjust2-1"``."""
    base = root()
    p = (base / str(name)).resolve()
    if base not in p.parents or not p.exists() or p.name in _NOT_SAMPLES:
        raise InputError(f"no sample data named {name!r} (olident data lists them, e.g. free-vibration/run1.csv)")
    return p


def names() -> list[str]:
    """Every record: the decay files and the trial folders (not their licence or notes)."""
    out = []
    for group in GROUPS:
        for p in sorted((root() / group).iterdir()):
            if p.is_dir() or p.suffix in RECORD_SUFFIXES:
                out.append(f"{group}/{p.name}")
    return out


def copy(dest: str | Path, overwrite: bool = False) -> Path:
    """Copy every sample into ``dest`` (made if need be) as ``dest/free-vibration/…`` and so on;
    a file already there is kept and the copy refused unless ``overwrite``."""
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise ParameterError(f"{dest} is a file, not a folder to copy the sample data into")
    sources = [p for p in sorted(root().rglob("*")) if p.is_file() and not set(p.relative_to(root()).parts) & _NOT_SAMPLES]
    clash = [str(dest / p.relative_to(root())) for p in sources if (dest / p.relative_to(root())).exists()]
    if clash and not overwrite:
        raise ParameterError(f"{clash[0]} exists ({len(clash)} of the {len(sources)} files are there already): "
                             "choose another folder, or --force to overwrite them")
    for p in sources:
        target = dest / p.relative_to(root())
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, target)
    return dest
