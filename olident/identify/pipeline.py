"""From a free-decay record to ωn, ζ, k, c with uncertainty, the bound and the diagnostics."""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from olident.identify import binning, decay, methods, nls, spectral, window
from olident.constants import G
from olident.errors import IdentificationError
from olident.identify.result import UNITS, FitResult, Param, Window

log = logging.getLogger(__name__)
MIN_CYCLES = 3.0          # a record must hold this many cycles after the release
MIN_WINDOW_CYCLES = 2.0   # and the fit window at least this many




BIN_ABOVE = 20_000        # windows longer than this many samples are fitted on block means
MIN_BLOCK = 2             # … when a block holds at least this many samples
PER_CYCLE = 16            # block means per cycle when a record sampled far above its line is binned
MAX_DEGREE = 5            # drift: the offset polynomial goes up to degree 5
DRIFT_FAP = 1e-3          # … each degree kept only when significant at this level
MIN_TIME_CONSTANTS = 0.3  # a window shorter than this many 1/α determines ωn but not ζ
MAINS_HZ = (50.0, 60.0)
MAX_HARMONIC = 40         # mains harmonics looked for: up to 2 kHz (2.4 kHz at 60 Hz)
MAX_GRID_FACTOR = 4       # a record may span at most this many times its samples' median step × N
HUM_FAP = 1e-3
ALIAS_FRACTION = 0.5      # a line above this fraction of Nyquist may be an alias


@dataclass
class _Window:
    """The fit window at the full rate and its binned copy (see module ``binning``)."""
    tau: np.ndarray          # full-rate stamps − t0 (s)
    y: np.ndarray            # full-rate samples (hum removed once it is known)
    b: binning.Binned


def _window(t, y, t0, t1, f_hz, dt) -> _Window:
    sel = (t >= t0) & (t <= t1)
    tau, yw = t[sel] - t0, y[sel]
    q = binning.factor(f_hz, dt, PER_CYCLE) if tau.size > BIN_ABOVE else 1
    q = q if q >= MIN_BLOCK else 1  # blocks of two or three samples save little
    return _Window(tau, yw, binning.bin_means(tau, yw, q * dt))


