"""Joint trajectories as exact piecewise polynomials: cubic plans, constant-velocity segments and
input-shaped plans (docs/model.md §2, §6). Positions, rates and accelerations come from the polynomials
themselves (never from differencing samples), and the velocity steps of constant-velocity segments
are listed as kinks so the line model can treat them as impulses."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PPoly

FAR = 1e6  # s: the trajectory holds still before its start and after its end


def _ppoly(breaks, coeffs_per_piece) -> PPoly:
    """PPoly from cubic coefficients per piece (highest power first, local variable t − break)."""
    return PPoly(np.array(coeffs_per_piece, float).T, np.asarray(breaks, float))


def cubic_path(theta0: float, thetaf: float, T: float) -> PPoly:
    """θ0 + (θf − θ0)(3s² − 2s³), s = t/T, held before 0 and after T."""
    d = thetaf - theta0
    return _ppoly([-FAR, 0.0, T, FAR], [[0, 0, 0, theta0], [-2 * d / T ** 3, 3 * d / T ** 2, 0, theta0],
                                        [0, 0, 0, thetaf]])


def linear_path(times, values) -> PPoly:
    """Constant velocity between nodes (times[0] → values[0], …), held outside."""
    times = np.asarray(times, float)
    values = np.asarray(values, float)
    pieces = [[0, 0, 0, values[0]]]
    for i in range(times.size - 1):
        v = (values[i + 1] - values[i]) / (times[i + 1] - times[i])
        pieces.append([0, 0, v, values[i]])
    pieces.append([0, 0, 0, values[-1]])
    return _ppoly(np.concatenate([[-FAR], times, [FAR]]), pieces)


@dataclass(frozen=True)
class JointPath:
    """Σ_i w_i·p(t − d_i): one polynomial path, or its input-shaped version."""
    path: PPoly
    terms: tuple[tuple[float, float], ...] = ((1.0, 0.0),)   # (weight, delay)

    def __call__(self, t, nu: int = 0):
        t = np.asarray(t, float)
        p = self.path if nu == 0 else self.path.derivative(nu)
        return sum(w * p(t - d) for w, d in self.terms)

    def kinks(self) -> list[tuple[float, float]]:
        """(time, jump of the rate) at every velocity step."""
        out = []
        for i in range(self.path.x.size - 2):
            b = float(self.path.x[i + 1])
            # the two neighbouring pieces evaluated at the break itself: exact for polynomials
            left = np.polyval(np.polyder(self.path.c[:, i]), b - self.path.x[i])
            right = np.polyval(np.polyder(self.path.c[:, i + 1]), 0.0)
            jump = float(right - left)
            if abs(jump) > 1e-12:
                for w, d in self.terms:
                    out.append((float(b + d), w * jump))
        return out


@dataclass(frozen=True)
class Plan:
    """A two-joint plan: θ2(t), θ3(t) in rad, moving over [0, duration]."""
    name: str
    theta2: JointPath
    theta3: JointPath
    duration: float
    notes: dict = field(default_factory=dict)

    def state(self, t):
        """θ, θ̇, θ̈ of both joints (six arrays) at times t."""
        return (self.theta2(t), self.theta3(t), self.theta2(t, 1), self.theta3(t, 1),
                self.theta2(t, 2), self.theta3(t, 2))

    def kinks(self) -> list[tuple[float, float, float]]:
        """(time, Δθ̇2, Δθ̇3) of every velocity step, steps at one instant merged."""
        merged: dict[float, list[float]] = {}
        for j, path in enumerate((self.theta2, self.theta3)):
            for tk, dv in path.kinks():
                key = round(tk, 12)
                merged.setdefault(key, [0.0, 0.0])[j] += dv
        return [(tk, v[0], v[1]) for tk, v in sorted(merged.items())]


def cubic_plan(start, end, T, name="original") -> Plan:
    return Plan(name, JointPath(cubic_path(start[0], end[0], T)), JointPath(cubic_path(start[1], end[1], T)), T)


def segments_plan(times, angles, name) -> Plan:
    """Constant-velocity segments through (θ2, θ3) nodes at ``times``."""
    a = np.asarray(angles, float)
    return Plan(name, JointPath(linear_path(times, a[:, 0])), JointPath(linear_path(times, a[:, 1])),
                float(times[-1]))


def shaper(kind: str, omega_n: float, zeta: float) -> tuple[tuple[float, float], ...]:
    """Zero-vibration shapers (Singer & Seering 1990): ((amplitude, time), …), amplitudes summing to 1."""
    wd = omega_n * np.sqrt(1 - zeta ** 2)
    Td = 2 * np.pi / wd
    K = float(np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2)))
    if kind == "zv":
        return ((1 / (1 + K), 0.0), (K / (1 + K), Td / 2))
    if kind == "zvd":
        s = (1 + K) ** 2
        return ((1 / s, 0.0), (2 * K / s, Td / 2), (K * K / s, Td))
    raise ValueError(f"unknown shaper {kind!r}")


def shaped(plan: Plan, impulses, name: str) -> Plan:
    """The plan convolved with a shaper's impulses: it ends later by the last impulse time."""
    terms2 = tuple((w * a, d + t) for a, t in impulses for w, d in plan.theta2.terms)
    terms3 = tuple((w * a, d + t) for a, t in impulses for w, d in plan.theta3.terms)
    return Plan(name, JointPath(plan.theta2.path, terms2), JointPath(plan.theta3.path, terms3),
                plan.duration + max(t for _, t in impulses), {"shaper": [list(i) for i in impulses]})


def plan_motion_end(t, theta2, theta3) -> float:
    """Where a plan stops changing, on its own t_s (plans from `simulate --out` hold the end pose
    after it); the last sample's time for a plan that never moves."""
    moving = np.flatnonzero((np.abs(np.diff(theta2)) > 1e-9) | (np.abs(np.diff(theta3)) > 1e-9))
    return float(t[moving[-1] + 1]) if moving.size else float(t[-1])
