"""The estimators behind ``--method``: nls (default), logdec, hilbert, ode.

Each returns an ``Estimate`` of the main pole (α, ωd) with a covariance, and a full
damped-cosine parameter vector at that pole (for the plot, the residuals and the bound).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sp_fft

from olident.choices import METHODS  # noqa: F401 - their home is olident.choices; re-exported here
from olident.identify import decay, nls, spectral


class NoOscillation(ValueError):
    """The window holds no usable oscillation."""


@dataclass(frozen=True)
class Estimate:
    alpha: float
    omega_d: float
    cov: np.ndarray                  # 2×2 covariance of (α, ωd)
    theta: np.ndarray                # decay.model parameters consistent with the estimate
    sigma: float                     # residual sd of decay.model(theta) against the data
    extra: dict = field(default_factory=dict)
    theta_cov: np.ndarray | None = None  # covariance of all of theta, where the estimator gives it (nls)


def _residual_sd(tau, y, theta, nfree):
    r = decay.model(tau, theta) - y
    return float(np.sqrt(np.sum(r ** 2) / max(tau.size - nfree, 1)))


def _with_pole(tau, y, alpha, w, cov, extra=None, nfree=5):
    theta = decay.linear_amplitudes(tau, y, [(alpha, w)])
    return Estimate(alpha, w, cov, theta, _residual_sd(tau, y, theta, nfree), extra or {})


def estimate_nls(fit: nls.NLSFit, noise_sd: float | None = None, block_sd: float | None = None) -> Estimate:
    """The nls estimate: the pole of a finished damped-cosine fit (``nls.fit_decay``).

    Parameters
    ----------
    fit : NLSFit
        The fit of the window (its covariance scaled by its own residual sd).
    noise_sd : float, optional
        The noise sd to scale the covariance to (per raw sample); default the fit's own.
    block_sd : float, optional
        The residual sd reported with the estimate (per block mean); default ``noise_sd``.

    Returns
    -------
    Estimate
        With ``theta_cov``, the covariance of all of θ, on the same scale as ``cov``.
    """
    scale = 1.0 if noise_sd is None else (noise_sd / fit.sigma) ** 2
    sd = fit.sigma if noise_sd is None else noise_sd
    cov = fit.cov * scale
    return Estimate(float(fit.theta[2]), float(fit.theta[3]), cov[2:4, 2:4], fit.theta,
                    sd if block_sd is None else block_sd, {"fit": fit}, theta_cov=cov)


def _ols(x, y, w=None):
    """Straight-line least squares, weighted by ``w`` (inverse variances, up to a common factor)."""
    w = np.ones_like(x) if w is None else w / np.mean(w)
    X = np.column_stack([np.ones_like(x), x])
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    r = (y - X @ coef) * sw
    s2 = float(r @ r) / max(x.size - 2, 1)
    cov = s2 * np.linalg.inv((X * w[:, None]).T @ X)
    return coef, cov


def estimate_logdec(tau, y, f_hz, noise_sd) -> Estimate:
    """Peak log-decrement, the hand method, made offset-free with peak-to-peak half cycles.

    Extrema at least 0.6 half-periods apart and 4 noise sd prominent, refined by a parabola fitted
    over ±0.08 of a period around each (many samples, not three: the noisiest sample of a peak
    would otherwise set its height). The half-cycle heights h_i = |y_i − y_(i+1)| fall as
    e^(−α t), their times advance by π/ωd. log h is fitted with weights h² (its variance is about
    var(h)/h²): unweighted, the small late peaks, which read high, flattened the slope and gave ζ
    20 % low at 30 dB. Only heights above 15 noise sd are used (at 6 sd the bundled runs still
    gave c 2 % low).
    """
    from scipy import signal as sps  # start-up: only the logdec method needs its peak finder

    dist = max(1, int(0.6 * 0.5 / (f_hz * np.median(np.diff(tau)))))
    prom = 4 * noise_sd  # a noise wiggle inside a trough is no peak
    pk, _ = sps.find_peaks(y, distance=dist, prominence=prom)
    tr, _ = sps.find_peaks(-y, distance=dist, prominence=prom)
    idx = np.sort(np.concatenate([pk, tr]))
    idx = idx[(idx > 0) & (idx < y.size - 1)]
    if idx.size < 4:
        raise NoOscillation("fewer than four peaks in the window")
    half = max(1, int(round(0.08 / (f_hz * np.median(np.diff(tau))))))  # samples each side of a peak
    tp, yp = [], []
    for i in idx:  # a parabola over the peak's ±0.08 period, on the real time stamps
        lo, hi = max(0, i - half), min(y.size, i + half + 1)
        if hi - lo < 3:
            lo, hi = i - 1, i + 2
        c = np.polyfit(tau[lo:hi] - tau[i], y[lo:hi], 2)
        if c[0] != 0:
            x = np.clip(-c[1] / (2 * c[0]), tau[lo] - tau[i], tau[hi - 1] - tau[i])
        else:
            x = 0.0
        tp.append(tau[i] + x)
        yp.append(np.polyval(c, x))
    tp, yp = np.array(tp), np.array(yp)
    h = np.abs(np.diff(yp))
    th = 0.5 * (tp[1:] + tp[:-1])
    good = h > 15 * noise_sd
    # keep the leading run of good heights: once noise takes over the peaks are not the decay's
    stop = np.flatnonzero(~good)
    n = int(stop[0]) if stop.size else h.size
    if n < 3:
        raise NoOscillation("fewer than three half-cycles stand 15 noise sd above the noise, as the peak "
                            "log-decrement needs; the nls method works down to about 5 dB")
    (c0, c1), cov_a = _ols(th[:n], np.log(h[:n]), h[:n] ** 2)
    alpha = -c1
    (d0, d1), cov_w = _ols(np.arange(n + 1, dtype=float), tp[:n + 1])
    w = np.pi / d1
    cov = np.diag([cov_a[1, 1], (np.pi / d1 ** 2) ** 2 * cov_w[1, 1]])
    return _with_pole(tau, y, alpha, w, cov, {"half_cycles": n})


def estimate_hilbert(tau, y, f_hz, offset, noise_sd) -> Estimate:
    """Envelope and instantaneous frequency of the analytic signal (uniform resample).

    The textbook practice: band-pass 0.6–1.4·f0 first (zero-phase Butterworth; the band is
    ~30× wider than the decay rate, so the envelope keeps its slope), trim one period at each
    end against edge effects, and regress only where the envelope stands 3 band-noise sd above zero.
    """
    from scipy import signal as sps  # start-up: loaded by the method that needs it

    tu, yu, dt = spectral.uniform(tau, y - offset)
    nyq = 0.5 / dt
    lo, hi = 0.6 * f_hz, min(1.4 * f_hz, 0.95 * nyq)
    band_sd = noise_sd
    if lo < hi and yu.size > 30:
        sos = sps.butter(2, [lo, hi], btype="bandpass", fs=1.0 / dt, output="sos")
        yu = sps.sosfiltfilt(sos, yu, padtype="even")
        band_sd = noise_sd * np.sqrt((hi - lo) / nyq)
    z = sps.hilbert(yu, sp_fft.next_fast_len(yu.size))[:yu.size]
    env, ph = np.abs(z), np.unwrap(np.angle(z))
    per = int(round(1.0 / (f_hz * dt)))
    sel = np.zeros(tu.size, bool)
    sel[per:tu.size - per] = True
    sel &= env > 3 * band_sd
    run = np.flatnonzero(~sel[per:])
    last = per + (int(run[0]) if run.size else sel.size - per)
    sel[last:] = False
    if sel.sum() < 2 * per:
        raise NoOscillation("the envelope stands above the noise for less than two periods")
    (c0, c1), ca = _ols(tu[sel], np.log(env[sel]))
    (p0, p1), cp = _ols(tu[sel], ph[sel])
    # Band-passed samples are correlated over about a period: inflate the OLS variances by the
    # samples per period. Still optimistic (benchmark coverage 65–90 %): a comparison method.
    infl = float(per)
    cov = np.diag([ca[1, 1] * infl, cp[1, 1] * infl])
    return _with_pole(tau, y, -c1, abs(p1), cov)


def estimate_ode(tau, y, start: Estimate, weights=None) -> Estimate:
    """The paper's route: simulate ÿ + K1·ẏ + K2·y = 0 numerically and tune K1 = c/M, K2 = k/M
    (with the initial state and the offset) until it matches the signal.

    Any derivative of a free decay obeys the same equation, so this runs in the measured domain.
    It is an independent check on ``nls``: other parameters, a numerical ODE solver, and
    finite-difference derivatives instead of the analytic Jacobian.
    """
    import lmfit  # imported here: it costs about a second at start-up, and only this method needs it

    a, b, alpha, w, d = start.theta[:4].tolist() + [start.theta[-1]]
    p = lmfit.Parameters()
    p.add("K1", value=2 * alpha)
    p.add("K2", value=alpha ** 2 + w ** 2, min=0)
    p.add("y0", value=a)
    p.add("v0", value=-alpha * a + w * b)
    p.add("offset", value=d)
    scale = max(abs(a), abs(b), 1e-12)

    from scipy.integrate import solve_ivp  # start-up: only the ode method integrates

    def simulate(pv):
        K1, K2 = pv["K1"].value, pv["K2"].value
        sol = solve_ivp(lambda t, s: (s[1], -K1 * s[1] - K2 * s[0]), (0.0, float(tau[-1])),
                        (pv["y0"].value, pv["v0"].value), t_eval=tau, method="DOP853",
                        rtol=1e-9, atol=1e-10 * scale)
        return sol.y[0] + pv["offset"].value

    sw = np.sqrt(weights) if weights is not None else 1.0  # block means weigh by their counts
    out = lmfit.minimize(lambda pv: (simulate(pv) - y) * sw, p, method="leastsq")
    K1, K2 = out.params["K1"].value, out.params["K2"].value
    alpha = K1 / 2
    w = float(np.sqrt(max(K2 - alpha ** 2, 0.0)))
    if out.covar is None or w == 0:
        raise NoOscillation("the ODE fit found no oscillation")
    C = out.covar[:2, :2]
    # (α, ωd) from (K1, K2): α = K1/2, ωd = √(K2 − K1²/4)
    G = np.array([[0.5, 0.0], [-K1 / (4 * w), 1 / (2 * w)]])
    extra = {"K1_per_s": float(K1), "K2_per_s2": float(K2)}
    return _with_pole(tau, y, alpha, w, G @ C @ G.T, extra)
