"""Rebuilding the end position in the bench experiment (docs/model.md §9, the paper's Figure 27).

Frame: origin at the forearm base's pitch pivot, X along the line, Y up, fixed to the ground (the
laser baffles are). u(a) = (cos a, sin a). Angles in rad, lengths in m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Geometry:
    l1: float
    l2: float
    l3: float
    l4: float
    L1: float
    L2: float
    theta4: float     # mounting angle of laser 1 (X), rad
    theta4p: float    # mounting angle of laser 2 (Y), rad

    @classmethod
    def from_run(cls, g: dict) -> "Geometry":
        """From run.json's ``rig.geometry`` (``l1_m`` …, ``theta4_deg``, ``theta4p_deg``)."""
        return cls(g["l1_m"], g["l2_m"], g["l3_m"], g["l4_m"], g["L1_m"], g["L2_m"],
                   np.radians(g["theta4_deg"]), np.radians(g["theta4p_deg"]))


def forearm_end(geo: Geometry, beta1, theta2, theta3):
    """E = l1·u(β1) + l2·u(β1+θ2) + l3·u(β1+θ2+θ3), with the base unmoved: (Ex, Ey)."""
    a1, a2, a3 = beta1, beta1 + theta2, beta1 + theta2 + theta3
    x = geo.l1 * np.cos(a1) + geo.l2 * np.cos(a2) + geo.l3 * np.cos(a3)
    y = geo.l1 * np.sin(a1) + geo.l2 * np.sin(a2) + geo.l3 * np.sin(a3)
    return x, y


def rebuilt_readings(geo: Geometry, beta1, theta2, theta3):
    """The laser readings (X2, Y2) the joint and pitch angles imply if the base does not move."""
    ex, ey = forearm_end(geo, beta1, theta2, theta3)
    a = beta1 + theta2 + theta3
    s1x = ex + geo.l4 * np.cos(a + geo.theta4)
    s2y = ey + geo.l4 * np.sin(a + geo.theta4p)
    return geo.L1 - s1x, geo.L2 - s2y


def measured_end(geo: Geometry, beta1, theta2, theta3, x2, y2):
    """The end position from the laser readings: Eₓ = (L1 − X2) − l4·cos(…+θ4), Eᵧ = (L2 − Y2) − l4·sin(…+θ4′)."""
    a = beta1 + theta2 + theta3
    return (geo.L1 - x2) - geo.l4 * np.cos(a + geo.theta4), (geo.L2 - y2) - geo.l4 * np.sin(a + geo.theta4p)


def base_motion(geo: Geometry, beta1, theta2, theta3, x2, y2):
    """Measured minus rebuilt, as motion of the base: (x_b, y_b) = rebuilt − measured readings."""
    rx, ry = rebuilt_readings(geo, beta1, theta2, theta3)
    return rx - x2, ry - y2


def desired_end(geo: Geometry, theta2_plan, theta3_plan):
    """The ideal rigid path of the original plan with a level, unmoving base: β1 = 0."""
    return forearm_end(geo, 0.0, theta2_plan, theta3_plan)
