"""The checks every stage makes on the numbers it is given, in one place."""
from __future__ import annotations

import math

import numpy as np

from olident.errors import ParameterError, shown


def is_number(v) -> bool:
    """A real number (numpy's too), and not a bool (``True`` is no mass)."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _finite(v) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:     # an int beyond a float's range (10**400): no physical value
        return False


def positive(name: str, v):
    """``v`` unchanged when it is None or a finite number > 0; otherwise a ParameterError naming ``name``."""
    if v is not None and not (is_number(v) and _finite(v) and v > 0):
        raise ParameterError(f"{name} must be a positive number (finite, > 0), not {shown(v)}")
    return v


def within(name: str, v, lo: float, hi: float, unit: str):
    """``v`` unchanged when None or a finite number in [lo, hi]; otherwise a ParameterError naming
    ``name`` and the physical range (a value a lab cannot mean, 1e308 kg, is refused, not computed
    into an overflow that blanks the results)."""
    positive(name, v)
    if v is not None and not lo <= v <= hi:
        raise ParameterError(f"{name} must lie between {lo:g} and {hi:g} {unit}, not {float(v):.6g}")
    return v
