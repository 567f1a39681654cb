"""The free-decay signal model, its Jacobian and the Cramér–Rao bound.

Every derivative of a linear SDOF free decay is again a damped cosine with the same pole
s = -alpha ± i·omega_d (docs/model.md §8), so one model serves displacement and acceleration alike:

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


def model_and_jacobian(tau: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``model`` and ``jacobian`` at once, each exponential and cosine evaluated once for both."""
    J = np.empty((tau.size, theta.size))
    y = np.full_like(tau, theta[-1], dtype=float)
    for m in range(n_modes(theta)):
        a, b, alpha, w = theta[N_PER_MODE * m:N_PER_MODE * (m + 1)]
        e = np.exp(-alpha * tau)
        c = e * np.cos(w * tau)
        s = e * np.sin(w * tau)
        v = a * c + b * s
        y += v
        i = N_PER_MODE * m
        J[:, i] = c
        J[:, i + 1] = s
        J[:, i + 2] = -tau * v
        J[:, i + 3] = tau * (b * c - a * s)
    J[:, -1] = 1.0
    return y, J


def poly_columns(tau: np.ndarray, degree: int, span: float, lines=()) -> np.ndarray:
    """Legendre polynomials P1…P_degree of u = 2τ/span − 1, then cos and sin of each steady line.

    The slow part of the offset (drift) beyond the constant d, Legendre rather than powers of τ
    so that the columns stay well conditioned against each other and the constant; ``lines``
    (Hz) are undamped sinusoids fitted with the decay (mains hum on the decay's own line).
    Shape (len(tau), degree + 2·len(lines)).
    """
    u = 2.0 * tau / span - 1.0
    cols = [np.polynomial.legendre.legvander(u, degree)[:, 1:]] if degree > 0 else []
    for f in lines:
        w = 2 * np.pi * f
        cols.append(np.column_stack([np.cos(w * tau), np.sin(w * tau)]))
    return np.column_stack(cols) if cols else np.empty((tau.size, 0))


def linear_amplitudes(tau: np.ndarray, y: np.ndarray, poles: list[tuple[float, float]],
                      degree: int = 0, span: float | None = None, weights: np.ndarray | None = None,
                      full: bool = False, lines=()):
    """Least-squares (a, b) per mode and offset d for fixed poles [(alpha, omega), …].

    With ``degree`` > 0 the offset is a polynomial (see ``poly_columns``); ``full`` returns
    ``(theta, poly, rss)`` instead of ``theta``. ``weights`` are per-sample weights (counts of a
    binned record).
    """
    cols = []
    for alpha, w in poles:
        e = np.exp(-alpha * tau)
        cols += [e * np.cos(w * tau), e * np.sin(w * tau)]
    cols.append(np.ones_like(tau))
    X = np.column_stack(cols)
    if degree > 0 or len(lines):
        X = np.column_stack([X, poly_columns(tau, degree, span or float(tau[-1]) or 1.0, lines)])
    sw = np.sqrt(weights) if weights is not None else None
    coef, *_ = np.linalg.lstsq(X * sw[:, None] if sw is not None else X,
                               y * sw if sw is not None else y, rcond=None)
    theta = []
    for m, (alpha, w) in enumerate(poles):
        theta += [coef[2 * m], coef[2 * m + 1], alpha, w]
    k = 2 * len(poles)
    theta.append(coef[k])
    if not full:
        return np.asarray(theta)
    r = y - X @ coef
    rss = float(np.sum(r ** 2 * (weights if weights is not None else 1.0)))
    return np.asarray(theta), np.asarray(coef[k + 1:]), rss


def fisher_covariance(tau: np.ndarray, theta: np.ndarray, sigma: float, degree: int = 0,
                      span: float | None = None, lines=()) -> np.ndarray:
    """Inverse Fisher information F⁻¹ = σ²(JᵀJ)⁻¹ for white Gaussian noise of sd ``sigma``.

    With ``degree`` > 0 the polynomial offset's coefficients are nuisance parameters of the
    bound too (their block is dropped from the returned matrix). O(N·p²) time, O(N·p) memory.
    """
    J = jacobian(tau, theta)
    if degree > 0 or len(lines):
        J = np.column_stack([J, poly_columns(tau, degree, span or float(tau[-1]) or 1.0, lines)])
    try:
        cov = sigma ** 2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:  # a parameter the data cannot see: no finite bound
        return np.full((theta.size, theta.size), np.nan)
    return cov[:theta.size, :theta.size]


def modal_gradients(alpha: float, omega_d: float) -> dict[str, tuple[np.ndarray, float]]:
    """ωn, ωd, fn, ζ, α of the pole: ``{name: (gradient with respect to (α, ωd), value)}``."""
    wn = float(np.hypot(alpha, omega_d))
    zeta = alpha / wn
    return {
        "omega_n": (np.array([alpha / wn, omega_d / wn]), wn),
        "omega_d": (np.array([0.0, 1.0]), omega_d),
        "f_n": (np.array([alpha / wn, omega_d / wn]) / (2 * np.pi), wn / (2 * np.pi)),
        "zeta": (np.array([omega_d ** 2 / wn ** 3, -alpha * omega_d / wn ** 3]), zeta),
        "alpha": (np.array([1.0, 0.0]), alpha),
    }


