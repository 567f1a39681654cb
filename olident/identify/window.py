"""Where the free decay is: release instant, end of the release transient, clipped samples.

The release is found from the energy of the oscillation, not from the largest sample step: the
record is band-passed around its dominant line and the release put at the start of the stretch
with the most excess energy, the maximum-sum segment of (band power − 4× its median). That sums
over many samples, so it stays put at low SNR where single-sample differences are all noise.
The fit then starts at the envelope's peak within two periods after it (a free decay is largest
at its start; a hand excitation before the release is left out) and after the release transient.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft as sp_fft, signal as sps
from scipy.ndimage import median_filter, uniform_filter1d

from olident.identify import spectral


DETECT_CHI2 = 3.29 ** 2     # an oscillation in a short decay: Δχ² over the best non-oscillating release


@dataclass(frozen=True)
class Onset:
    release_s: float       # where the free decay begins
    start_s: float         # first sample worth fitting: after the release transient
    f_hz: float            # dominant frequency of the record
    transient_s: float     # length of the release transient that was skipped
    reason: str = ""       # why the start is there, in words for the report


def _detrended(yu: np.ndarray) -> np.ndarray:
    # slow drift (thermal, bias) can outweigh a short decay in the periodogram: take a release
    # step and a cubic trend out first
    x = spectral.remove_step(yu)
    if x.size > 16:
        # Legendre columns on [-1, 1] are near-orthogonal: the normal equations of a cubic are
        # well conditioned, and cost a fraction of legfit's SVD on a long record
        V = np.polynomial.legendre.legvander(np.linspace(-1.0, 1.0, x.size), 3)
        x = x - V @ np.linalg.solve(V.T @ V, V.T @ x)
    return x


def butter_sos(order: int, freqs, btype: str, fs: float) -> np.ndarray:
    """scipy.signal.butter's design as second-order sections, one conjugate pole pair each.

    The same filter as ``butter(..., output="sos")``: its zeros, poles and gain, with the sections
    formed directly (poles in conjugate pairs, the real zeros two by two), which for these low
    orders costs a fifth of ``zpk2sos``'s general pairing.
    """
    z, p, k = sps.butter(order, freqs, btype=btype, fs=fs, output="zpk")
    upper = p[p.imag > 0]
    real = np.sort(p[p.imag == 0].real)
    if 2 * upper.size + real.size != p.size or real.size % 2 or np.any(np.abs(z.imag) > 1e-12) \
            or z.size != p.size:
        return sps.zpk2sos(z, p, k)      # a shape the direct pairing does not cover
    zr = np.sort(z.real)
    dens = [[1.0, -2.0 * q.real, abs(q) ** 2] for q in upper] + \
        [[1.0, -(a + b), a * b] for a, b in zip(real[0::2], real[1::2])]
    nums = [[1.0, -(a + b), a * b] for a, b in zip(zr[0::2], zr[1::2])]
    sos = np.array([n + d for n, d in zip(nums, dens)])
    sos[0, :3] *= k
    return sos


def dominant_line(t: np.ndarray, y: np.ndarray, despike_first: bool = True
                  ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Uniform copy of the record and the frequency of its free decay (Hz; NaN when none).

    Spikes (a bump, a bit error) are replaced by a 5-sample running median for this, but only
    where a cycle spans ≥ 20 samples, so that the median follows the line itself. The search
    starts at 2.5 cycles per record (a record must hold 3 after its release).
    """
    tu, yu, dt = spectral.uniform(t, y)
    T = float(tu[-1] - tu[0]) or dt
    x = _detrended(yu)
    cands = spectral.peak_candidates(x, dt, fmin=2.5 / T, k=4)
    if despike_first and cands and 1.0 / (cands[0] * dt) >= 20:
        clean = despike(yu)
        if np.ptp(clean) > 0:
            yu = clean
            x = _detrended(yu)
            cands = spectral.peak_candidates(x, dt, fmin=2.5 / T, k=4) or cands
    if not cands:
        return tu, yu, dt, float("nan")
    if len(cands) == 1:
        return tu, yu, dt, cands[0]
    # A free decay is a transient; mains hum and other steady lines are not. The strongest
    # periodogram peak is the line unless it is steady: then the strongest transient one is
    # (transient: a fifth or more of its band energy lies in one stretch above 4× the band's
    # median power, which a steady sinusoid never exceeds). The peak, not the transient energy,
    # ranks them: a higher mode with a larger but broader, faster-dying line stays second.
    for f in cands:
        if transient_fraction(x, dt, f) >= 0.2:
            return tu, yu, dt, f
    return tu, yu, dt, cands[0]


