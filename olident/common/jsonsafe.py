"""Plain, JSON-safe data from results: numpy scalars and arrays become numbers and lists, non-finite numbers become null (every JSON olident writes says so)."""
from __future__ import annotations

import json
import math

import numpy as np


def json_number(x):
    """JSON-safe float: NaN and infinities become None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def plain(obj):
    """Recursively turn numpy scalars/arrays and tuples into JSON-safe Python values."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [plain(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return json_number(obj)
    return obj


def json_text(doc, indent: int | None = None) -> str:
    """``doc`` (already JSON-safe: see ``plain``) as the JSON text every ``to_json`` returns:
    UTF-8 as it is, and no NaN (strict JSON; a NaN left in is a bug, and says so)."""
    return json.dumps(doc, indent=indent, ensure_ascii=False, allow_nan=False)
