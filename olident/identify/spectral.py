"""Frequency-domain helpers: uniform resampling, periodogram peak, matrix pencil, residual peaks.

These only *initialise* and *diagnose*; the estimates themselves come from fits on the real
(possibly uneven) time stamps.
"""
from __future__ import annotations

import numpy as np
from scipy import signal as sps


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
    _, s, vh = np.linalg.svd(Y, full_matrices=False)
    m = min(order, vh.shape[0])
    V = vh[:m].T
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


def residual_peak(t: np.ndarray, r: np.ndarray, exclude_hz: list[tuple[float, float]],
                  fap: float = 1e-3) -> dict | None:
    """Most significant line in the Lomb–Scargle periodogram of residuals ``r``.

    Ordinates of white noise are exponential; with M independent frequencies the false-alarm
    probability of the largest is 1 − (1 − e^(−z))^M. Returns the peak (frequency in Hz, amplitude
    in the signal's unit, false-alarm probability) when that probability is below ``fap``.
    """
    T = t[-1] - t[0]
    fs = 1.0 / np.median(np.diff(t))
    f = np.arange(1.0 / T, 0.5 * fs, 1.0 / T)
    keep = np.ones(f.size, bool)
    for lo, hi in exclude_hz:
        keep &= ~((f >= lo) & (f <= hi))
    f = f[keep]
    if f.size < 8:
        return None
    rr = r - r.mean()
    p = sps.lombscargle(t, rr, 2 * np.pi * f, normalize=False)
    level = np.median(p) / np.log(2.0)  # mean of an exponential from its median
    i = int(np.argmax(p))
    z = p[i] / level
    prob = float(-np.expm1(f.size * np.log1p(-np.exp(-z)))) if z < 700 else 0.0
    if prob >= fap:
        return None
    amp = float(np.sqrt(4.0 * p[i] / t.size))  # lombscargle(normalize=False) = N·A²/4 for a sinusoid
    return {"f_hz": float(f[i]), "amplitude": amp, "false_alarm": prob}
