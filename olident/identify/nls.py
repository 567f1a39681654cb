"""Nonlinear least squares of the damped-cosine model (MINPACK Levenberg–Marquardt), and its robust start.

The start comes from the matrix pencil on a block-averaged uniform copy of the window's first
stretch and from the periodogram peak; when they disagree both are fitted and the lower cost
wins, which guards against the local minima that the cost has every 2π/T in frequency. A window
of very many cycles is fitted by continuation: a short first stretch, then ever longer ones from
the previous optimum, so that the frequency is always known well enough for the next length.

The offset may be a polynomial (drift), and samples may carry weights (block means of a binned
record: the weight is the number of samples averaged, so ``sigma`` stays per raw sample).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import leastsq

from olident.identify import decay, spectral

MAX_PENCIL = 300         # samples given to the matrix pencil (its eigenproblem is cubic in this; 300 block means give starts in the same basin as 600 did)
CONTINUATION_CYCLES = 40  # first stretch of a long window, then ×4 per step


@dataclass(frozen=True)
class NLSFit:
    theta: np.ndarray        # decay.model parameters at the optimum
    cov: np.ndarray          # their covariance, scaled by the reduced chi-square
    sigma: float             # residual sd (dof-corrected) per raw sample, in the signal's unit
    success: bool
    nfev: int
    poly: np.ndarray = field(default_factory=lambda: np.zeros(0))  # Legendre P1…, then line cos/sin
    span: float = 1.0        # the polynomial's time span (s)
    lines: tuple = ()        # steady lines (Hz) fitted beside the decay

    @property
    def degree(self) -> int:
        return int(self.poly.size - 2 * len(self.lines))

    def line_amplitudes(self) -> list[float]:
        c = self.poly[self.degree:]
        return [float(np.hypot(c[2 * j], c[2 * j + 1])) for j in range(len(self.lines))]

    def offset_curve(self, tau: np.ndarray) -> np.ndarray:
        """The offset beyond the constant: drift terms and steady lines (zero without them)."""
        if self.poly.size == 0:
            return np.zeros_like(tau, dtype=float)
        return decay.poly_columns(tau, self.degree, self.span, self.lines) @ self.poly

    def predict(self, tau: np.ndarray) -> np.ndarray:
        return decay.model(tau, self.theta) + self.offset_curve(tau)


def fit_theta(tau: np.ndarray, y: np.ndarray, theta0: np.ndarray, fixed_offset: bool = False,
              poly0: np.ndarray | None = None, span: float | None = None,
              weights: np.ndarray | None = None, lines=()) -> NLSFit:
    """Levenberg–Marquardt (MINPACK's lmder, through scipy.optimize.leastsq) from ``theta0`` with
    the analytic Jacobian.

    scipy's thinnest wrapper rather than lmfit's Parameters or least_squares here: a record's
    checks run thirty or more of these small fits, and lmfit's per-call set-up (parameter objects,
    deep copies, the expression evaluator), or least_squares' own (its function wrappers), cost
    more than the fits themselves. The settings are least_squares(method="lm")'s (no variable
    scaling, gtol 1e-8), so the iterates are the same. ``poly0`` starts the drift and line
    coefficients (see ``decay.poly_columns``) over ``span`` seconds (default the window);
    ``weights`` are per-sample weights. The covariance is σ̂²(JᵀJ)⁻¹ at the optimum.
    """
    poly0 = np.zeros(0) if poly0 is None else np.asarray(poly0, float)
    span = float(span if span is not None else (tau[-1] if tau.size and tau[-1] > 0 else 1.0))
    nth = theta0.size
    v0 = np.concatenate([np.asarray(theta0, float), poly0])
    free = np.ones(v0.size, bool)
    if fixed_offset:
        free[nth - 1] = False
    if tau.size <= free.sum():
        raise ValueError(f"{tau.size} samples cannot fix {int(free.sum())} parameters")
    if not np.all(np.isfinite(v0)):
        raise ValueError("the start of the fit is not finite")
    lines = tuple(lines)
    P = decay.poly_columns(tau, poly0.size - 2 * len(lines), span, lines) if poly0.size else None
    sw = np.sqrt(weights) if weights is not None else None

    def full_vector(x):
        v = v0.copy()
        v[free] = x
        return v

    def resid(x):
        v = full_vector(x)
        r = decay.model(tau, v[:nth]) - y
        if P is not None:
            r += P @ v[nth:]
        return r * sw if sw is not None else r

    def jac(x):
        v = full_vector(x)
        J = decay.jacobian(tau, v[:nth])
        if P is not None:
            J = np.column_stack([J, P])
        J = J[:, free]
        return J * sw[:, None] if sw is not None else J

    x, _, info, _, ier = leastsq(resid, v0[free], Dfun=jac, full_output=True, xtol=1.5e-8, ftol=1.5e-8,
                                 gtol=1e-8, maxfev=2000 * (int(free.sum()) + 1), diag=np.ones(int(free.sum())))
    v = full_vector(x)
    for m in range(decay.n_modes(v[:nth])):  # a cosine is even in ω: keep ω ≥ 0 (b changes sign)
        if v[4 * m + 3] < 0:
            v[4 * m + 3], v[4 * m + 1] = -v[4 * m + 3], -v[4 * m + 1]
    nfree = int(free.sum())
    dof = max(tau.size - nfree, 1)
    r = resid(v[free])
    chi2 = float(r @ r)
    J = jac(v[free])
    full = np.zeros((v.size, v.size))
    try:
        full[np.ix_(free, free)] = np.linalg.inv(J.T @ J) * chi2 / dof
    except np.linalg.LinAlgError:
        full[np.ix_(free, free)] = np.linalg.pinv(J.T @ J) * chi2 / dof
    return NLSFit(v[:nth], full[:nth, :nth], float(np.sqrt(chi2 / dof)), ier in (1, 2, 3, 4), int(info["nfev"]),
                  v[nth:], span, lines)


def polish(tau: np.ndarray, y: np.ndarray, theta0: np.ndarray, fixed_offset: bool = False,
           weights: np.ndarray | None = None, max_iter: int = 12) -> NLSFit:
    """The fit of ``fit_theta`` from a start already near the optimum (a neighbouring window's).

    The checks refit dozens of windows that overlap the main fit; each starts within a few standard
    errors of its own optimum, where Gauss–Newton converges in two or three steps. Here those steps
    are taken directly (one evaluation of model and Jacobian each, a p×p solve), stopping when the
    step's length in standard errors (its Mahalanobis norm, √(gᵀΔ)/σ̂) is below 10⁻⁶. A step that
    raises the cost, or no convergence in ``max_iter`` steps, hands the window to ``fit_theta``
    (Levenberg–Marquardt), so the optimum is the same either way. No polynomial offset or lines here.
    """
    th = np.array(theta0, float)
    nth = th.size
    nfree = nth - 1 if fixed_offset else nth
    if tau.size <= nfree:
        raise ValueError(f"{tau.size} samples cannot fix {nfree} parameters")
    if not np.all(np.isfinite(th)):
        raise ValueError("the start of the fit is not finite")
    sw = np.sqrt(weights) if weights is not None else None
    dof = max(tau.size - nfree, 1)
    cost = np.inf
    with np.errstate(all="ignore"):     # a diverging step shows as a non-finite cost, handled below
        for it in range(max_iter):
            m, J = decay.model_and_jacobian(tau, th)
            r = y - m
            if sw is not None:
                r, J = r * sw, J * sw[:, None]
            new_cost = float(r @ r)
            if not new_cost <= cost * (1 + 1e-12):
                break                              # uphill or not finite: let Levenberg–Marquardt judge
            cost = new_cost
            Jf = J[:, :nfree]
            A, g = Jf.T @ Jf, Jf.T @ r
            try:
                step = np.linalg.solve(A, g)
            except np.linalg.LinAlgError:
                break
            if float(g @ step) <= 1e-12 * cost / dof:
                try:
                    cov = np.linalg.inv(A) * (cost / dof)
                except np.linalg.LinAlgError:
                    break
                full = np.zeros((nth, nth))
                full[:nfree, :nfree] = cov
                for k in range(decay.n_modes(th)):   # a cosine is even in ω: keep ω ≥ 0 (b changes sign)
                    if th[4 * k + 3] < 0:
                        th[4 * k + 3], th[4 * k + 1] = -th[4 * k + 3], -th[4 * k + 1]
                return NLSFit(th, full, float(np.sqrt(cost / dof)), True, it + 1)
            th[:nfree] += step
    return fit_theta(tau, y, np.asarray(theta0, float), fixed_offset=fixed_offset, weights=weights)


def polish_windows(tau: np.ndarray, y: np.ndarray, spans: list[tuple[float, float]], thetas: list[np.ndarray],
                   weights: np.ndarray | None = None, fixed_offset: bool = True,
                   max_iter: int = 12) -> list[NLSFit | None]:
    """``polish`` of many windows at once: one damped cosine and an offset (fixed or free) per span.

    The amplitude check fits dozens of short windows; one at a time each pays numpy's per-call cost
    a dozen times over for a few hundred samples. Here they are stacked (each padded to the longest
    with samples of zero weight) and every Gauss–Newton step is taken for all of them in one set of
    array operations. Each window's step, stopping rule and result are those of ``polish`` on its
    own samples (τ from the span's start); a window that goes uphill, or has not converged after
    ``max_iter`` steps, is fitted on its own by ``polish``. None for a window that cannot be fitted
    (too few samples, a singular problem).
    """
    lo = np.array([a for a, _ in spans], float)
    hi = np.array([b for _, b in spans], float)
    i0 = np.searchsorted(tau, lo, "left")
    i1 = np.searchsorted(tau, hi, "right")
    counts = i1 - i0
    out: list[NLSFit | None] = [None] * len(spans)
    if not spans or counts.max() <= (4 if fixed_offset else 5):
        return out
    L = int(counts.max())
    idx = i0[:, None] + np.arange(L)[None, :]
    inside = idx < i1[:, None]
    idx = np.minimum(idx, tau.size - 1)
    tl = np.where(inside, tau[idx] - lo[:, None], 0.0)
    sw = inside * (np.sqrt(weights[idx]) if weights is not None else 1.0)
    th = np.array([np.asarray(t, float) for t in thetas])           # W × 5, offset last
    p = 4 if fixed_offset else 5                                     # free parameters
    yy = y[idx] * sw
    dof = np.maximum(counts - p, 1)
    cost = np.full(len(spans), np.inf)
    active = counts > p
    done = np.zeros(len(spans), bool)
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            a, b, al, w = (th[:, k:k + 1] for k in range(4))
            e = np.exp(-al * tl)
            c, s = e * np.cos(w * tl), e * np.sin(w * tl)
            v = a * c + b * s
            r = yy - (v + th[:, 4:5]) * sw
            cols = [c, s, -tl * v, tl * (b * c - a * s)] + ([] if fixed_offset else [np.ones_like(tl)])
            J = np.stack(cols, axis=2) * sw[:, :, None]
            new = np.sum(r * r, axis=1)
            uphill = ~(new <= cost * (1 + 1e-12))
            active &= ~uphill                  # handed to polish below
            cost = np.where(active, new, cost)
            Jt = J.transpose(0, 2, 1)
            A = Jt @ J                               # batched products: BLAS, unlike einsum here
            g = (Jt @ r[:, :, None])[:, :, 0]
            A[~active] = np.eye(p)
            try:
                step = np.linalg.solve(A, g[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:     # one singular window: each on its own
                break
            conv = active & (np.sum(g * step, axis=1) <= 1e-12 * cost / dof)
            for i in np.flatnonzero(conv):
                try:
                    cov = np.linalg.inv(A[i]) * (cost[i] / dof[i])
                except np.linalg.LinAlgError:
                    continue
                full = np.zeros((5, 5))
                full[:p, :p] = cov
                t = th[i].copy()
                if t[3] < 0:       # a cosine is even in ω: keep ω ≥ 0 (b changes sign)
                    t[3], t[1] = -t[3], -t[1]
                out[i] = NLSFit(t, full, float(np.sqrt(cost[i] / dof[i])), True, 0)
                done[i] = True
            active &= ~conv
            if not active.any():
                break
            th[active, :p] += step[active]
    for i in np.flatnonzero(~done & (counts > p)):
        sel = slice(i0[i], i1[i])
        try:
            out[i] = polish(tau[sel] - lo[i], y[sel], np.asarray(thetas[i], float), fixed_offset=fixed_offset,
                            weights=None if weights is None else weights[sel])
        except (ValueError, np.linalg.LinAlgError):
            out[i] = None
    return out


def initial_poles(tau: np.ndarray, y: np.ndarray, modes: int = 1,
                  f_hint: float | None = None) -> list[list[tuple[float, float]]]:
    """Candidate pole sets [(alpha, omega), …] for the start of the fit, best guess first."""
    tu, yu, dt = spectral.uniform(tau, y)
    f_pg = spectral.dominant_frequency(yu, dt) if f_hint is None else f_hint
    # Block-average to about 400 points but keep ≥ 8 samples per cycle of the dominant line;
    # the pencil sees at most MAX_PENCIL of them (the window's start, where the decay is largest).
    q = 1
    if np.isfinite(f_pg) and f_pg > 0:
        q = int(max(1, min(yu.size // 400, np.floor(1.0 / (8 * f_pg * dt)))))
    yd, dtd = spectral.decimate_block(yu - np.median(yu), dt, q)
    mp = spectral.matrix_pencil(yd[:MAX_PENCIL], dtd, order=2 * modes + 5)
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


def _poly_start(tau, y, theta, degree, span, weights, lines=()):
    """Amplitudes, offset, drift and line coefficients by linear least squares at the poles of ``theta``."""
    poles = [(theta[4 * m + 2], theta[4 * m + 3]) for m in range(decay.n_modes(theta))]
    th, poly, _ = decay.linear_amplitudes(tau, y, poles, degree, span, weights, full=True, lines=lines)
    return th, poly


@dataclass(frozen=True)
class OffsetTerms:
    """Start of the offset terms beyond the constant, and the steady lines fitted with the decay.

    Attributes
    ----------
    poly0 : ndarray or None
        Start of the drift and line coefficients (see ``decay.poly_columns``); None: by linear
        least squares at the start's poles.
    lines : tuple of float
        Steady lines [Hz] fitted beside the decay (mains hum on the decay's own line).
    """
    poly0: np.ndarray | None = None
    lines: tuple = ()


def fit_decay(tau: np.ndarray, y: np.ndarray, modes: int = 1, f_hint: float | None = None,
              start: np.ndarray | None = None, degree: int = 0, weights: np.ndarray | None = None,
              terms: OffsetTerms | None = None) -> NLSFit:
    """Fit ``modes`` damped cosines plus an offset polynomial; the main mode is kept first in ``theta``.

    Parameters
    ----------
    tau, y : ndarray
        Times from the window's start [s] and samples (block means when ``weights`` are given).
    modes : int
        Damped cosines fitted.
    f_hint : float, optional
        The dominant frequency [Hz], when known.
    start : ndarray, optional
        θ to start from (default: matrix pencil and periodogram starts, the better one kept).
    degree : int
        Degree of the drift polynomial beside the constant offset.
    weights : ndarray, optional
        Per-sample weights (the counts of block means).
    terms : OffsetTerms, optional
        Start of the drift coefficients and the steady lines fitted with the decay.

    Returns
    -------
    NLSFit
    """
    terms = OffsetTerms() if terms is None else terms
    poly0, lines = terms.poly0, terms.lines
    span = float(tau[-1]) if tau.size and tau[-1] > 0 else 1.0
    if start is not None:
        starts = [np.asarray(start, float)]
    else:
        starts = []
        f0 = f_hint
        if f0 is None:
            tu, yu, dt = spectral.uniform(tau, y)
            f0 = spectral.dominant_frequency(yu, dt)
        # continuation: the first stretch of a long window gives the poles for the whole of it
        n_first = tau.size
        if np.isfinite(f0) and f0 > 0 and span * f0 > 2 * CONTINUATION_CYCLES:
            n_first = int(np.searchsorted(tau, CONTINUATION_CYCLES / f0))
        for poles in initial_poles(tau[:n_first], y[:n_first], modes, f_hint):
            starts.append(decay.linear_amplitudes(tau[:n_first], y[:n_first], poles))
        if n_first < tau.size:
            starts = [_continue(tau, y, th, n_first, weights) for th in starts]
            starts = [th for th in starts if th is not None]
    if not starts:
        raise ValueError("no oscillatory pole found to start the fit from")
    best = None
    for th0 in starts:
        try:
            lines = tuple(lines)
            if poly0 is not None and len(poly0) == degree + 2 * len(lines) and len(poly0):
                th, p0 = th0, np.asarray(poly0, float)
            elif degree > 0 or lines:
                th, p0 = _poly_start(tau, y, th0, degree, span, weights, lines)
            else:
                th, p0 = th0, None
            fit = fit_theta(tau, y, th, poly0=p0, span=span, weights=weights, lines=lines)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if not np.all(np.isfinite(fit.theta)):
            continue
        if best is None or fit.sigma < best.sigma:
            best = fit
    if best is None:
        raise ValueError("the damped-cosine fit did not converge")
    return _order_modes(best)


def _continue(tau, y, theta, n, weights):
    """Fit the first ``n`` samples, then 4× as many, … short of the whole window; the last optimum."""
    th = theta
    while n < tau.size:
        w = None if weights is None else weights[:n]
        try:
            th = fit_theta(tau[:n], y[:n], th, weights=w).theta
        except (ValueError, np.linalg.LinAlgError):
            return None
        if not np.all(np.isfinite(th)):
            return None
        n = 4 * n
    return th


def _order_modes(fit: NLSFit) -> NLSFit:
    """Largest-amplitude mode first; sign of ω made positive (a cosine is even in ω)."""
    m = decay.n_modes(fit.theta)
    if m == 1:
        return fit
    amps = [decay.amplitude(fit.theta, i) for i in range(m)]
    order = np.argsort(amps)[::-1]
    idx = np.concatenate([np.arange(4 * i, 4 * i + 4) for i in order] + [[fit.theta.size - 1]])
    return NLSFit(fit.theta[idx], fit.cov[np.ix_(idx, idx)], fit.sigma, fit.success, fit.nfev,
                  fit.poly, fit.span, fit.lines)
