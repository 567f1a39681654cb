"""The JSON documents olident writes and reads: their names, and the one reader of each kind.

``olident.fit/1``       ``olident.FitResult.summary`` (one run), ``olident.FitSet.summary``
                        (the aggregate), the CLI's ``fit --json``
``olident.simulate/1``  ``olident.Simulation.summary``
``olident.analyze/1``   ``olident.Analysis.summary``
``olident.recording/1`` a Recording's ``run.json`` (written by the recorder)

docs/formats.md lists their fields.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from .errors import InputError

FIT = "olident.fit/1"
SIMULATE = "olident.simulate/1"
ANALYZE = "olident.analyze/1"
RECORDING = "olident.recording/1"
MAX_JSON_BYTES = 64 << 20   # the documents are kB to MB; refuse to parse a device file or a huge log


def load_json(path: str | Path, what: str = "JSON document"):
    """Parse a JSON file olident wrote, with a clear error for a missing, huge or malformed one."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    if p.stat().st_size > MAX_JSON_BYTES:
        raise InputError(f"{p}: {p.stat().st_size} bytes is too large for a {what}")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid JSON ({exc})") from None


def line_from_fit(doc_or_path) -> dict:
    """k, c and the mass from an ``olident.fit/1`` document (its aggregate when there are several runs).

    Parameters
    ----------
    doc_or_path : dict, list or path
        The parsed document, or the path of the JSON file ``olident fit --json`` wrote.

    Returns
    -------
    dict
        ``{"k": N/m, "c": N·s/m, "mass": kg, "source": str}``.
    """
    source = "fit document"
    doc = doc_or_path
    if isinstance(doc_or_path, (str, Path)):
        source = str(doc_or_path)
        doc = load_json(doc_or_path, "fit document")
    if isinstance(doc, list):
        aggs = [d for d in doc if isinstance(d, dict) and d.get("kind") == "aggregate"]
        runs = [d for d in doc if isinstance(d, dict) and d.get("kind") == "run"]
        doc = aggs[0] if aggs else (runs[0] if runs else None)
    if not isinstance(doc, dict) or doc.get("schema") != FIT:
        raise InputError(f"{source}: not the output of `olident fit --json` (schema {FIT})")
    params = doc.get("params") or {}
    try:
        k, c = float(params["k"]["value"]), float(params["c"]["value"])
        mass = doc.get("mass_kg")
        # k = m·ωn² gives the mass back when the document does not carry it
        mass = float(mass) if mass is not None else k / float(params["omega_n"]["value"]) ** 2
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        raise InputError(f"{source}: holds no k and c (fit with a mass, mass_kg)") from None
    for name, v in (("k", k), ("c", c), ("mass", mass)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{source}: {name} = {v!r} is not a positive number")
    return {"k": k, "c": c, "mass": mass, "source": source}
