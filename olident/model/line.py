"""Response of the line, m·ÿ + c·ẏ + k·y = f(t) (docs/model.md §5), exactly and in O(N).

The input is taken as piecewise linear between uniform samples (first-order hold), which is exact
for linearly interpolated samples: the augmented system z' = [[A, B, 0], [0, 0, 1], [0, 0, 0]]·z,
z = (y, ẏ, f, ḟ), is integrated over one step by a matrix exponential (Van Loan), giving
x_(k+1) = Φ·x_k + G0·f_k + G1·f_(k+1). The recursion runs as a second-order IIR filter (scipy's
lfilter, in C); initial conditions and impulses (velocity steps) are added in closed form.
The paper's rectangle-rule Duhamel sum, O(N²), is kept only as a test oracle and benchmark baseline.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from scipy.signal import lfilter

from olident.model.params import Line


def free(t, line: Line, y0: float, v0: float):
    """Free response from y(0) = y0, ẏ(0) = v0 (the first term of Eq. 15), t ≥ 0."""
    a, wd = line.zeta * line.omega_n, line.omega_d
    return np.exp(-a * t) * (y0 * np.cos(wd * t) + (v0 + a * y0) / wd * np.sin(wd * t))


def impulse(t, line: Line, t_j: float, I: float):
    """Response to an impulse I (N·s) at t_j: I/(m·ωd)·e^(−ζωn(t−t_j))·sin ωd(t−t_j), zero before."""
    tau = np.asarray(t, float) - t_j
    a, wd = line.zeta * line.omega_n, line.omega_d
    out = I / (line.mass * wd) * np.exp(-a * np.clip(tau, 0, None)) * np.sin(wd * tau)
    return np.where(tau >= 0, out, 0.0)


def foh_matrices(line: Line, h: float):
    """Φ, G0, G1 of the exact one-step map for a linearly interpolated input over a step h."""
    A = np.array([[0.0, 1.0], [-line.k / line.mass, -line.c / line.mass]])
    M = np.zeros((4, 4))
    M[:2, :2] = A
    M[1, 2] = 1.0 / line.mass
    M[2, 3] = 1.0
    E = expm(M * h)
    Phi, E2, E3 = E[:2, :2], E[:2, 2], E[:2, 3]
    # input over the step: f_k + (f_(k+1) − f_k)·s/h  →  x_(k+1) = Φx_k + E2·f_k + E3·(f_(k+1) − f_k)/h
    G1 = E3 / h
    G0 = E2 - G1
    return Phi, G0, G1


def response(t: np.ndarray, f: np.ndarray, line: Line, y0: float = 0.0, v0: float = 0.0,
             impulses: list[tuple[float, float]] = ()) -> np.ndarray:
    """y(t) in m on a uniform grid ``t`` for force samples ``f`` (N), piecewise linear between them.

    Parameters
    ----------
    y0, v0 : state at t[0].
    impulses : (t_j, I_j) pairs, I in N·s, each a velocity step I/m of the line at t_j.
    """
    t = np.asarray(t, float)
    f = np.asarray(f, float)
    if t.size < 2:
        return np.full(t.size, y0)
    h = float(t[1] - t[0])
    if not np.allclose(np.diff(t), h, rtol=1e-9, atol=1e-12):
        raise ValueError("response() needs a uniform time grid")
    Phi, G0, G1 = foh_matrices(line, h)
    # w_k = x_k − G1·f_k obeys w_(k+1) = Φw_k + b·f_k with b = Φ·G1 + G0, a strictly proper filter.
    b = Phi @ G1 + G0
    num = [0.0, b[0], Phi[0, 1] * b[1] - Phi[1, 1] * b[0]]
    den = [1.0, -np.trace(Phi), np.linalg.det(Phi)]
    forced = lfilter(num, den, f)
    w0 = np.array([y0, v0]) - G1 * f[0]
    tau = t - t[0]
    y = free(tau, line, w0[0], w0[1]) + forced + G1[0] * f
    for t_j, I in impulses:
        y += impulse(t, line, t_j, I)
    return y


def response_naive(t: np.ndarray, f: np.ndarray, line: Line, y0: float = 0.0, v0: float = 0.0) -> np.ndarray:
    """The paper's Eq. (15) as a rectangle-rule convolution sum, O(N²). Oracle and baseline only."""
    t = np.asarray(t, float)
    h = float(t[1] - t[0])
    tau = t - t[0]
    a, wd = line.zeta * line.omega_n, line.omega_d
    kernel = np.exp(-a * tau) * np.sin(wd * tau) / (line.mass * wd)
    forced = np.convolve(f, kernel)[:t.size] * h
    return free(tau, line, y0, v0) + forced