def modal_quantities(alpha: float, omega_d: float, cov: np.ndarray | None = None) -> dict:
    """ωn, ζ, fn, ωd, α and (with the 2×2 covariance of (α, ωd)) their sd by the delta method.

    Returns ``{name: (value, sd)}``; sd is NaN without a covariance.
    """
    out = {}
    for name, (g, value) in modal_gradients(alpha, omega_d).items():
        sd = float(np.sqrt(max(g @ cov @ g, 0.0))) if cov is not None else float("nan")
        out[name] = (float(value), sd)
    return out


def modal_covariance(alpha: float, omega_d: float, cov: np.ndarray, mass_kg: float | None = None,
                     mass_sd_kg: float = 0.0) -> tuple[tuple[str, ...], np.ndarray]:
    """The joint covariance of the modal quantities (and k = m·ωn², c = 2·m·α with a mass).

    The delta method, as ``modal_quantities`` for each quantity alone: G·C·Gᵀ with G the
    gradients with respect to (α, ωd) and, with a mass, m (of variance ``mass_sd_kg²``,
    independent of the fit).

    Parameters
    ----------
    alpha, omega_d : float
        The pole.
    cov : ndarray
        The 2×2 covariance of (α, ωd).
    mass_kg, mass_sd_kg : float, optional
        The vibrating mass and its standard uncertainty.

    Returns
    -------
    names : tuple of str
        ``omega_n, omega_d, f_n, zeta, alpha`` (then ``k, c`` with a mass).
    matrix : ndarray
        Their covariance, in their units.
    """
    grads = modal_gradients(alpha, omega_d)
    names = tuple(grads)
    G = np.array([np.r_[g, 0.0] for g, _ in grads.values()])
    C = np.zeros((3, 3))
    C[:2, :2] = cov
    if mass_kg is not None:
        wn = grads["omega_n"][1]
        G = np.vstack([G, np.r_[2 * mass_kg * wn * grads["omega_n"][0], wn ** 2],
                       [2 * mass_kg, 0.0, 2 * alpha]])
        C[2, 2] = mass_sd_kg ** 2
        names += ("k", "c")
    M = G @ C @ G.T
    return names, 0.5 * (M + M.T)


def crlb(tau: np.ndarray, theta: np.ndarray, sigma: float, mode: int = 0, degree: int = 0,
         span: float | None = None, lines=()) -> dict[str, float]:
    """Cramér–Rao bound (standard deviation) of the modal quantities of one mode.

    Parameters
    ----------
    tau : sample times relative to the model's reference time (s), possibly uneven.
    theta : model parameters (see module docstring) at which the bound is evaluated.
    sigma : white-noise standard deviation in the signal's unit.
    mode : which mode's quantities to bound.
    degree, span, lines : a polynomial offset of this degree over ``span`` seconds and steady
        lines (Hz) fitted beside the decay: nuisance parameters of the bound.
    """
    cov = fisher_covariance(tau, theta, sigma, degree, span, lines)
    i = N_PER_MODE * mode + 2
    sub = cov[i:i + 2, i:i + 2]
    alpha, w = theta[i], theta[i + 1]
    return {k: sd for k, (_, sd) in modal_quantities(alpha, w, sub).items()}


def amplitude(theta: np.ndarray, mode: int = 0) -> float:
    a, b = theta[N_PER_MODE * mode:N_PER_MODE * mode + 2]
    return float(np.hypot(a, b))


def block_gain(alpha: float, omega: float, width: float, q: float) -> complex:
    """Complex gain of averaging e^(sτ), s = −α + iω, over a block of ``q`` samples ``width`` wide.

    A block mean of a damped cosine is the same damped cosine (same pole) at the block's centre,
    its complex amplitude multiplied by G = sinh(s·W/2) / (q·sinh(s·W/(2q))) with W = q·dt the
    block width. Dividing by G gives back the amplitude of the samples themselves.
    """
    if q <= 1:
        return 1.0 + 0j
    s = complex(-alpha, omega)
    dt = width / q
    return complex(np.sinh(s * width / 2) / (q * np.sinh(s * dt / 2)))


def ungain(theta: np.ndarray, width: float, q: float) -> np.ndarray:
    """Model parameters of the raw samples from those fitted to their block means."""
    th = np.array(theta, float)
    for m in range(n_modes(th)):
        a, b, alpha, w = th[N_PER_MODE * m:N_PER_MODE * m + 4]
        c = complex(a, -b) / block_gain(alpha, w, width, q)   # a·cos + b·sin = Re((a − ib)·e^(iωτ))
        th[N_PER_MODE * m], th[N_PER_MODE * m + 1] = c.real, -c.imag
    return th
