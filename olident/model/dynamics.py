"""Rigid dynamics of the forearm with point masses at the link ends (docs/model.md §3).

Derived from T = ½m2·|v2|² + ½m3·|v3|² and U = g·(m2·y2 + m3·y3); the paper's printed Eq. (7) has
cos θ2 where cos θ3 belongs and a stray factor, so it is not used.
"""
from __future__ import annotations

import numpy as np

from olident.model.params import Arm


def torques(arm: Arm, th2, th3, dth2, dth3, ddth2, ddth3):
    """Joint torques (τ2, τ3) in N·m along a trajectory (arrays broadcast)."""
    m2, m3, l2, l3, g = arm.m2, arm.m3, arm.l2, arm.l3, arm.g
    c3, s3 = np.cos(th3), np.sin(th3)
    M11 = (m2 + m3) * l2 ** 2 + m3 * l3 ** 2 + 2 * m3 * l2 * l3 * c3
    M12 = m3 * l3 ** 2 + m3 * l2 * l3 * c3
    M22 = m3 * l3 ** 2
    h = m3 * l2 * l3 * s3
    grav3 = m3 * g * l3 * np.cos(th2 + th3)
    tau2 = M11 * ddth2 + M12 * ddth3 - h * (2 * dth2 * dth3 + dth3 ** 2) + (m2 + m3) * g * l2 * np.cos(th2) + grav3
    tau3 = M12 * ddth2 + M22 * ddth3 + h * dth2 ** 2 + grav3
    return tau2, tau3


def energy(arm: Arm, th2, th3, dth2, dth3):
    """Kinetic and potential energy (T, U) in J, for the power-balance check τ·θ̇ = d(T+U)/dt."""
    m2, m3, l2, l3, g = arm.m2, arm.m3, arm.l2, arm.l3, arm.g
    v2sq = (l2 * dth2) ** 2
    v3sq = (l2 * dth2) ** 2 + (l3 * (dth2 + dth3)) ** 2 + 2 * l2 * l3 * dth2 * (dth2 + dth3) * np.cos(th3)
    T = 0.5 * m2 * v2sq + 0.5 * m3 * v3sq
    U = g * (m2 * l2 * np.sin(th2) + m3 * (l2 * np.sin(th2) + l3 * np.sin(th2 + th3)))
    return T, U


def vertical_accelerations(arm: Arm, th2, th3, dth2, dth3, ddth2, ddth3):
    """ÿ of the point masses m2 and m3 relative to the base (docs/model.md §4, newton forcing)."""
    l2, l3 = arm.l2, arm.l3
    a2 = l2 * (np.cos(th2) * ddth2 - np.sin(th2) * dth2 ** 2)
    w = dth2 + dth3
    a3 = a2 + l3 * (np.cos(th2 + th3) * (ddth2 + ddth3) - np.sin(th2 + th3) * w ** 2)
    return a2, a3


def vertical_velocities(arm: Arm, th2, th3, dth2, dth3):
    """ẏ of m2 and m3 relative to the base."""
    v2 = arm.l2 * np.cos(th2) * dth2
    v3 = v2 + arm.l3 * np.cos(th2 + th3) * (dth2 + dth3)
    return v2, v3
