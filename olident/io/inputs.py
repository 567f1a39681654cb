"""The records a command was given: files as they are, folders searched, glob patterns expanded.

Light on purpose (no pandas, no scipy): ``olident fit`` expands its inputs, and starts its worker
processes, before it imports the fitting stage.
"""
from __future__ import annotations

from olident.errors import InputError
from olident.io.formats import FORMATS


def expand_inputs(items) -> list[str]:
    """Files as given; a Recording folder (it has run.json) as one record; any other folder as the
    record files inside it (any depth, sorted, hidden ones skipped); a glob pattern as its matches."""
    import glob
    from pathlib import Path

    suffixes = {e for exts in FORMATS.values() for e in exts}
    out: list[str] = []
    for item in items:
        s = str(item)
        p = Path(s)
        if not p.exists() and any(c in s for c in "*?["):
            matches = sorted(glob.glob(s, recursive=True))
            if not matches:
                raise InputError(f"{s}: the pattern matches no file")
            out += expand_inputs(matches)
        elif p.is_dir() and not (p / "run.json").exists():
            found = sorted(str(f) for f in p.rglob("*") if f.is_file() and f.suffix.lower() in suffixes
                           and not any(part.startswith(".") for part in f.relative_to(p).parts))
            recs = sorted({str(f.parent) for f in p.rglob("run.json")})
            inside = [f for f in found if not any(f.startswith(r + "/") for r in recs)]
            if not inside and not recs:
                raise InputError(f"{s}: a folder with no record file ({', '.join(sorted(suffixes))}) and no Recording")
            out += recs + inside
        else:
            out.append(s)
    return out