def transient_fraction(x: np.ndarray, dt: float, f: float) -> float:
    """Share of the band energy around ``f`` in its largest stretch above 4× the median power."""
    nyq = 0.5 / dt
    lo, hi = f / 1.25, min(f * 1.25, 0.95 * nyq)
    if not lo < hi:
        return 0.0
    sos = butter_sos(2, [lo, hi], "bandpass", 1.0 / dt)
    e = sps.sosfiltfilt(sos, x, padtype="even") ** 2
    total = float(e.sum())
    if not total > 0:
        return 0.0
    c = np.cumsum(e - 4.0 * np.median(e))
    return float(np.max(c - np.minimum.accumulate(np.minimum(c, 0.0)))) / total


def despike(y: np.ndarray, width: int = 5, k: float = 8.0) -> np.ndarray:
    """Replace isolated spikes (a bump, a bit error) by the running median, for detection only."""
    if y.size < 3 * width:
        return y
    med = median_filter(y, size=width, mode="nearest")
    r = y - med
    mad = 1.4826 * np.median(np.abs(r - np.median(r))) or 1e-300
    return np.where(np.abs(r) > k * mad, med, y)


def refine_release(tu: np.ndarray, yu: np.ndarray, coarse: int, per: int,
                   band: np.ndarray | None = None) -> int:
    """Sharpen the release on the unfiltered signal near the band-pass estimate ``coarse``.

    The band-pass smears the onset over about a period. On the raw samples, the record before the
    release is a constant plus noise of variance σ0², after it the variance is σ1² = r·σ0². The
    log-likelihood ratio of that change grows by x²/σ0²·(1 − 1/r) − ln r per sample, so the
    release is the start of the maximum-sum segment of x²/σ0² − ln r/(1 − 1/r) (a CUSUM).
    """
    lo = max(0, coarse - 3 * per)
    pre = yu[lo:max(lo + 1, coarse - per)]
    if pre.size < max(8, per // 2):
        return coarse
    level = np.median(pre)
    var = (1.4826 * np.median(np.abs(pre - level))) ** 2 or 1e-300
    # The decay's strongest period in the band within four periods after the coarse estimate (a
    # noise burst can start the energy segment a few periods early; the decay is where it peaks)
    ipk = coarse + per
    if band is not None:
        ipk = coarse + int(np.argmax(band[coarse:coarse + 4 * per] ** 2))
        ipk = max(ipk, coarse + per // 2)
    after = yu[ipk - per // 2:ipk + per // 2 + 1]
    if after.size < per // 2:
        return coarse
    r = float(np.mean((after - level) ** 2) / var)
    if r < 1.5:  # too weak a change to place it better than the band-pass did
        return coarse
    a, b = max(0, coarse - per), min(yu.size, ipk + per)
    excess = (yu[a:b] - level) ** 2 / var - np.log(r) / (1 - 1 / r)
    c = np.concatenate([[0.0], np.cumsum(excess)])
    iend = int(np.argmax(c))
    return a + (int(np.argmin(c[:iend + 1])) if iend > 0 else 0)


def band_noise_power(x: np.ndarray, dt: float, f0: float, sos, median_power: float) -> float:
    """Noise power at the output of the band-pass ``sos`` around ``f0``.

    The median band power is the noise's when the decay fills less than half the record; when it
    fills most of it (a long, lightly damped decay, a short lead) the median is the decay's own.
    So the noise density is also read from the periodogram beside the line (f0/3…f0/1.8 and
    1.8…3·f0: the median ordinate, robust to hum and the line's skirts), times the filter's noise
    bandwidth, and the smaller of the two taken.
    """
    n = x.size
    nfft = sp_fft.next_fast_len(n, real=True)          # a length with small factors: N log N always
    spec = sp_fft.rfft(x - x.mean(), nfft)
    p = (spec.real ** 2 + spec.imag ** 2) / n          # mean σ² for white noise of variance σ²
    f = np.fft.rfftfreq(nfft, dt)
    side = ((f >= f0 / 3) & (f <= f0 / 1.8)) | ((f >= 1.8 * f0) & (f <= min(3 * f0, 0.5 / dt)))
    if side.sum() < 8:
        return median_power
    density = float(np.median(p[side]) / np.log(2.0))
    # share of white-noise power the filter passes: Σh² of its impulse response (Parseval), taken
    # over 64 periods of its centre, where a band of ±60 % has long decayed
    impulse = np.zeros(min(n, 64 * int(np.ceil(1.0 / (f0 * dt))) + 64))
    impulse[0] = 1.0
    enbw = float(np.sum(sps.sosfilt(sos, impulse) ** 2))
    return min(median_power, density * enbw)


def _around_the_release(yu: np.ndarray, with_start: bool = False) -> tuple:
    """The stretch of a record that holds its short decay, and the noise sd (from the sample-to-
    sample differences), and (``with_start``) the stretch's first index. The decay's length L is
    the longer of its fall (from where the record leaves its lead level by 6 noise sd to the
    release step, the largest mean shift) and its end (its last sample 6 noise sd from the final
    level) after the step; the stretch runs from 2 L before the fall to 6 L after the step or the
    end. A long quiet lead or tail would bury a decay of a few cycles in noise."""
    n = yu.size
    d = np.diff(yu)
    noise = 1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(2.0) if n > 2 else 0.0
    if n < 64 or not noise > 0:
        return (yu, noise, 0) if with_start else (yu, noise)
    k = int(np.argmax(np.abs(np.cumsum(yu - yu.mean())[:-1]))) + 1          # the release step
    final = float(np.median(yu[-max(10, n // 10):]))
    away = np.flatnonzero(np.abs(uniform_filter1d(yu[k:] - final, 5)) > 6.0 * noise)
    # a decay whose overshoots stay within 6 sd ends at its step; its length is then read on the
    # lead's side, from where the record leaves its lead level
    end = k + int(away[-1]) if away.size else k
    lead = float(np.median(yu[:max(10, n // 10)]))
    near = np.flatnonzero(np.abs(uniform_filter1d(yu[:k] - lead, 5)) <= 6.0 * noise)
    leaves = int(near[-1]) if near.size else 0
    # after the step the decay's overshoots (within 6 sd at a low SNR) last several times as long
    # as the fall from the lead did: six lengths on that side, two before
    length = max(end - k, k - leaves, 16)
    i0 = max(0, min(k, leaves) - 2 * length)
    x = yu[i0:min(n, max(end, k) + 6 * length)]
    return (x, noise, i0) if with_start else (x, noise)


def velocity_line(t: np.ndarray, y: np.ndarray) -> float:
    """The line of a short, strongly damped decay, from the spectrum of its rate of change.

    Released from rest, a displacement with ζ ≳ 0.35 has no spectral peak at all: its spectrum is
    flat from zero to about ωn, and the release step's 1/f rises above it. Its rate of change has
    one, at ωn·√(1 − 2ζ²) (an acceleration's is at ωn itself): the periodogram of the stretch
    around the release times f², searched where the periodogram stands 30× above white noise of
    the record's noise sd, so that the f² does not lift the noise above the decay. NaN when
    nothing stands there.
    """
    _, yu, dt = spectral.uniform(t, y)
    x, noise = _around_the_release(despike(yu))
    if x.size < 32 or not noise > 0:
        return float("nan")
    x = x - float(np.median(x[-max(4, x.size // 8):]))    # its final level (the displacement is continuous
    w = np.hanning(x.size)                                  # at a release from rest: no step to take out)
    nfft = sp_fft.next_fast_len(8 * x.size, real=True)
    spec = sp_fft.rfft(x * w, nfft)
    p = spec.real ** 2 + spec.imag ** 2
    f = np.fft.rfftfreq(nfft, dt)
    floor = noise ** 2 * float(np.sum(w ** 2))
    ok = np.flatnonzero((f >= 1.5 / (x.size * dt)) & (f < 0.45 / dt) & (p > 30.0 * floor))
    if not ok.size:
        return float("nan")
    return float(f[ok[int(np.argmax(p[ok] * f[ok] ** 2))]])


def short_decay_line(t: np.ndarray, y: np.ndarray, grid_samples: int = 1024) -> tuple[float, float]:
    """(f_hz, release_s) of a short, strongly damped decay, fitted in the time domain; NaNs when none.

    With one or two visible cycles neither the record's spectrum nor its rate of change may peak
    near the line (at ζ = 0.5 the rate's peak is broad and a long lead or tail's step outweighs
    it). So around the release (``_around_the_release``) the decay itself is fitted:

        y = d + a  before t_r,   d + e^(−ατ)·(a·cos ωd τ + b·sin ωd τ)  after (τ = t − t_r)

    continuous at the release, which holds a release from rest (b = aα/ωd) and a strike (a = 0,
    the lead at the final level) alike. The three amplitudes come by linear least squares for each (t_r, ζ, ωd) of a coarse grid on a copy
    block-averaged to at most ``grid_samples`` samples (so the cost does not grow with the rate),
    the best polished by least squares. A line is returned only when the oscillation explains
    ``DETECT_CHI2`` noise variances more than the same release decaying without one (ζ ≥ 1: two
    exponentials) — 3.29² (p ≈ 10⁻³ for one more parameter), the fit's later checks judge the rest.
    """
    from scipy.optimize import least_squares   # imported here: start-up; only short decays need it

    tu, yu, dt = spectral.uniform(t, y)
    x, noise, i0 = _around_the_release(despike(yu), with_start=True)
    nan = (float("nan"), float("nan"))
    if x.size < 32 or not noise > 0:
        return nan
    q = max(1, int(np.ceil(x.size / grid_samples)))
    m = x.size // q
    xb = x[:m * q].reshape(m, q).mean(axis=1)
    tb = (np.arange(m) * q + 0.5 * (q - 1)) * dt
    sd = noise / np.sqrt(q)

    def resid(tr, al, wd):
        tau = tb - tr
        on = tau >= 0
        ts = np.where(on, tau, 0.0)
        env = np.exp(-al * ts)       # 1 before the release: the record is continuous there
        A = np.column_stack([np.ones(m), env * np.cos(wd * ts), np.where(on, env * np.sin(wd * ts), 0.0)])
        coef, *_ = np.linalg.lstsq(A, xb, rcond=None)
        return xb - A @ coef

    span = tb[-1] - tb[0]
    periods = np.geomspace(4 * q * dt, span, 20)
    best = (np.inf, None)
    for tr in np.linspace(tb[0], tb[0] + 0.8 * span, 16):
        for P in periods:
            wn = 2 * np.pi / P
            for zeta in (0.05, 0.2, 0.4, 0.6, 0.8):
                r = resid(tr, zeta * wn, wn * np.sqrt(1 - zeta ** 2))
                ss = float(r @ r)
                if ss < best[0]:
                    best = (ss, (tr, zeta * wn, wn * np.sqrt(1 - zeta ** 2)))
    tr, al, wd = best[1]
    # t_r in grid samples, offset to stay positive: least_squares' difference steps are relative,
    # and a quarter sample is the step that sees the release move
    u0 = tr / (q * dt) + 1.0
    fit = least_squares(lambda p: resid((p[0] - 1.0) * q * dt, np.exp(min(p[1], 50.0)),
                                        np.exp(min(p[2], 50.0))) / sd,
                        [u0, np.log(al), np.log(wd)], diff_step=[0.25 / u0, 1e-4, 1e-4])
    tr, al, wd = (fit.x[0] - 1.0) * q * dt, float(np.exp(fit.x[1])), float(np.exp(fit.x[2]))
    ss_osc = 2 * fit.cost
    ss_exp = overdamped_chi2(tb, xb, sd, al, tr)   # the same release without oscillation
    if not (np.isfinite(ss_osc) and ss_exp - ss_osc > DETECT_CHI2 and wd * dt < 0.5 * np.pi
            and tb[0] <= tr <= tb[-1]):
        return nan
    return wd / (2 * np.pi), float(tu[0] + (i0 * dt) + tr)


def exponential_resid(tb, xb, tr, l1, l2, w=None):
    """Residuals of a release at ``tr`` decaying without oscillation, e^(−λ1 τ) and e^(−λ2 τ)
    (λ1 = λ2: critically damped, τ·e^(−λτ)), continuous there (the lead at the sum of the
    terms), the amplitudes fitted by (``w``-weighted) linear least squares."""
    tau = tb - tr
    on = tau >= 0
    ts = np.where(on, tau, 0.0)
    e1 = np.exp(-l1 * ts)            # 1 before the release: the record is continuous there
    e2 = e1 * ts if l1 == l2 else np.exp(-l2 * ts)
    A = np.column_stack([np.ones(tb.size), e1, e2])
    Aw = A * w[:, None] if w is not None else A
    # the 3×3 normal equations, solved by lstsq so that two equal rates (or a release before the
    # first sample, where e1 and the constant may be one) leave a minimum-norm answer
    coef, *_ = np.linalg.lstsq(Aw.T @ A, Aw.T @ xb, rcond=1e-12)
    return xb - A @ coef


def overdamped_chi2(tb, xb, sd, rate, near=None, w=None) -> float:
    """The least χ² (in noise variances ``sd``²) of a decay without oscillation (ζ ≥ 1), its two
    rates on a grid from ``rate``/8 up to 8× it or a sample's (a step), its release anywhere in the
    first third of the samples or before them (a window placed from a misread line can start
    before the release), by its largest jump there, or (``near``) by the oscillation's own release;
    the best polished, the release with the rates: the comparison must give the non-oscillating
    decay every freedom the oscillating one had."""
    dtb = float(np.median(np.diff(tb))) if tb.size > 1 else 1.0
    lams = np.geomspace(rate / 8, max(rate * 8, 2.0 / dtb), 14)
    third = max(2, tb.size // 3)
    jump = int(np.argmax(np.abs(np.diff(xb[:third]))))
    trs = [tb[0] - dtb] + list(tb[0] + np.linspace(0.03, 0.33, 8) * (tb[-1] - tb[0])) \
        + list(tb[max(0, jump - 1):jump + 3] - 0.5 * dtb) \
        + ([near + k * dtb for k in (-2, -1, 0, 1, 2)] if near is not None else [])
    from scipy.optimize import least_squares   # imported here: start-up; only well-damped fits need it

    sw = np.sqrt(w) if w is not None else 1.0
    best = min((float(np.sum((sw * exponential_resid(tb, xb, r, l1, l2, w)) ** 2)), r, l1, l2)
               for r in trs for i, l1 in enumerate(lams) for l2 in lams[i:])
    # the grid's rates are 40 % apart and its releases a few % of the window: polish the rates (as
    # λ1 and λ2/λ1 ≥ 1) and the release (in samples, offset to keep the difference steps relative)
    _, r, l1, l2 = best
    u0 = (r - tb[0]) / dtb + 10.0

    def resid(p):
        return sw * exponential_resid(tb, xb, tb[0] + (p[2] - 10.0) * dtb, np.exp(np.clip(p[0], -50, 50)),
                                      np.exp(np.clip(p[0] + p[1] ** 2, -50, 50)), w)
    res = least_squares(resid, [np.log(l1), np.sqrt(np.log(l2 / l1)) + 1e-3, u0],
                        diff_step=[1e-4, 1e-4, 0.25 / max(u0, 1.0)])
    return min(best[0], 2 * float(res.cost)) / sd ** 2


def find_onset(t: np.ndarray, y: np.ndarray, f_hz: float | None = None) -> Onset:
    """Release instant and fit start of a free-decay record (times in the record's seconds).

    With ``f_hz`` (a short decay's line from ``velocity_line``) that line is used, and the start is
    never put past where the decay's envelope has fallen to a third of its peak: skipping a
    transient must not skip the decay."""
    if f_hz is None:
        tu, yu, dt, f0 = dominant_line(t, y)
    else:
        tu, yu, dt = spectral.uniform(t, y)
        f0 = f_hz
    if not np.isfinite(f0) or f0 <= 0:
        return Onset(float(t[0]), float(t[0]), float("nan"), 0.0)
    period = 1.0 / f0
    nyq = 0.5 / dt
    lo, hi = f0 / 1.6, min(f0 * 1.6, 0.95 * nyq)
    sos = butter_sos(2, [lo, hi], "bandpass", 1.0 / dt)
    x = yu - np.median(yu)
    band = sps.sosfiltfilt(sos, x, padtype="even")
    # The release is looked for in a causal band-pass: its response never comes before its input,
    # so the energy of the decay cannot leak to before the release (a zero-phase filter smears it
    # periods earlier, far above the noise on a clean record). It lags by under a period; the
    # CUSUM on the raw samples then puts the release where the variance changes.
    per = max(1, int(round(period / dt)))
    # start the filter settled on the level of the first quarter period (not on the first
    # sample alone, whose noise would ring through the first periods like a release would); a
    # band-pass passes no constant, so that is the zero state on the record less that level
    causal = sps.sosfilt(sos, x - float(np.mean(x[:max(1, per // 4)])))
    excess = causal ** 2 - 4.0 * band_noise_power(x, dt, f0, sos, float(np.median(causal ** 2)))
    # the filter settles at the record's start: let half a period there count for nothing
    edge = max(1, per // 2)
    excess[:edge] = np.minimum(excess[:edge], 0.0)
    csum = np.concatenate([[0.0], np.cumsum(excess)])
    iend = int(np.argmax(csum))
    irel = int(np.argmin(csum[:iend + 1])) if iend > 0 else 0
    if irel <= edge:  # the record starts in the decay (no quiet lead)
        irel = 0
    else:
        irel = refine_release(tu, yu, min(irel, tu.size - 1), per, causal)
    release = float(tu[irel])
    env = uniform_filter1d(np.abs(sps.hilbert(band, sp_fft.next_fast_len(band.size))[:band.size]), per,
                           mode="nearest")
    ipk = irel + int(np.argmax(env[irel:irel + 2 * per + 1]))

    # Transient: high-frequency content (above 2·f0) after the release, e.g. the shock of the
    # weight coming off. Skip until its envelope is back to its own floor, at least half a period.
    # half a period at least, also where the record starts at the release itself (a ramp or a tap
    # may still be acting there: it cannot be told from a record that starts mid-decay)
    transient = 0.5 * period
    reason = f"half a period of the {f0:.3g} Hz line the window was placed from (the least skipped)"
    if 2.5 * f0 < 0.9 * nyq:
        sos_hp = butter_sos(2, 2.5 * f0, "highpass", 1.0 / dt)
        hp = np.abs(sps.sosfiltfilt(sos_hp, yu))
        hpe = uniform_filter1d(hp, max(1, per // 2), mode="nearest")
        hfloor = 3.0 * np.median(hpe)
        after = np.flatnonzero((tu > release) & (hpe > hfloor))
        if after.size:
            # last contiguous stretch of elevated HF energy that starts near the release
            runs = np.split(after, np.flatnonzero(np.diff(after) > 1) + 1)
            first = runs[0]
            if tu[first[0]] - release < period and tu[first[-1]] - release > transient:
                transient = float(tu[first[-1]] - release)
                reason = (f"after the release transient: energy above {2.5 * f0:.3g} Hz (higher modes, a "
                          "strike's or release's broad band) back at its floor")
    # skipped at most five periods, or (a lightly damped line, a fork's slow fundamental under its
    # fast higher modes) until the decay's envelope has fallen to half its peak
    half = np.flatnonzero(env[ipk:] < 0.5 * env[ipk])
    longest = max(5.0 * period, float(tu[ipk + half[0]]) - release if half.size else 0.0)
    if transient > longest:
        transient = longest
        reason = (f"{transient / period:.3g} periods after the release, the most skipped (the decay at half its "
                  "amplitude); high-frequency energy lasts longer")
    start = release + transient
    # A free decay is largest at its start. If the envelope still grows well past the transient,
    # the record began with an excitation (a hand, a pull): start at its peak instead.
    i_start = min(int(np.searchsorted(tu, start)), tu.size - 1)
    if ipk > i_start and env[ipk] > 1.5 * env[i_start]:
        start = float(tu[ipk])
        reason = "at the envelope's peak: the record begins with an excitation that grows after the release"
    if f_hz is not None:
        below = np.flatnonzero(env[ipk:] < env[ipk] / 3.0)
        if below.size and tu[ipk + below[0]] < start:
            start = max(release, float(tu[ipk + below[0]]))
            transient = start - release
            reason = "before a short decay's envelope falls to a third of its peak"
    start = float(t[np.searchsorted(t, start)]) if start <= t[-1] else float(t[-1])
    return Onset(release, start, float(f0), transient, reason)


def isolated(far: np.ndarray, longest: int = 2) -> np.ndarray:
    """The samples of ``far`` that come in runs of at most ``longest`` (a glitch, not a burst)."""
    mask = np.zeros(far.size, bool)
    idx = np.flatnonzero(far)
    if idx.size == 0:
        return mask
    starts = np.r_[0, np.flatnonzero(np.diff(idx) > 1) + 1]
    ends = np.r_[starts[1:], idx.size]
    for a, b in zip(starts, ends):
        if b - a <= longest:
            mask[idx[a:b]] = True
    return mask


def gross_spikes(y: np.ndarray, factor: float = 10.0) -> np.ndarray:
    """Isolated samples ``factor``× farther from the median than the record's 99.5th percentile.

    Only gross glitches (a bit error, 1e300 from a broken driver), before anything is fitted: a
    decay's own extremes sit at the top of that percentile, never ten times beyond it. Finer
    glitches are found in the residuals of the first fit (``residual_spikes``).
    """
    dev = np.abs(y - np.median(y))
    scale = float(np.percentile(dev, 99.5))
    if not scale > 0:
        return np.zeros(y.size, bool)
    return isolated(dev > factor * scale)


def residual_spikes(r: np.ndarray, k: float = 12.0) -> np.ndarray:
    """Isolated residuals beyond k robust sd (1.4826·MAD) that are also sharp: beyond k robust
    sd of the second difference r_i − (r_(i−1) + r_(i+1))/2. White noise never gets there; the
    crest of a smooth leftover oscillation (a second mode) is never sharp."""
    if r.size < 5:
        return np.zeros(r.size, bool)
    sd = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    d2 = np.zeros(r.size)
    d2[1:-1] = r[1:-1] - 0.5 * (r[:-2] + r[2:])
    sd2 = 1.4826 * float(np.median(np.abs(d2[1:-1] - np.median(d2[1:-1]))))
    if not (sd > 0 and sd2 > 0):
        return np.zeros(r.size, bool)
    return isolated((np.abs(r) > k * sd) & (np.abs(d2) > k * sd2))


def clipped_mask(y: np.ndarray) -> np.ndarray:
    """Samples sitting on the record's own rails (saturated sensor or ADC).

    A rail is the extreme value repeated in runs: at least 3 samples equal to the maximum (or the
    minimum), two of them consecutive, held at two crests or more. A smooth decay touches its
    extreme at one crest, where a coarse quantisation can tie several samples: that crest is real,
    and kept (a decay clipped at its first crest only loses little to it).
    """
    mask = np.zeros(y.size, bool)
    span = float(np.ptp(y)) or 1.0
    for extreme in (y.max(), y.min()):
        at = np.abs(y - extreme) <= 1e-9 * span
        if at.sum() >= 3 and np.any(at[1:] & at[:-1]) and _runs(at) >= 2:
            mask |= at
    # A record that sits mostly on its extremes is a step, or a decay clipped hard: a clipped decay
    # swings from one rail to the other again and again (three runs on each at least), a step does not
    if mask.mean() >= 0.25 and min(_runs(np.abs(y - y.max()) <= 1e-9 * span),
                                    _runs(np.abs(y - y.min()) <= 1e-9 * span)) < 3:
        return np.zeros(y.size, bool)
    return mask


def _runs(at: np.ndarray) -> int:
    """How many separate runs of True ``at`` holds."""
    return int(np.count_nonzero(at[1:] & ~at[:-1]) + (1 if at.size and at[0] else 0))
