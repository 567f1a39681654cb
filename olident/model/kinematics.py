"""Forward and inverse kinematics of the two-link forearm (docs/model.md §2)."""
from __future__ import annotations

import numpy as np


class Unreachable(ValueError):
    """The target lies outside the forearm's annulus of reach."""


def forward(theta2, theta3, l2: float, l3: float):
    """End position (x, y) in m for joint angles in rad (arrays broadcast)."""
    x = l2 * np.cos(theta2) + l3 * np.cos(theta2 + theta3)
    y = l2 * np.sin(theta2) + l3 * np.sin(theta2 + theta3)
    return x, y


def end_velocity(theta2, theta3, dtheta2, dtheta3, l2, l3):
    """(ẋ, ẏ) of the end from joint rates (the Jacobian applied)."""
    s2, s23 = np.sin(theta2), np.sin(theta2 + theta3)
    c2, c23 = np.cos(theta2), np.cos(theta2 + theta3)
    dx = -l2 * s2 * dtheta2 - l3 * s23 * (dtheta2 + dtheta3)
    dy = l2 * c2 * dtheta2 + l3 * c23 * (dtheta2 + dtheta3)
    return dx, dy


def inverse(x: float, y: float, l2: float, l3: float, near: tuple[float, float] | None = None):
    """Joint angles (θ2, θ3) reaching (x, y); of the two elbow branches, the one nearer ``near``.

    Raises ``Unreachable`` with the reach limits when no solution exists.
    """
    r2 = x * x + y * y
    c3 = (r2 - l2 * l2 - l3 * l3) / (2 * l2 * l3)
    if c3 > 1 + 1e-12 or c3 < -1 - 1e-12:
        r = np.sqrt(r2)
        raise Unreachable(f"target ({x * 1e3:.1f}, {y * 1e3:.1f}) mm is {r * 1e3:.1f} mm from joint 2; "
                          f"the forearm reaches {abs(l2 - l3) * 1e3:.1f}…{(l2 + l3) * 1e3:.1f} mm")
    c3 = float(np.clip(c3, -1.0, 1.0))
    sols = []
    for s in (1.0, -1.0):
        t3 = s * np.arccos(c3)
        t2 = np.arctan2(y, x) - np.arctan2(l3 * np.sin(t3), l2 + l3 * np.cos(t3))
        sols.append((float(t2), float(t3)))
    if near is None:
        return sols[0]

    def dist(sol):  # angular distance, wrapped
        return sum(abs((a - b + np.pi) % (2 * np.pi) - np.pi) for a, b in zip(sol, near))

    best = min(sols, key=dist)
    # unwrap onto the branch of ``near`` so the joint does not jump by 2π
    return tuple(float(near[i] + ((best[i] - near[i] + np.pi) % (2 * np.pi) - np.pi)) for i in range(2))