def identify(t: np.ndarray, y: np.ndarray, *, method: str = "nls", modes: int = 1,
             start_s: float | None = None, end_s: float | None = None,
             mass_kg: float | None = None, mass_sd_kg: float = 0.0, sag_m: float | None = None,
             unit: str = "", diagnostics: bool = True, hum: bool = True, drift: bool = True) -> FitResult:
    """Identify one free decay.

    Parameters
    ----------
    t, y : sample times (s, strictly increasing, may be uneven) and signal (any unit).
    method : ``nls`` | ``logdec`` | ``hilbert`` | ``ode``.
    modes : 1, or 2 to fit a second mode beside the main one.
    start_s, end_s : override the automatic window (same clock as ``t``).
    mass_kg, mass_sd_kg : the vibrating mass and its sd; gives k and c.
    sag_m : static mid-span sag of the test weight; gives the static stiffness m·g/sag.
    diagnostics : run the amplitude-dependence, start-sweep and residual-mode checks.
    hum : look for mains hum (50/60 Hz and harmonics) in the residuals and remove it.
    drift : let significance tests choose a polynomial offset (degree 0–5) for slow drift.

    Cost: O(N log N) time and O(N) memory in the record length N. Records sampled far above
    their line are fitted on block means (exactly the same damped cosine, white noise of
    variance σ²/q); the bound, the residual checks and the noise are taken on every sample.
    """
    if method not in methods.METHODS:
        raise IdentificationError(f"unknown method {method!r}; choose one of {', '.join(methods.METHODS)}")
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    warnings: list[str] = []
    if t.size < 20:
        raise IdentificationError(f"only {t.size} samples; a free decay needs at least 20")

    if not np.all(np.isfinite(t)) or not np.all(np.isfinite(y)):
        raise IdentificationError("the record holds NaN or infinite values")
    if np.ptp(y) == 0:
        raise IdentificationError(f"the signal is constant ({y[0]:g} {unit}): nothing moves, nothing to fit")
    if np.any(np.diff(t) <= 0):
        raise IdentificationError("the time stamps must increase strictly")
    clipped = window.clipped_mask(y)
    if clipped.any():
        warnings.append(f"{int(clipped.sum())} samples sit on the signal's rails (saturated at "
                        f"{y[clipped].min():g}…{y[clipped].max():g} {unit}); they are left out of the fit")
        t_fit, y_fit = t[~clipped], y[~clipped]
    else:
        t_fit, y_fit = t, y
    spikes = window.gross_spikes(y_fit)
    n_glitch, first_glitch = int(spikes.sum()), None
    if n_glitch:
        i = int(np.flatnonzero(spikes)[0])
        first_glitch = (float(t_fit[i]), float(y_fit[i]))
        t_fit, y_fit = t_fit[~spikes], y_fit[~spikes]
    grid = spectral.uniform_grid(t_fit)
    dt = grid[0] if grid is not None else float(np.median(np.diff(t_fit)))
    span_steps = float(t_fit[-1] - t_fit[0]) / dt
    if span_steps > MAX_GRID_FACTOR * t_fit.size + 1000:
        # the spectral stages work on a uniform copy: long gaps would make it huge
        gaps = np.diff(t_fit)
        i = int(np.argmax(gaps))
        raise IdentificationError(
            f"the record has long gaps: it spans {t_fit[-1] - t_fit[0]:.6g} s, {span_steps:.3g} median steps "
            f"of {dt:.3g} s, with only {t_fit.size} samples (the longest gap {gaps[i]:.6g} s after "
            f"t = {t_fit[i]:.6g} s); fit a stretch without long gaps (start/end)")

    onset = window.find_onset(t_fit, y_fit)
    if not np.isfinite(onset.f_hz):
        raise IdentificationError("no oscillation found: the record has no spectral line to fit")
    automatic = start_s is None
    t0 = onset.start_s if automatic else float(start_s)
    t_last = float(t_fit[-1]) if end_s is None else min(float(end_s), float(t_fit[-1]))
    if start_s is not None and not (t_fit[0] <= start_s < t_fit[-1]):
        raise IdentificationError(f"start {start_s:g} s is outside the record ({t_fit[0]:g}…{t_fit[-1]:g} s)")
    if end_s is not None and end_s <= t0:
        raise IdentificationError(f"end {end_s:g} s is not after the window start {t0:g} s")
    release = onset.release_s if automatic else t0
    if not automatic and t0 < onset.release_s - 0.25 / onset.f_hz:
        raise IdentificationError(
            f"start {t0:.3f} s is before the release found at {onset.release_s:.3f} s: the samples before "
            f"it are no free decay; start at or after {onset.release_s:.3f} s")

    def too_short(f_hz):
        cycles = (t_last - release) * f_hz
        if cycles < MIN_CYCLES:
            return IdentificationError(
                f"the record holds only {cycles:.1f} cycles of its {f_hz:.3g} Hz line after the release "
                f"at {release:.3f} s; at least {MIN_CYCLES:g} are needed (record a longer decay)")
        if (t_last - t0) * f_hz < MIN_WINDOW_CYCLES:
            return IdentificationError(
                f"the window {t0:.3f}…{t_last:.3f} s holds only {(t_last - t0) * f_hz:.1f} cycles; at "
                f"least {MIN_WINDOW_CYCLES:g} are needed (set an earlier start or a later end)")
        return None

    if end_s is not None and too_short(onset.f_hz):  # a window the user cut too short: say so first
        raise too_short(onset.f_hz)
    win = _window(t_fit, y_fit, t0, t_last, onset.f_hz, dt)
    b = win.b
    try:
        if b.tau.size < 8:
            raise ValueError(f"only {b.tau.size} samples in the window")
        fit = nls.fit_decay(b.tau, b.y, f_hint=onset.f_hz, weights=b.w)
    except ValueError as exc:
        raise (too_short(onset.f_hz) or _no_oscillation(t_fit, y_fit, unit, str(exc))) from None

    # Is there an oscillation at all? Then is the record long enough?
    f_fit = float(fit.theta[3] / (2 * np.pi))
    if (b.tau[-1] - b.tau[0]) * f_fit < 1.0:
        raise _no_oscillation(t_fit, y_fit, unit, f"the best damped cosine ({f_fit:.3g} Hz) makes less "
                              "than one cycle in the window")
    _check_significance(b, fit, t_fit, y_fit, unit)
    # glitches the first fit shows: isolated residuals far beyond the noise; out, and fit again
    glitch = window.residual_spikes(win.y - _predict(win, fit))
    if glitch.any():
        t_bad = win.tau[glitch] + t0
        if first_glitch is None:
            first_glitch = (float(t_bad[0]), float(win.y[glitch][0]))
        n_glitch += int(glitch.sum())
        keep = ~np.isin(t_fit, t_bad)
        t_fit, y_fit = t_fit[keep], y_fit[keep]
        grid = spectral.uniform_grid(t_fit)
        win = _window(t_fit, y_fit, t0, t_last, f_fit, dt)
        fit = _refit(win, fit)
        f_fit = float(fit.theta[3] / (2 * np.pi))
    if n_glitch:
        warnings.append(f"{n_glitch} isolated glitch sample(s) left out of the fit (first at t = "
                        f"{first_glitch[0]:.6g} s, value {first_glitch[1]:.4g}{' ' + unit if unit else ''}: far "
                        "from its neighbours and from the fit, a spike or a bit error)")
    err = too_short(f_fit)
    if err:
        raise err
    if abs(f_fit - onset.f_hz) > 0.25 * onset.f_hz:  # binned for another line: bin again for this one
        win = _window(t_fit, y_fit, t0, t_last, f_fit, dt)
        fit = _refit(win, fit)
        f_fit = float(fit.theta[3] / (2 * np.pi))
    degree = _drift_degree(win.b, fit, warnings) if drift else 0
    if degree:
        fit = _refit(win, fit, degree)
    period = 1.0 / f_fit
    amp0, alpha = decay.amplitude(decay.ungain(fit.theta, win.b.width, win.b.q)), float(fit.theta[2])
    if alpha < 0 and fit.cov[2, 2] > 0 and alpha < -3 * np.sqrt(fit.cov[2, 2]):
        raise IdentificationError(
            f"the {f_fit:.3g} Hz oscillation grows over {t0:.3f}…{t_last:.3f} s (α = {alpha:.3g} ± "
            f"{np.sqrt(fit.cov[2, 2]):.2g} 1/s): not a free decay (is the line still being excited?)")
    # End of the window: where the envelope meets the noise floor (kept ≥ 3 cycles).
    floor = min(fit.sigma, _raw_sigma(win, fit)) if win.b.q > 1 else fit.sigma
    if end_s is None and amp0 > floor and alpha > 0:
        t_end = t0 + max(np.log(amp0 / floor) / alpha, MIN_CYCLES * period)
        if t_end < t_last - period:
            t_last = float(t_end)
            win = _window(t_fit, y_fit, t0, t_last, f_fit, dt)
            fit = _refit(win, fit, degree)

    # Mains hum: lines at 50/60 Hz multiples in the full-rate residuals, removed and refitted;
    # a mains line on the decay's own frequency, seen in the record's quiet parts, fitted with it.
    hum_lines: list[dict] = []
    if hum:
        hum_lines = _remove_hum(win, fit, grid is not None, f_fit, warnings, unit)
        # the quiet parts: the lead as it is, the tail with the decay's own extrapolation taken
        # out (a coherent tail below the noise still stands out in a periodogram)
        lead = t_fit < release - 0.5 * period
        tail = t_fit > t_last + 2 * period
        th_raw = decay.ungain(fit.theta, win.b.width, win.b.q)
        r_q = np.concatenate([y_fit[lead] - np.median(y_fit[lead]) if lead.any() else np.zeros(0),
                              y_fit[tail] - decay.model(t_fit[tail] - t0, th_raw)])
        on_line = _hum_on_line(np.concatenate([t_fit[lead], t_fit[tail]]), r_q, f_fit,
                               float(win.tau[-1]), warnings)
        if hum_lines or on_line:
            win.b = binning.bin_means(win.tau, win.y, win.b.width)
            lines = tuple(h["f_hz"] for h in on_line)
            fit = _refit(win, fit, degree, poly0=None if lines else fit.poly, lines=lines)
            for h, a in zip(on_line, fit.line_amplitudes()):
                h.update(amplitude=a, unit=unit)
            if on_line:
                u = f" {unit}" if unit else ""
                warnings.append("mains hum on the decay's own line, seen where the record is quiet, fitted "
                                "with the decay as a steady sinusoid: " + ", ".join(
                                    f"{h['f_hz']:.3f} Hz ({h['amplitude']:.3g}{u})" for h in on_line))
            hum_lines = hum_lines + on_line
    fdom = float(fit.theta[3] / (2 * np.pi))

    second = None
    if modes == 2:
        win, fit, second = _two_modes(win, fit, t_fit, y_fit, t0, dt, degree, unit, hum_lines)
    b = win.b
    drift_curve = fit.offset_curve(b.tau)
    yb = b.y - drift_curve              # the binned window with the drift taken out
    # The noise: on a binned window two white-noise readings exist, the raw samples' residual sd
    # and the block means' (per raw sample). Slow, coloured residue (wander) inflates the second,
    # noise above the blocks' band the first; neither reaches the decay's own frequency, so the
    # smaller one is used for the covariance and the bound, and the coloured-noise check on that
    # same residual widens the errors where the density at f0 is higher still.
    r_full = win.y - _predict(win, fit)
    sigma_raw = _raw_sigma(win, fit, r_full)
    use_raw = b.q > 1 and sigma_raw < fit.sigma
    sigma = sigma_raw if use_raw else fit.sigma   # per raw sample
    sigma_b = sigma / np.sqrt(b.q)                # per block mean

    # The chosen estimator
    try:
        if method == "nls":
            est = methods.Estimate(float(fit.theta[2]), float(fit.theta[3]),
                                   fit.cov[2:4, 2:4] * (sigma / fit.sigma) ** 2, fit.theta, sigma_b)
        elif method == "logdec":
            est = methods.estimate_logdec(b.tau, yb, fdom, sigma_b)
        elif method == "hilbert":
            est = methods.estimate_hilbert(b.tau, yb, fdom, float(fit.theta[-1]), sigma_b)
        else:
            start = methods.Estimate(float(fit.theta[2]), float(fit.theta[3]), fit.cov[2:4, 2:4],
                                     fit.theta[[0, 1, 2, 3, -1]], sigma_b)
            est = methods.estimate_ode(b.tau, yb, start, weights=b.w)
    except methods.NoOscillation as exc:
        raise IdentificationError(f"method {method}: {exc} ({t0:.3f}…{t_last:.3f} s)") from None

    if use_raw:
        inflate = _coloured_noise_factor(win.tau, r_full, fdom, warnings, exclude=[h["f_hz"] for h in hum_lines])
    else:
        resid_b = (yb - decay.model(b.tau, fit.theta)) * (np.sqrt(b.w) if b.w is not None else 1.0)
        inflate = _coloured_noise_factor(b.tau, resid_b, fdom, warnings, exclude=[h["f_hz"] for h in hum_lines])
    q = decay.modal_quantities(est.alpha, est.omega_d, est.cov * inflate ** 2)
    params = {name: Param(v, sd, UNITS[name]) for name, (v, sd) in q.items()}
    wn, sd_wn = q["omega_n"]
    al, sd_al = q["alpha"]
    T_w = float(win.tau[-1] - win.tau[0])
    theta_raw = decay.ungain(est.theta, b.width, b.q)
    bound = decay.crlb(win.tau, theta_raw, sigma, degree=degree, span=fit.span, lines=fit.lines)
    bound = {k: bound[k] for k in ("omega_n", "zeta", "omega_d", "alpha", "f_n")}
    # ζ is not determined when the fitted decay rate is not positive, or when even a rate 2 sd
    # above it leaves fewer than MIN_TIME_CONSTANTS time constants in the window (the record is
    # too short for the damping, whatever the noise). A merely noisy α (low SNR) is still given,
    # with its wide interval.
    up = max(al, 0.0) + 1.96 * sd_al
    determined = al > 0 and (al + 2 * sd_al) * T_w >= MIN_TIME_CONSTANTS
    undetermined = None
    if not determined:
        undetermined = {"alpha_estimate": al, "alpha_stderr": sd_al, "time_constants_in_window": al * T_w,
                        "zeta_upper_95": up / wn, "zeta_crlb": bound["zeta"], "alpha_crlb": bound["alpha"]}
        why = (f"α = {al:.3g} ± {sd_al:.2g} 1/s is not above 0" if al <= 0 else
               f"the window holds {al * T_w:.2g} time constants, fewer than {MIN_TIME_CONSTANTS:g} even at α + 2 sd: "
               "so small a fall of the envelope is as much drift, sensor gain or nonlinearity as damping")
        warnings.append(
            f"the decay is far longer than the window ({T_w:.3g} s; {why}): ωn is determined, ζ and c are "
            f"not; ζ < {up / wn:.3g} at 95 % (the bound on ζ is {bound['zeta']:.2g}); record a longer decay "
            "for the damping")
        for name in ("zeta", "alpha"):
            params[name] = Param(float("nan"), float("nan"), UNITS[name], determined=False)
    if mass_kg is not None:
        # k = m·ωn², c = 2·m·α; the mass sd enters in quadrature with the fit's.
        k = mass_kg * wn ** 2
        sd_k = np.hypot(wn ** 2 * mass_sd_kg, 2 * mass_kg * wn * sd_wn)
        params["k"] = Param(k, sd_k, UNITS["k"])
        if determined:
            params["c"] = Param(2 * mass_kg * al, np.hypot(2 * al * mass_sd_kg, 2 * mass_kg * sd_al), UNITS["c"])
        else:
            params["c"] = Param(float("nan"), float("nan"), UNITS["c"], determined=False)
    if second is not None:
        for name in ("omega_n", "f_n", "zeta"):
            v, sd = second["quantities"][name]
            params[f"{name}_2"] = Param(v, sd, UNITS[f"{name}_2"])
    if mass_kg is not None:  # the fit's own limit for k and c, with the mass taken as exact
        bound["k"] = 2 * mass_kg * wn * bound["omega_n"]
        bound["c"] = 2 * mass_kg * bound["alpha"]
    amp_start = decay.amplitude(theta_raw)
    snr_db = float(10 * np.log10(amp_start ** 2 / (2 * sigma ** 2)))
    if not 0.01 <= fdom <= 1000.0:
        warnings.append(f"the line is at {fdom:.4g} Hz, far outside the 0.01–1000 Hz of overhead lines and "
                        "their rigs: check the time column's unit (the header's, or time_unit)")
    nyq = 0.5 / dt
    if fdom > ALIAS_FRACTION * nyq:
        warnings.append(
            f"the line at {fdom:.4g} Hz lies at {fdom / nyq:.0%} of the Nyquist frequency ({nyq:.4g} Hz), "
            f"fewer than {2 / ALIAS_FRACTION:.0f} samples per cycle: it may be an alias of a line at "
            f"{1 / dt - fdom:.4g} Hz or higher; check the sensor's rate and anti-alias filter")

    result_extra = dict(est.extra)
    result_extra.pop("fit", None)
    if b.q > 1:
        result_extra["binned"] = {"samples_per_block": b.q, "block_s": b.width, "blocks": int(b.tau.size)}
    amp_dep = sweep = stiffness = None
    if diagnostics:
        amp_dep = amplitude_dependence(b.tau, yb, fit, t0, unit, warnings, weights=b.w, q=b.q)
        sweep = start_sweep(b.tau, yb, fit, t0, warnings, weights=b.w)
        if modes == 1:  # r_full: the residuals of this same fit, from above
            second = _residual_mode(win.tau, r_full, fit, unit, warnings, grid is not None,
                                    [h["f_hz"] for h in hum_lines])
    if sag_m is not None:
        stiffness = _static_check(params, mass_kg, sag_m, warnings)
    if snr_db < 10:
        warnings.append(f"low SNR ({snr_db:.1f} dB at the window start): expect wide intervals")

    fit_view = nls.NLSFit(np.array(est.theta), fit.cov, fit.sigma, fit.success, fit.nfev, fit.poly, fit.span,
                          fit.lines)
    fitted = _predict(win, fit_view)
    offset_model = {"kind": "polynomial", "degree": degree, "basis": "Legendre in 2τ/T − 1",
                    "span_s": fit.span, "constant": float(est.theta[-1]),
                    "coefficients": [float(c) for c in fit.poly[:fit.degree]],  # the rest: hum on the line
                    "test": f"F-tests of each degree against the one chosen before it, false-alarm "
                            f"probability < {DRIFT_FAP:g} in all"
                            if drift else "off (drift=False)"}
    return FitResult(
        method=method, params=params, crlb=bound,
        window=Window(t0, float(t_last), onset.release_s if automatic else t0,
                      onset.transient_s if automatic else 0.0, automatic),
        snr_db=snr_db, noise_sd=sigma_raw, unit=unit, n_samples=int(win.tau.size), warnings=tuple(warnings),
        amplitude_dependence=amp_dep, start_sweep=sweep,
        second_mode=None if second is None else {k: v for k, v in second.items() if k != "quantities"},
        stiffness=stiffness, extra=result_extra, offset_model=offset_model, hum=hum_lines,
        undetermined=undetermined,
        t=t_fit, y=y_fit, fitted=fitted, theta=np.array(theta_raw))


