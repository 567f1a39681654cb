"""Long spans (docs/model.md §7): the line as a simply supported beam under the robot's weight.

A concentrated load P at a = v·t on a span L with bending stiffness EI deflects the line, for
x ≤ a with b = L − a, by y = P·b·x·(L² − b² − x²)/(6·L·EI) (mirrored for x ≥ a); under the load
y = P·a²·b²/(3·L·EI). Self-weight q adds q·x·(L³ − 2Lx² + x³)/(24·EI). The paper's Eq. (17) is this
with garbled constants. EI is not given: calibrate it from a measured sag.
"""
from __future__ import annotations

import numpy as np


def deflection(x, a: float, L: float, EI: float, P: float, q: float = 0.0):
    """Downward deflection (m, positive down) at x of a span L under P at a (and self-weight q N/m)."""
    x = np.asarray(x, float)
    b = L - a
    left = P * b * x * (L ** 2 - b ** 2 - x ** 2) / (6 * L * EI)
    xr = L - x
    right = P * a * xr * (L ** 2 - a ** 2 - xr ** 2) / (6 * L * EI)
    y = np.where(x <= a, left, right)
    if q:
        y = y + q * x * (L ** 3 - 2 * L * x ** 2 + x ** 3) / (24 * EI)
    return y


def under_load(a, L: float, EI: float, P: float):
    """Deflection under the load itself, P·a²·b²/(3·L·EI)."""
    a = np.asarray(a, float)
    return P * a ** 2 * (L - a) ** 2 / (3 * L * EI)


def ei_from_sag(sag: float, L: float, P: float, a: float | None = None) -> float:
    """EI that gives the measured ``sag`` under P at a (mid-span by default)."""
    a = L / 2 if a is None else a
    return P * a ** 2 * (L - a) ** 2 / (3 * L * sag)


def stiffness_at(a: float, L: float, EI: float) -> float:
    """The line's stiffness under the robot at a: 3·L·EI/(a²·b²) (48·EI/L³ at mid-span)."""
    return 3 * L * EI / (a ** 2 * (L - a) ** 2)
