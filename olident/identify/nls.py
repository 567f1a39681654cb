"""Nonlinear least squares of the damped-cosine model with lmfit, and its robust start.

The start comes from the matrix pencil on a block-averaged uniform copy of the window and from the
periodogram peak; when they disagree both are fitted and the lower cost wins, which guards
against the local minima that the cost has every 2π/T in frequency.
"""
from __future__ import annotations

from dataclasses import dataclass

import lmfit
import numpy as np

from . import decay, spectral


@dataclass(frozen=True)
class NLSFit:
    theta: np.ndarray        # decay.model parameters at the optimum
    cov: np.ndarray          # their covariance, scaled by the reduced chi-square
    sigma: float             # residual sd (dof-corrected), in the signal's unit
    success: bool
    nfev: int


def _params(theta: np.ndarray) -> lmfit.Parameters:
    p = lmfit.Parameters()
    for m in range(decay.n_modes(theta)):
        a, b, alpha, w = theta[4 * m:4 * m + 4]
        p.add(f"a{m}", value=a)
        p.add(f"b{m}", value=b)
        p.add(f"alpha{m}", value=alpha)
        p.add(f"omega{m}", value=w, min=0.0)
    p.add("offset", value=theta[-1])
    return p


def _vector(p: lmfit.Parameters) -> np.ndarray:
    return np.array([par.value for par in p.values()])


def fit_theta(tau: np.ndarray, y: np.ndarray, theta0: np.ndarray, fixed_offset: bool = False) -> NLSFit:
    """Levenberg–Marquardt (MINPACK through lmfit) from ``theta0`` with the analytic Jacobian."""
    params = _params(theta0)
    if fixed_offset:
        params["offset"].vary = False
    free = np.array([par.vary for par in params.values()])
    if tau.size <= free.sum():
        raise ValueError(f"{tau.size} samples cannot fix {int(free.sum())} parameters")

    def resid(p):
        return decay.model(tau, _vector(p)) - y

    def jac(p):
        return decay.jacobian(tau, _vector(p))[:, free]

    out = lmfit.minimize(resid, params, method="leastsq", Dfun=jac, col_deriv=0)
    theta = _vector(out.params)
    nfree = int(free.sum())
    dof = max(tau.size - nfree, 1)
    chi2 = float(np.sum(out.residual ** 2))
    full = np.zeros((theta.size, theta.size))
    if out.covar is not None:
        full[np.ix_(free, free)] = out.covar
    else:  # fall back to the Gauss-Newton covariance
        J = decay.jacobian(tau, theta)[:, free]
        full[np.ix_(free, free)] = np.linalg.pinv(J.T @ J) * chi2 / dof
    return NLSFit(theta, full, float(np.sqrt(chi2 / dof)), bool(out.success), int(out.nfev))


def initial_poles(tau: np.ndarray, y: np.ndarray, modes: int = 1,
                  f_hint: float | None = None) -> list[list[tuple[float, float]]]:
    """Candidate pole sets [(alpha, omega), …] for the start of the fit, best guess first."""
    tu, yu, dt = spectral.uniform(tau, y)
    f_pg = spectral.dominant_frequency(yu, dt) if f_hint is None else f_hint
    # Block-average to about 400 points but keep ≥ 8 samples per cycle of the dominant line.
    q = 1
    if np.isfinite(f_pg) and f_pg > 0:
        q = int(max(1, min(yu.size // 400, np.floor(1.0 / (8 * f_pg * dt)))))
    yd, dtd = spectral.decimate_block(yu - np.median(yu), dt, q)
    mp = spectral.matrix_pencil(yd, dtd, order=2 * modes + 5)
    mp = [(max(a, 0.0), w) for a, w, _ in mp if a > -0.5 * w]
    cands = []
    if len(mp) >= modes:
        cands.append(mp[:modes])
    if np.isfinite(f_pg) and f_pg > 0:
        alpha0 = mp[0][0] if mp else 0.02 * 2 * np.pi * f_pg
        first = [(alpha0, 2 * np.pi * f_pg)]
        if modes > 1:
            first += [p for p in mp if abs(p[1] - 2 * np.pi * f_pg) > 0.1 * 2 * np.pi * f_pg][:modes - 1]
        if len(first) == modes and (not cands or abs(cands[0][0][1] - first[0][1]) > 0.02 * first[0][1]):
            cands.append(first)
    return cands


def fit_decay(tau: np.ndarray, y: np.ndarray, modes: int = 1, f_hint: float | None = None,
              start: np.ndarray | None = None) -> NLSFit:
    """Fit ``modes`` damped cosines plus an offset; the main mode is kept first in ``theta``."""
    if start is not None:
        starts = [start]
    else:
        starts = [decay.linear_amplitudes(tau, y, poles) for poles in initial_poles(tau, y, modes, f_hint)]
    if not starts:
        raise ValueError("no oscillatory pole found to start the fit from")
    best = None
    for th0 in starts:
        try:
            fit = fit_theta(tau, y, th0)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if best is None or fit.sigma < best.sigma:
            best = fit
    if best is None:
        raise ValueError("the damped-cosine fit did not converge")
    return _order_modes(best)


def _order_modes(fit: NLSFit) -> NLSFit:
    """Largest-amplitude mode first; sign of ω made positive (a cosine is even in ω)."""
    m = decay.n_modes(fit.theta)
    if m == 1:
        return fit
    amps = [decay.amplitude(fit.theta, i) for i in range(m)]
    order = np.argsort(amps)[::-1]
    idx = np.concatenate([np.arange(4 * i, 4 * i + 4) for i in order] + [[fit.theta.size - 1]])
    return NLSFit(fit.theta[idx], fit.cov[np.ix_(idx, idx)], fit.sigma, fit.success, fit.nfev)