def _refit(win: _Window, fit: nls.NLSFit, degree: int = 0, **kw) -> nls.NLSFit:
    """The damped-cosine fit of the window's blocks again, started from ``fit``."""
    return nls.fit_decay(win.b.tau, win.b.y, start=fit.theta, degree=degree, weights=win.b.w, **kw)


def _raw_sigma(win: _Window, fit: nls.NLSFit, r: np.ndarray | None = None) -> float:
    """Residual sd of the raw samples in the window (dof-corrected), O(N)."""
    r = win.y - _predict(win, fit) if r is None else r
    p = fit.theta.size + fit.poly.size
    return float(np.sqrt(float(r @ r) / max(r.size - p, 1)))


def _predict(win: _Window, fit: nls.NLSFit) -> np.ndarray:
    """The fitted decay (with its drift) on the window's full-rate stamps."""
    return decay.model(win.tau, decay.ungain(fit.theta, win.b.width, win.b.q)) + fit.offset_curve(win.tau)


# -- drift and hum ------------------------------------------------------------------------

def _drift_degree(b: binning.Binned, fit: nls.NLSFit, warnings: list[str]) -> int:
    """Degree of the offset polynomial (0…MAX_DEGREE), chosen by F-tests.

    With the poles fixed at the constant-offset fit the model is linear in the amplitudes, the
    offset and the drift coefficients, so each degree costs one least-squares solve. Each degree
    d is tested against the degree chosen so far: it is taken when the drop in the residual sum
    of squares it brings has an F(d − chosen, n − p) false-alarm probability below DRIFT_FAP.
    A degree that adds nothing does not stop the search, so a wander (no linear part, a strong
    quadratic or quartic one) is still found.
    """
    from scipy.special import fdtrc  # F survival function (scipy.stats is slow to import)

    poles = [(float(fit.theta[2]), float(fit.theta[3]))]
    span = float(b.tau[-1]) or 1.0
    n = b.tau.size
    _, _, rss = decay.linear_amplitudes(b.tau, b.y, poles, 0, span, b.w, full=True)
    degree = 0
    for d in range(1, MAX_DEGREE + 1):
        p = 3 + d + 2  # a, b, offset, drift terms, and the two poles
        if n - p < 10:
            break
        _, _, rss_d = decay.linear_amplitudes(b.tau, b.y, poles, d, span, b.w, full=True)
        if rss_d <= 0 or rss <= rss_d:
            continue
        F = (rss - rss_d) / (d - degree) / (rss_d / (n - p))
        if fdtrc(d - degree, n - p, F) < DRIFT_FAP / MAX_DEGREE:  # 1e-3 over the whole search
            degree, rss = d, rss_d
    if degree:
        warnings.append(f"the offset drifts over the window: fitted as a degree-{degree} polynomial "
                        f"(F-tests, false-alarm probability < {DRIFT_FAP:g}); see offset_model")
    return degree


