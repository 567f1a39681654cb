"""The free-decay signal model, its Jacobian and the Cramér–Rao bound.

Every derivative of a linear SDOF free decay is again a damped cosine with the same pole
s = -alpha ± i·omega_d (MODEL.md §8), so one model serves displacement and acceleration alike:

    y(τ) = Σ_m e^(−α_m τ) (a_m cos ω_m τ + b_m sin ω_m τ) + d,      τ = t − t_ref

which is A·e^(−ατ)·cos(ωτ + φ) + offset with A = √(a²+b²), φ = atan2(−b, a), written in (a, b)
because that form is linear in the amplitudes and well conditioned. Parameters are packed as
θ = [a1, b1, α1, ω1, a2, b2, α2, ω2, …, d].
"""
from __future__ import annotations

import numpy as np

N_PER_MODE = 4


def n_modes(theta: np.ndarray) -> int:
    return (len(theta) - 1) // N_PER_MODE


def model(tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Sum of damped cosines plus offset at times ``tau`` (s)."""
    y = np.full_like(tau, theta[-1], dtype=float)
    for m in range(n_modes(theta)):
        a, b, alpha, w = theta[N_PER_MODE * m:N_PER_MODE * (m + 1)]
        wt = w * tau
        y += np.exp(-alpha * tau) * (a * np.cos(wt) + b * np.sin(wt))
    return y


def jacobian(tau: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """∂model/∂θ, shape (len(tau), len(theta))."""
    J = np.empty((tau.size, theta.size))
    for m in range(n_modes(theta)):
        a, b, alpha, w = theta[N_PER_MODE * m:N_PER_MODE * (m + 1)]
        e = np.exp(-alpha * tau)
        c = e * np.cos(w * tau)
        s = e * np.sin(w * tau)
        i = N_PER_MODE * m
        J[:, i] = c
        J[:, i + 1] = s
        J[:, i + 2] = -tau * (a * c + b * s)
        J[:, i + 3] = tau * (b * c - a * s)
    J[:, -1] = 1.0
    return J


def linear_amplitudes(tau: np.ndarray, y: np.ndarray, poles: list[tuple[float, float]]) -> np.ndarray:
    """Least-squares (a, b) per mode and offset d for fixed poles [(alpha, omega), …]."""
    cols = []
    for alpha, w in poles:
        e = np.exp(-alpha * tau)
        cols += [e * np.cos(w * tau), e * np.sin(w * tau)]
    cols.append(np.ones_like(tau))
    X = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    theta = []
    for m, (alpha, w) in enumerate(poles):
        theta += [coef[2 * m], coef[2 * m + 1], alpha, w]
    theta.append(coef[-1])
    return np.asarray(theta)


def fisher_covariance(tau: np.ndarray, theta: np.ndarray, sigma: float) -> np.ndarray:
    """Inverse Fisher information F⁻¹ = σ²(JᵀJ)⁻¹ for white Gaussian noise of sd ``sigma``."""
    J = jacobian(tau, theta)
    try:
        return sigma ** 2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:  # a parameter the data cannot see: no finite bound
        return np.full((theta.size, theta.size), np.nan)


def modal_quantities(alpha: float, omega_d: float, cov: np.ndarray | None = None) -> dict:
    """ωn, ζ, fn, ωd, α and (with the 2×2 covariance of (α, ωd)) their sd by the delta method.

    Returns ``{name: (value, sd)}``; sd is NaN without a covariance.
    """
    wn = float(np.hypot(alpha, omega_d))
    zeta = alpha / wn
    grads = {
        "omega_n": (np.array([alpha / wn, omega_d / wn]), wn),
        "omega_d": (np.array([0.0, 1.0]), omega_d),
        "f_n": (np.array([alpha / wn, omega_d / wn]) / (2 * np.pi), wn / (2 * np.pi)),
        "zeta": (np.array([omega_d ** 2 / wn ** 3, -alpha * omega_d / wn ** 3]), zeta),
        "alpha": (np.array([1.0, 0.0]), alpha),
    }
    out = {}
    for name, (g, value) in grads.items():
        sd = float(np.sqrt(max(g @ cov @ g, 0.0))) if cov is not None else float("nan")
        out[name] = (float(value), sd)
    return out


def crlb(tau: np.ndarray, theta: np.ndarray, sigma: float, mode: int = 0) -> dict[str, float]:
    """Cramér–Rao bound (standard deviation) of the modal quantities of one mode.

    Parameters
    ----------
    tau : sample times relative to the model's reference time (s), possibly uneven.
    theta : model parameters (see module docstring) at which the bound is evaluated.
    sigma : white-noise standard deviation in the signal's unit.
    mode : which mode's quantities to bound.
    """
    cov = fisher_covariance(tau, theta, sigma)
    i = N_PER_MODE * mode + 2
    sub = cov[i:i + 2, i:i + 2]
    alpha, w = theta[i], theta[i + 1]
    return {k: sd for k, (_, sd) in modal_quantities(alpha, w, sub).items()}


def amplitude(theta: np.ndarray, mode: int = 0) -> float:
    a, b = theta[N_PER_MODE * mode:N_PER_MODE * mode + 2]
    return float(np.hypot(a, b))
