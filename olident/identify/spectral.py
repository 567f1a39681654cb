"""Frequency-domain helpers: uniform resampling, O(N log N) periodograms, matrix pencil, residual peaks.

These only *initialise* and *diagnose*; the estimates themselves come from fits on the real
(possibly uneven) time stamps.
"""
from __future__ import annotations

import numpy as np
from scipy import fft as sp_fft


def uniform(t: np.ndarray, y: np.ndarray, dt: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Linear interpolation onto a uniform grid at the median sample interval."""
    if dt is None:
        dt = float(np.median(np.diff(t)))
    n = int(np.floor((t[-1] - t[0]) / dt)) + 1
    tu = t[0] + dt * np.arange(n)
    return tu, np.interp(tu, t, y), dt


def remove_step(y: np.ndarray) -> np.ndarray:
    """Subtract the single mean shift that best explains ``y`` (a displacement sensor's release step).

    On a record without a step the two segment means barely differ and little changes.
    """
    n = y.size
    c = np.cumsum(y - y.mean())
    k = int(np.argmax(np.abs(c[:-1]))) + 1
    base = np.where(np.arange(n) < k, y[:k].mean(), y[k:].mean())
    return y - base


def dominant_frequency(y: np.ndarray, dt: float, fmin: float = 0.0, fmax: float | None = None,
                       pad: int = 4) -> float:
    """Frequency (Hz) of the largest periodogram peak in [fmin, fmax] of a uniform record."""
    n = y.size
    nfft = int(2 ** np.ceil(np.log2(n * pad)))
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, dt)
    fmax = 0.45 / dt if fmax is None else fmax
    band = (f >= max(fmin, 2.0 / (n * dt))) & (f <= fmax)
    if not band.any():
        return float("nan")
    i = np.flatnonzero(band)[np.argmax(spec[band])]
    if 0 < i < spec.size - 1:  # parabolic refinement on the log spectrum
        l, c, r = np.log(spec[i - 1:i + 2] + 1e-300)
        den = l - 2 * c + r
        if den < 0:
            return float(f[i] + 0.5 * (l - r) / den * (f[1] - f[0]))
    return float(f[i])


def peak_candidates(y: np.ndarray, dt: float, fmin: float = 0.0, fmax: float | None = None,
                    k: int = 4) -> list[float]:
    """Frequencies (Hz) of the ``k`` largest local maxima of the periodogram of a uniform record.

    No taper: a decay at the very start or end of a long record would vanish under a Hann
    window (the record is detrended by the caller instead). Zero-padded ×2 to a fast length,
    each peak refined by a parabola on the log ordinates; peaks closer than 3 bins to a larger
    one are its sidelobes and skipped.
    """
    n = y.size
    if n < 8:
        return []
    nfft = sp_fft.next_fast_len(2 * n, real=True)
    spec = sp_fft.rfft(y - y.mean(), nfft)
    p = spec.real ** 2 + spec.imag ** 2
    f = np.arange(p.size) / (nfft * dt)
    fmax = 0.45 / dt if fmax is None else fmax
    lo = max(1, int(np.searchsorted(f, max(fmin, 2.0 / (n * dt)))))
    hi = int(np.searchsorted(f, fmax, side="right"))
    if hi - lo < 3:
        return []
    seg = p[lo:hi]
    is_max = np.r_[False, (seg[1:-1] >= seg[:-2]) & (seg[1:-1] > seg[2:]), False]
    idx = lo + np.flatnonzero(is_max)
    idx = idx[np.argsort(p[idx])[::-1]]
    out, taken = [], []
    for i in idx[:8 * k]:
        if any(abs(i - j) < 6 for j in taken):   # 3 bins of the unpadded record
            continue
        taken.append(i)
        out.append(refine_peak(f, p, int(i)))
        if len(out) == k:
            break
    return out


def matrix_pencil(y: np.ndarray, dt: float, order: int = 7) -> list[tuple[float, float, float]]:
    """Poles of a uniform record by the matrix pencil method (Hua & Sarkar 1990).

    Returns ``[(alpha, omega, energy), …]`` for the complex poles with positive frequency,
    largest energy first (alpha in 1/s, omega in rad/s).
    """
    n = y.size
    L = max(order + 1, n // 3)
    if n - L < order + 1:
        return []
    Y = np.lib.stride_tricks.sliding_window_view(y, L + 1)
    # the signal subspace (the leading right singular vectors of Y) from the eigenvectors of YᵀY: a
    # quarter of the SVD's work, and exact enough for the few large singular values it keeps;
    # only those are computed (LAPACK's subset driver)
    from scipy.linalg import eigh  # start-up: scipy.linalg comes with scipy.optimize, which fits need

    m = min(order, L + 1)
    evecs = eigh(Y.T @ Y, subset_by_index=[L + 1 - m, L], driver="evr")[1]
    V = evecs[:, ::-1]
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    z = z[np.abs(z) > 1e-12]
    Z = np.vander(z, n, increasing=True).T  # n × m Vandermonde
    c, *_ = np.linalg.lstsq(Z, y.astype(complex), rcond=None)
    out = []
    for zi, ci in zip(z, c):
        s_ = np.log(zi) / dt
        if s_.imag <= 0 or s_.imag >= 0.95 * np.pi / dt:
            continue
        energy = float(np.sum(np.abs(ci * zi ** np.arange(n)) ** 2))
        out.append((float(-s_.real), float(s_.imag), energy))
    out.sort(key=lambda p: -p[2])
    return out


def decimate_block(y: np.ndarray, dt: float, q: int) -> tuple[np.ndarray, float]:
    """Average in blocks of ``q``: a boxcar low-pass that keeps every pole where it is."""
    if q <= 1:
        return y, dt
    n = (y.size // q) * q
    return y[:n].reshape(-1, q).mean(axis=1), dt * q


def uniform_grid(t: np.ndarray, tol: float = 0.1) -> tuple[float, np.ndarray] | None:
    """``(dt, k)`` when the stamps sit on a uniform grid ``t0 + k·dt`` (lost samples allowed).

    The grid step is the least-squares slope of ``t`` on the rounded indices, so a sample clock a
    little off its nominal rate still counts as uniform. The stamps count as on the grid when
    their RMS distance from it is below ``tol``·dt and no two share a grid point; then an FFT of
    the zero-filled grid is the periodogram of the record (timing jitter of a tenth of a sample
    moves a phase by at most 0.3 rad at Nyquist, harmless for a detector). Returns None otherwise.
    """
    if t.size < 4:
        return None
    slope = float(np.median(np.diff(t)))
    if not slope > 0:
        return None
    # The median interval of jittered stamps is off the true step by a little, which adds up over
    # a long record: refine the step on a stretch, then on one four times longer, … (each stretch
    # short enough that the index error of the previous step stays well under half a sample).
    n = min(t.size, 64)
    while True:
        k = np.rint((t[:n] - t[0]) / slope).astype(np.int64)
        kc = k - k.mean()
        if kc.any():
            slope = float(kc @ (t[:n] - t[:n].mean()) / (kc @ kc))
        if n == t.size or not slope > 0:
            break
        n = min(t.size, 4 * n)
    if not slope > 0:
        return None
    k = np.rint((t - t[0]) / slope).astype(np.int64)
    if np.any(np.diff(k) <= 0):
        return None
    dev = (t - t[0]) - k * slope
    dev -= dev.mean()
    if float(np.sqrt(np.mean(dev ** 2))) > tol * slope:
        return None
    return slope, k


def periodogram(t: np.ndarray, r: np.ndarray, fmax: float | None = None,
                grid: tuple[float, np.ndarray] | None | bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Classical periodogram of ``r`` at the independent frequencies k/T, k ≥ 1: ``(f_hz, power)``.

    Normalised like Lomb–Scargle without normalisation: white noise of variance σ² has mean power
    σ², a sinusoid of amplitude A over N samples a peak of N·A²/4. O(N log N) time and O(N)
    memory: an FFT of the zero-filled uniform grid when the stamps sit on one (``uniform_grid``),
    else astropy's fast Lomb–Scargle (Press & Rybicki 1989) on the real, uneven stamps.
    ``grid`` may pass a precomputed ``uniform_grid(t)`` result (or None for "uneven").
    """
    if grid is True:
        grid = uniform_grid(t)
    rr = r - r.mean()
    if grid is not None:
        dt, k = grid
        n = sp_fft.next_fast_len(int(k[-1]) + 1, real=True)  # small factors: N log N for any N
        z = np.zeros(n)
        z[k] = rr
        spec = sp_fft.rfft(z)
        p = (spec.real ** 2 + spec.imag ** 2) / rr.size
        f = np.arange(p.size) / (n * dt)
        fmax = 0.5 / dt if fmax is None else fmax
        sel = slice(1, int(np.searchsorted(f, fmax, side="right")))
        return f[sel], p[sel]
    from astropy.timeseries import LombScargle

    T = float(t[-1] - t[0])
    fs = 1.0 / float(np.median(np.diff(t)))
    fmax = 0.5 * fs if fmax is None else fmax
    f = np.arange(1, int(np.floor(fmax * T)) + 1) / T
    if f.size == 0:
        return f, f.copy()
    ls = LombScargle(t, rr, fit_mean=False, center_data=True, normalization="psd")
    return f, np.asarray(ls.power(f, method="fast", assume_regular_frequency=True))


def false_alarm(z: float, m: int) -> float:
    """Probability that the largest of ``m`` exponential ordinates (mean 1) exceeds ``z``."""
    return float(-np.expm1(m * np.log1p(-np.exp(-z)))) if z < 700 else 0.0


def residual_peak(t: np.ndarray, r: np.ndarray, exclude_hz: list[tuple[float, float]],
                  fap: float = 1e-3, grid=True) -> dict | None:
    """Most significant line in the periodogram of residuals ``r`` (see ``periodogram``).

    Ordinates of white noise are exponential; with M independent frequencies the false-alarm
    probability of the largest is 1 − (1 − e^(−z))^M, the level taken from the median ordinate
    (robust to the line itself). Returns the peak (frequency in Hz, amplitude in the signal's
    unit, false-alarm probability) when that probability is below ``fap``.
    """
    f, p = periodogram(t, r, grid=grid)
    keep = np.ones(f.size, bool)
    for lo, hi in exclude_hz:
        keep &= ~((f >= lo) & (f <= hi))
    f, p = f[keep], p[keep]
    if f.size < 8:
        return None
    level = np.median(p) / np.log(2.0)  # mean of an exponential from its median
    i = int(np.argmax(p))
    prob = false_alarm(p[i] / level, f.size)
    if prob >= fap:
        return None
    amp = float(np.sqrt(4.0 * p[i] / t.size))  # N·A²/4 for a sinusoid
    return {"f_hz": float(f[i]), "amplitude": amp, "false_alarm": prob}


def refine_peak(f: np.ndarray, p: np.ndarray, i: int) -> float:
    """Peak frequency by a parabola through the log ordinates around index ``i``."""
    if 0 < i < p.size - 1:
        l, c, r = np.log(p[i - 1:i + 2] + 1e-300)
        den = l - 2 * c + r
        if den < 0:
            return float(f[i] + 0.5 * (l - r) / den * (f[i + 1] - f[i]))
    return float(f[i])