def _remove_hum(win: _Window, fit: nls.NLSFit, on_grid: bool, f0: float, warnings, unit) -> list[dict]:
    """Find mains lines in the full-rate residuals, fit and subtract them from ``win.y``.

    Each multiple k·50 or k·60 Hz below Nyquist is searched within ±1 % (mains drifts); the
    largest ordinate there is tested against the median ordinate of the spectrum (false-alarm
    probability over all the bins searched). A line found is refined by a parabola on the
    log-periodogram, then all the lines found are fitted together by linear least squares
    (cos and sin columns) on the residuals and subtracted from the samples. Lines within 3/T
    of the decay's own line are left to the decay fit and reported as such.
    """
    tau = win.tau
    T = float(tau[-1] - tau[0])
    if T <= 0 or tau.size < 64:
        return []
    r = win.y - _predict(win, fit)
    f, p = spectral.periodogram(tau, r, grid=True if on_grid else None)
    if f.size < 16:
        return []
    fmax = 0.98 * float(f[-1])  # the ordinates at Nyquist are not exponential (one real term)
    found = []
    for base in MAINS_HZ:
        bands = []
        for k in range(1, min(int(fmax // base), MAX_HARMONIC) + 1):
            fc = k * base
            lo, hi = np.searchsorted(f, [fc * 0.99 - 1 / T, min(fc * 1.01 + 1 / T, fmax)])
            if hi - lo >= 1:
                bands.append((k, lo, hi))
        m = sum(hi - lo for _, lo, hi in bands)
        for k, lo, hi in bands:
            if abs(k * base - f0) < 0.01 * k * base + 3 / T:
                continue  # on the decay's own line: only the quiet parts can tell (_hum_on_line)
            i = lo + int(np.argmax(p[lo:hi]))
            # against the local level (±20 % around the band, the band left out): a misfit's leakage
            # or coloured noise raises the spectrum broadly, a hum line stands above its neighbours
            fc = k * base
            a, z = np.searchsorted(f, [0.8 * fc, 1.2 * fc])
            near = np.r_[p[a:lo], p[hi:z]]
            if near.size < 8:
                a, z = max(0, lo - 16), min(p.size, hi + 16)
                near = np.r_[p[a:lo], p[hi:z]]
            if near.size < 8:
                continue
            level = float(np.median(near) / np.log(2.0))
            prob = spectral.false_alarm(p[i] / level, max(m, 1))
            if prob < HUM_FAP / len(MAINS_HZ):  # 1e-3 for the whole search, both mains families
                fh = spectral.refine_peak(f, p, i)
                if abs(fh - f0) < 3 / T:
                    continue
                found.append({"f_hz": fh, "harmonic": k, "mains_hz": base, "false_alarm": prob})
    if not found:
        return []
    for h in found:
        h["f_hz"] = _refine_line(tau, r, h["f_hz"])
    # hum is steady: a line whose amplitude changes by 2× between the window's halves is a mode
    # of the structure that happens to sit near a mains multiple (a cantilever's second mode)
    found = [h for h in found if 0.5 < _half_ratio(tau, r, h["f_hz"]) < 2.0]
    if not found:
        return []
    cols = []
    for h in found:
        w = 2 * np.pi * h["f_hz"]
        cols += [np.cos(w * tau), np.sin(w * tau)]
    X = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(X, r, rcond=None)
    win.y = win.y - X @ coef
    for j, h in enumerate(found):
        h["amplitude"] = float(np.hypot(coef[2 * j], coef[2 * j + 1]))
        h["unit"] = unit
    u = f" {unit}" if unit else ""
    warnings.append("mains hum removed: " + ", ".join(f"{h['f_hz']:.2f} Hz ({h['amplitude']:.3g}{u})"
                                                        for h in found))
    return found


def _hum_on_line(tq: np.ndarray, yq: np.ndarray, f0: float, T_window: float, warnings) -> list[dict]:
    """A mains line within reach of the decay's own frequency, found where the record is quiet.

    Near its own line the decay and a steady sinusoid are told apart only by the envelope; the
    samples before the release and after the decay has died (``tq, yq``) hold the hum alone. A
    multiple of 50 or 60 Hz within 1 % + 3/T of f0 is looked for there (periodogram peak against
    its neighbours, false-alarm probability < HUM_FAP), refined by its phase advance, and returned
    to be fitted jointly with the decay. With no quiet stretch of 20 hum cycles nothing is claimed.
    """
    out: list[dict] = []
    near = [(k, base) for base in MAINS_HZ for k in {int(f0 // base), int(f0 // base) + 1}
            if 1 <= k <= MAX_HARMONIC and abs(k * base - f0) < 0.01 * k * base + 3 / max(T_window, 1e-9)]
    if not near:
        return out
    span = float(tq[-1] - tq[0]) if tq.size > 1 else 0.0
    if tq.size < 64 or span * min(k * b for k, b in near) < 20:
        warnings.append(f"the decay's line ({f0:.3g} Hz) sits on a mains frequency and the record has no "
                        "quiet stretch to tell hum from decay: if hum is present ζ may be low")
        return out
    r = yq - np.median(yq)
    f, p = spectral.periodogram(tq, r)
    if f.size < 16:
        return out
    for k, base in near:
        fc = k * base
        lo, hi = np.searchsorted(f, [0.99 * fc, 1.01 * fc])
        a, z = np.searchsorted(f, [0.8 * fc, 1.2 * fc])
        neigh = np.r_[p[a:lo], p[hi:z]]
        if hi <= lo or neigh.size < 8:
            continue
        i = lo + int(np.argmax(p[lo:hi]))
        prob = spectral.false_alarm(p[i] / (np.median(neigh) / np.log(2.0)), hi - lo)
        if prob < HUM_FAP:
            fh = _refine_line(tq, r, spectral.refine_peak(f, p, i))
            out.append({"f_hz": fh, "harmonic": k, "mains_hz": base, "false_alarm": prob, "with_decay": True})
    return out


def _half_ratio(tau: np.ndarray, r: np.ndarray, f: float) -> float:
    """|amplitude at f over the window's second half| / |over its first half|."""
    first = tau < 0.5 * (tau[0] + tau[-1])
    ph = np.exp(-2j * np.pi * f * tau)
    c1 = abs(complex(np.sum(r[first] * ph[first]))) / max(int(first.sum()), 1)
    c2 = abs(complex(np.sum(r[~first] * ph[~first]))) / max(int((~first).sum()), 1)
    return c2 / c1 if c1 > 0 else float("inf")


def _refine_line(tau: np.ndarray, r: np.ndarray, f: float, iterations: int = 3) -> float:
    """A stationary line's frequency from the phase advance between the window's two halves.

    The complex amplitude at ``f`` over each half turns by 2π·δf·T/2 when the line sits at
    f + δf; two or three such steps put it within a small fraction of 1/T, so that subtracting
    it leaves no residue (a periodogram bin is 1/T wide: an error of 0.1/T would leave 30 %).
    O(N) per step.
    """
    mid = 0.5 * (tau[0] + tau[-1])
    first = tau < mid
    half = 0.5 * float(tau[-1] - tau[0])
    if half <= 0 or first.sum() < 8 or (~first).sum() < 8:
        return f
    for _ in range(iterations):
        ph = np.exp(-2j * np.pi * f * tau)
        c1 = complex(np.sum(r[first] * ph[first]))
        c2 = complex(np.sum(r[~first] * ph[~first]))
        if c1 == 0 or c2 == 0:
            break
        df = np.angle(c2 / c1) / (2 * np.pi * half)
        f += float(np.clip(df, -0.5 / half, 0.5 / half))
    return f


# -- checks -------------------------------------------------------------------------------

def _coloured_noise_factor(tau, r, f0, warnings, exclude=()) -> float:
    """How much to widen the standard errors when the residual noise is not white.

    The least-squares covariance assumes white noise. What sets the error of a damped cosine's
    pole is the noise density near its own frequency, so the factor is √(P(f0)/σ²): the
    periodogram of the residuals (its mean is σ² for white noise; O(N log N), see
    ``spectral.periodogram``) averaged over 0.7–1.3·f0, against the residual variance. Only a
    significant excess (3 standard errors of an average of exponential ordinates) widens the
    errors; nothing narrows them. Hum lines already removed are left out of the band.
    """
    T = tau[-1] - tau[0]
    rr = r - r.mean()
    var = float(rr @ rr) / rr.size
    if T <= 0 or var == 0:
        return 1.0
    f, p = spectral.periodogram(tau, rr, fmax=1.3 * f0 + 1.0 / T)
    band = (f >= 0.7 * f0) & (f <= 1.3 * f0)
    for fh in exclude:
        band &= np.abs(f - fh) > 2.0 / T
    if band.sum() == 0:
        return 1.0
    ratio = float(p[band].mean() / var)
    if ratio <= 1 + 3 / np.sqrt(band.sum()):
        return 1.0
    factor = float(np.sqrt(ratio))
    warnings.append(f"the residual noise is coloured ({ratio:.1f}× the average density near the decay's "
                    f"own frequency): standard errors widened by {factor:.2f}×; the CRLB column stays "
                    "the white-noise bound")
    return factor


def _check_significance(b, fit, t_all, y_all, unit):
    """Is the oscillation real? Explained energy against the largest a noise fit would explain.

    Fitting a damped cosine to white noise explains about 2(ln M + …)σ² of energy, the largest of
    M ≈ N/2 exponential periodogram ordinates; ask for a false-alarm probability below 1e-3.
    """
    spread = float(np.ptp(y_all))
    if spread == 0.0:
        raise _no_oscillation(t_all, y_all, unit, "the record is constant")
    sigma = max(fit.sigma, 1e-12 * spread)  # a noiseless record is no division by zero
    w = b.w if b.w is not None else 1.0
    expl = float(np.sum(w * (decay.model(b.tau, fit.theta) - fit.theta[-1]) ** 2)) / sigma ** 2
    M = max(b.tau.size / 2, 2)
    threshold = 2 * (np.log(M) + np.log(1e3)) + 6
    if expl < threshold:
        raise _no_oscillation(t_all, y_all, unit,
                              f"the best damped cosine explains only {expl:.0f}σ² (noise alone reaches "
                              f"{threshold:.0f}σ²)")


def _no_oscillation(t, y, unit, why) -> IdentificationError:
    """The error for a record without oscillation, with an overdamped estimate when one fits.

    The overdamped model is fitted from the sample farthest from the final level onwards.
    """
    msg = f"no oscillation found ({why})"
    final = np.median(y[-max(3, y.size // 10):])
    i0 = int(np.argmax(np.abs(y - final)))
    od = overdamped(t[i0:] - t[i0], y[i0:]) if y.size - i0 >= 10 else None
    if od is not None:
        msg += (f"; an overdamped decay fits: λ1 = {od['lambda1']:.3g} 1/s, λ2 = {od['lambda2']:.3g} 1/s, "
                f"so ωn ≈ {od['omega_n']:.3g} rad/s and ζ ≈ {od['zeta']:.3g} (≥ 1)")
    return IdentificationError(msg)


def overdamped(tau, y) -> dict | None:
    """Fit y = d + a1·e^(−λ1 τ) + a2·e^(−λ2 τ); ωn = √(λ1λ2), ζ = (λ1+λ2)/(2√(λ1λ2)).

    λ1 starts from the time the deviation takes to fall by e; λ2 = λ1 + dl from a few ratios, the
    best fit kept. Returns None when no such decay fits clearly better than a constant.
    """
    import lmfit  # imported here: about a second at start-up, needed only for this fit

    d0 = float(np.median(y[-max(3, y.size // 10):]))
    dev = y - d0
    below = np.flatnonzero(np.abs(dev) < abs(dev[0]) / np.e)
    t_e = float(tau[below[0]]) if below.size and tau[below[0]] > 0 else float(tau[-1] - tau[0]) / 3 or 1.0
    l1_0 = 1.0 / t_e
    best = None
    for ratio in (1.0, 4.0, 19.0, 99.0):
        p = lmfit.Parameters()
        p.add("d", value=d0)
        p.add("a1", value=float(dev[0]))
        p.add("l1", value=l1_0, min=1e-9)
        p.add("a2", value=0.0)
        p.add("dl", value=ratio * l1_0, min=1e-9)  # λ2 = λ1 + dl keeps the two apart
        f = lambda q: (q["d"] + q["a1"] * np.exp(-q["l1"] * tau)
                       + q["a2"] * np.exp(-(q["l1"] + q["dl"]) * tau) - y)
        try:
            out = lmfit.minimize(f, p, method="leastsq")
        except (ValueError, TypeError):
            continue
        if out.success and (best is None or out.chisqr < best.chisqr):
            best = out
    if best is None:
        return None
    ss0 = float(np.sum((y - y.mean()) ** 2))
    if float(np.sum(best.residual ** 2)) > 0.5 * ss0:
        return None
    l1 = best.params["l1"].value
    l2 = l1 + best.params["dl"].value
    wn = float(np.sqrt(l1 * l2))
    return {"lambda1": l1, "lambda2": l2, "omega_n": wn, "zeta": (l1 + l2) / (2 * wn)}


def _shifted_start(theta, shift):
    """Damped-cosine parameters re-referenced to τ' = τ − shift (same curve)."""
    th = np.array(theta, float)
    for m in range(decay.n_modes(th)):
        a, b, al, w = th[4 * m:4 * m + 4]
        e = np.exp(-al * shift)
        c, s = np.cos(w * shift), np.sin(w * shift)
        th[4 * m] = e * (a * c + b * s)
        th[4 * m + 1] = e * (b * c - a * s)
    return th


def _sub_fit(tau, y, fit, lo, hi, fixed_offset=False, weights=None):
    sel = (tau >= lo) & (tau <= hi)
    th0 = _shifted_start(fit.theta[[0, 1, 2, 3, -1]], lo)
    sub = nls.fit_theta(tau[sel] - lo, y[sel], th0, fixed_offset=fixed_offset,
                        weights=None if weights is None else weights[sel])
    return sub, int(sel.sum())


def amplitude_dependence(tau, y, fit, t0, unit, warnings, max_cycles=4.0, weights=None,
                         q=1.0) -> dict | None:
    """ζ and ωn fitted in sliding windows, against the envelope amplitude.

    Windows span up to ``max_cycles`` periods, fewer (down to 1.5) on a heavily damped record so
    that three of them, half-overlapping, fit where the envelope stands 3σ above the noise.

    A weighted regression on log10(amplitude) tests for a trend; |slope| > 3 sd is reported as
    significant, with the amplitude range that the single (k, c) stands for. ``tau, y`` may be
    block means (``weights`` their counts, ``q`` samples per block); amplitudes are reported
    for the raw samples.
    """
    al, w = float(fit.theta[2]), float(fit.theta[3])
    period = 2 * np.pi / w
    width = float(np.median(np.diff(tau))) if tau.size > 1 and q > 1 else 0.0  # block width
    amp0 = decay.amplitude(fit.theta) / abs(decay.block_gain(al, w, width, q))
    t_useful = min(float(tau[-1]), np.log(max(amp0 / (3 * fit.sigma), 1.0)) / max(al, 1e-12))
    cycles = float(np.clip(t_useful / period / 2.1, 1.5, max_cycles))
    # at most about 40 half-overlapping windows: a long, lightly damped record gets longer ones
    cycles = max(cycles, t_useful / period / 20.0)
    step = cycles / 2
    rows = []
    lo = 0.0
    while lo + cycles * period <= t_useful + 1e-9:
        hi = lo + cycles * period
        try:
            sub, n = _sub_fit(tau, y, fit, lo, hi, fixed_offset=True, weights=weights)
        except (ValueError, np.linalg.LinAlgError):
            lo += step * period
            continue
        qq = decay.modal_quantities(float(sub.theta[2]), float(sub.theta[3]), sub.cov[2:4, 2:4])
        gain = abs(decay.block_gain(float(sub.theta[2]), float(sub.theta[3]), width, q))
        amp_mid = decay.amplitude(sub.theta) / gain * np.exp(-sub.theta[2] * 0.5 * (hi - lo))
        rows.append({"t_mid_s": t0 + 0.5 * (lo + hi), "amplitude": float(amp_mid),
                     "omega_n": qq["omega_n"][0], "omega_n_stderr": qq["omega_n"][1],
                     "zeta": qq["zeta"][0], "zeta_stderr": qq["zeta"][1]})
        lo += step * period
    # Most of the information lies between the start amplitude and A0/√10 (90 % of Σ envelope²).
    rng = [float(amp0 / np.sqrt(10)), float(amp0)]
    out = {"unit": unit, "window_cycles": cycles, "windows": rows, "amplitude_range": rng,
           "zeta_trend_per_decade": None, "omega_n_trend_per_decade": None, "significant": False}
    if len(rows) < 3:
        return out
    x = np.log10([r["amplitude"] for r in rows])
    trends = {}
    for name in ("zeta", "omega_n"):
        v = np.array([r[name] for r in rows])
        s = np.array([r[f"{name}_stderr"] for r in rows])
        if not np.all(np.isfinite(s)) or np.any(s <= 0) or np.ptp(x) == 0:
            continue
        wts = 1 / s ** 2
        X = np.column_stack([np.ones_like(x), x])
        try:
            cov = np.linalg.inv(X.T @ (X * wts[:, None]))
        except np.linalg.LinAlgError:
            continue
        coef = cov @ X.T @ (wts * v)
        if cov[1, 1] > 0 and np.isfinite(coef[1]):
            trends[name] = (float(coef[1]), float(np.sqrt(cov[1, 1])))
    for name, (slope, se) in trends.items():
        out[f"{name}_trend_per_decade"] = {"value": slope, "stderr": se}
    sig = [n for n, (s, e) in trends.items() if abs(s) > 3 * e]
    if sig:
        out["significant"] = True
        sym = {"zeta": "ζ", "omega_n": "ωn"}
        a0, a1 = rows[0]["amplitude"], rows[-1]["amplitude"]
        u = f" {unit}" if unit else ""
        what = "; ".join(f"{sym[n]} {rows[0][n]:.4g} at {a0:.3g}{u} → {rows[-1][n]:.4g} at {a1:.3g}{u}"
                         for n in sig)
        warnings.append(
            f"the decay is not linear ({what}; trend beyond 3 sd): the single (k, c) stands for "
            f"amplitudes {rng[0]:.3g}–{rng[1]:.3g}{u}")
    return out


def start_sweep(tau, y, fit, t0, warnings, step_cycles=0.5, n_steps=6, weights=None) -> dict:
    """Refit with the window start moved later by half periods; how much do ωn and ζ move?

    Nested windows share data, so a shift is judged against √(se_shift² − se_0²), the sd of the
    difference between the two estimates; |z| > 4 means the start matters (transient not over,
    or a nonlinear line).
    """
    al, w = float(fit.theta[2]), float(fit.theta[3])
    period = 2 * np.pi / w
    q0 = decay.modal_quantities(al, w, fit.cov[2:4, 2:4])
    rows, zmax = [], 0.0
    for i in range(n_steps + 1):
        lo = i * step_cycles * period
        if tau[-1] - lo < MIN_WINDOW_CYCLES * period:
            break
        if i == 0:
            q = q0
        else:
            try:
                sub, _ = _sub_fit(tau, y, fit, lo, tau[-1], weights=weights)
            except (ValueError, np.linalg.LinAlgError):
                continue
            q = decay.modal_quantities(float(sub.theta[2]), float(sub.theta[3]), sub.cov[2:4, 2:4])
            for name in ("omega_n", "zeta"):
                dv = np.sqrt(max(q[name][1] ** 2 - q0[name][1] ** 2, 0.0)) or q0[name][1]
                if dv > 0 and np.isfinite(dv):
                    zmax = max(zmax, abs(q[name][0] - q0[name][0]) / dv)
        rows.append({"start_s": t0 + lo, "omega_n": q["omega_n"][0], "zeta": q["zeta"][0]})
    stable = zmax <= 4.0
    if not stable:
        warnings.append(f"the estimates move with the window start (up to {zmax:.1f} sd over "
                        f"{len(rows) - 1} half-period shifts): check the release transient or try a later start_s")
    spread = {n: float(np.ptp([r[n] for r in rows])) for n in ("omega_n", "zeta")} if rows else {}
    return {"shifts": rows, "max_z": zmax, "stable": stable, "spread": spread}


def _residual_mode(tau, r, fit, unit, warnings, on_grid=True, hum_hz=()) -> dict | None:
    """A second line in the full-rate residuals ``r`` (away from the main line, drift and hum)."""
    f1 = fit.theta[3] / (2 * np.pi)
    T = float(tau[-1] - tau[0])
    exclude = [(0.0, 0.2 * f1), (0.85 * f1, 1.15 * f1)] + [(h - 2 / T, h + 2 / T) for h in hum_hz]
    pk = spectral.residual_peak(tau, r, exclude, grid=True if on_grid else None)
    if pk is None:
        return None
    amp1 = decay.amplitude(fit.theta)
    pk["below_main_db"] = float(20 * np.log10(amp1 / max(pk["amplitude"], 1e-300)))
    warnings.append(f"a second line at {pk['f_hz']:.3g} Hz stands in the residuals (amplitude "
                    f"{pk['amplitude']:.3g}{' ' + unit if unit else ''}, {pk['below_main_db']:.0f} dB below the main mode, "
                    f"false-alarm probability {pk['false_alarm']:.1e}): fit it with modes=2")
    return pk


def _two_modes(win, fit1, t_fit, y_fit, t0, dt, degree, unit, hum_lines):
    """The main mode plus the strongest residual line, fitted together (binned for the higher)."""
    f1 = fit1.theta[3] / (2 * np.pi)
    T = float(win.tau[-1] - win.tau[0])
    r = win.y - _predict(win, fit1)
    exclude = [(0.0, 0.2 * f1), (0.85 * f1, 1.15 * f1)] + [(h["f_hz"] - 2 / T, h["f_hz"] + 2 / T)
                                                          for h in hum_lines]
    # asked for, so a lower bar than the unprompted warning's 1e-3, but not a noise peak
    pk = spectral.residual_peak(win.tau, r, exclude, fap=0.01)
    if pk is None:
        raise IdentificationError("modes=2: the residuals of the one-mode fit hold no second line")
    f2 = pk["f_hz"]
    q = binning.factor(max(f1, f2), dt, PER_CYCLE) if win.tau.size > BIN_ABOVE else 1
    q = q if q >= MIN_BLOCK else 1
    b = binning.bin_means(win.tau, win.y, q * dt)
    win = _Window(win.tau, win.y, b)
    w2 = 2 * np.pi * f2
    poles = [(float(fit1.theta[2]), float(fit1.theta[3])), (float(fit1.theta[2]), w2)]
    th0 = decay.linear_amplitudes(b.tau, b.y, poles, weights=b.w)
    fit2 = nls.fit_decay(b.tau, b.y, modes=2, start=th0, degree=degree, weights=b.w)
    cov2 = fit2.cov[6:8, 6:8]
    q2 = decay.modal_quantities(float(fit2.theta[6]), float(fit2.theta[7]), cov2)
    amp2 = decay.amplitude(decay.ungain(fit2.theta, b.width, b.q), 1)
    out = {"f_hz": q2["f_n"][0] * np.sqrt(1 - q2["zeta"][0] ** 2), "amplitude": amp2,
           "unit": unit, "quantities": q2, "fitted": True}
    return win, fit2, out


def _static_check(params, mass_kg, sag_m, warnings) -> dict | None:
    if mass_kg is None:
        warnings.append("sag_m needs a mass (mass_kg or run.json's load) for the static stiffness m·g/sag")
        return None
    k_static = mass_kg * G / sag_m
    k_dyn = params["k"].value
    ratio = k_dyn / k_static
    if abs(ratio - 1) > 0.2:
        warnings.append(
            f"dynamic k = {k_dyn:.0f} N/m and static m·g/sag = {k_static:.0f} N/m differ by a factor "
            f"{ratio:.2f}: the line stiffens as it deflects, so k is a tangent stiffness at the loaded "
            "state, not the secant one (docs/model.md §1)")
    return {"dynamic_N_m": k_dyn, "static_N_m": k_static, "ratio": ratio, "sag_m": sag_m}
