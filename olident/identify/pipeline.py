"""From a free-decay record to ωn, ζ, k, c with uncertainty, the bound and the diagnostics."""
from __future__ import annotations

import logging

import lmfit
import numpy as np

from . import decay, methods, nls, spectral, window
from .result import UNITS, FitResult, Param, Window

log = logging.getLogger(__name__)
G = 9.80665
MIN_CYCLES = 3.0          # a record must hold this many cycles after the release
MIN_WINDOW_CYCLES = 2.0   # and the fit window at least this many


class IdentificationError(ValueError):
    """The record cannot be identified as a free decay; the message says why."""


def identify(t: np.ndarray, y: np.ndarray, *, method: str = "nls", modes: int = 1,
             start_s: float | None = None, end_s: float | None = None,
             mass_kg: float | None = None, mass_sd_kg: float = 0.0, sag_m: float | None = None,
             unit: str = "", diagnostics: bool = True) -> FitResult:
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
    clipped = window.clipped_mask(y)
    if clipped.any():
        warnings.append(f"{int(clipped.sum())} samples sit on the signal's rails (saturated at "
                        f"{y[clipped].min():g}…{y[clipped].max():g} {unit}); they are left out of the fit")
        t_fit, y_fit = t[~clipped], y[~clipped]
    else:
        t_fit, y_fit = t, y

    onset = window.find_onset(t_fit, y_fit)
    if not np.isfinite(onset.f_hz):
        raise IdentificationError("no oscillation found: the record has no spectral line to fit")
    automatic = start_s is None
    t0 = onset.start_s if automatic else float(start_s)
    t_last = float(t_fit[-1]) if end_s is None else min(float(end_s), float(t_fit[-1]))
    if start_s is not None and not (t_fit[0] <= start_s < t_fit[-1]):
        raise IdentificationError(f"--start {start_s:g} s is outside the record ({t_fit[0]:g}…{t_fit[-1]:g} s)")
    if end_s is not None and end_s <= t0:
        raise IdentificationError(f"--end {end_s:g} s is not after the window start {t0:g} s")
    release = onset.release_s if automatic else t0

    def too_short(f_hz):
        cycles = (t_last - release) * f_hz
        if cycles < MIN_CYCLES:
            return IdentificationError(
                f"the record holds only {cycles:.1f} cycles of its {f_hz:.3g} Hz line after the release "
                f"at {release:.3f} s; at least {MIN_CYCLES:g} are needed (record a longer decay)")
        if (t_last - t0) * f_hz < MIN_WINDOW_CYCLES:
            return IdentificationError(
                f"the window {t0:.3f}…{t_last:.3f} s holds only {(t_last - t0) * f_hz:.1f} cycles; at "
                f"least {MIN_WINDOW_CYCLES:g} are needed (set an earlier --start or a later --end)")
        return None

    sel = (t_fit >= t0) & (t_fit <= t_last)
    tau, yw = t_fit[sel] - t0, y_fit[sel]
    try:
        if tau.size < 8:
            raise ValueError(f"only {tau.size} samples in the window")
        fit = nls.fit_decay(tau, yw, f_hint=onset.f_hz)
    except ValueError as exc:
        raise (too_short(onset.f_hz) or _no_oscillation(t_fit, y_fit, unit, str(exc))) from None

    # Is there an oscillation at all? Then is the record long enough, and does it decay?
    f_fit = float(fit.theta[3] / (2 * np.pi))
    if (tau[-1] - tau[0]) * f_fit < 1.0:
        raise _no_oscillation(t_fit, y_fit, unit, f"the best damped cosine ({f_fit:.3g} Hz) makes less "
                              "than one cycle in the window")
    _check_significance(tau, fit, t_fit, y_fit, unit)
    err = too_short(f_fit)
    if err:
        raise err
    period = 1.0 / f_fit
    amp0, alpha = decay.amplitude(fit.theta), float(fit.theta[2])
    if alpha <= 0 or fit.cov[2, 2] <= 0 or alpha < 2 * np.sqrt(fit.cov[2, 2]):
        raise IdentificationError(
            f"no decay: the {f_fit:.3g} Hz oscillation does not die away over "
            f"{t0:.3f}…{t_last:.3f} s (α = {alpha:.3g} ± {np.sqrt(max(fit.cov[2, 2], 0)):.2g} 1/s); "
            "is this a free-vibration record?")
    # End of the window: where the envelope meets the noise floor (kept ≥ 3 cycles).
    if end_s is None and amp0 > fit.sigma:
        t_end = t0 + max(np.log(amp0 / fit.sigma) / alpha, MIN_CYCLES * period)
        if t_end < t_last - period:
            t_last = float(t_end)
            sel = (t_fit >= t0) & (t_fit <= t_last)
            tau, yw = t_fit[sel] - t0, y_fit[sel]
            fit = nls.fit_decay(tau, yw, start=fit.theta)
    sigma = fit.sigma
    fdom = float(fit.theta[3] / (2 * np.pi))

    second = None
    if modes == 2:
        fit, second = _two_modes(tau, yw, fit, unit)
        sigma = fit.sigma

    # The chosen estimator
    try:
        if method == "nls":
            est = methods.Estimate(float(fit.theta[2]), float(fit.theta[3]), fit.cov[2:4, 2:4],
                                   fit.theta, fit.sigma)
        elif method == "logdec":
            est = methods.estimate_logdec(tau, yw, fdom, sigma)
        elif method == "hilbert":
            est = methods.estimate_hilbert(tau, yw, fdom, float(fit.theta[-1]), sigma)
        else:
            start = methods.Estimate(float(fit.theta[2]), float(fit.theta[3]), fit.cov[2:4, 2:4],
                                     fit.theta[[0, 1, 2, 3, -1]], fit.sigma)
            est = methods.estimate_ode(tau, yw, start)
    except methods.NoOscillation as exc:
        raise IdentificationError(f"method {method}: {exc} ({t0:.3f}…{t_last:.3f} s)") from None

    inflate = _coloured_noise_factor(tau, yw - decay.model(tau, fit.theta), fdom, warnings)
    q = decay.modal_quantities(est.alpha, est.omega_d, est.cov * inflate ** 2)
    params = {name: Param(v, sd, UNITS[name]) for name, (v, sd) in q.items()}
    wn, sd_wn = q["omega_n"]
    al, sd_al = q["alpha"]
    if mass_kg is not None:
        # k = m·ωn², c = 2·m·α; the mass sd enters in quadrature with the fit's.
        k = mass_kg * wn ** 2
        sd_k = np.hypot(wn ** 2 * mass_sd_kg, 2 * mass_kg * wn * sd_wn)
        c = 2 * mass_kg * al
        sd_c = np.hypot(2 * al * mass_sd_kg, 2 * mass_kg * sd_al)
        params["k"] = Param(k, sd_k, UNITS["k"])
        params["c"] = Param(c, sd_c, UNITS["c"])
    if second is not None:
        for name in ("omega_n", "f_n", "zeta"):
            v, sd = second["quantities"][name]
            params[f"{name}_2"] = Param(v, sd, UNITS[f"{name}_2"])

    bound = decay.crlb(tau, est.theta, sigma)
    bound = {k: bound[k] for k in ("omega_n", "zeta", "omega_d", "alpha", "f_n")}
    if mass_kg is not None:  # the fit's own limit for k and c, with the mass taken as exact
        bound["k"] = 2 * mass_kg * wn * bound["omega_n"]
        bound["c"] = 2 * mass_kg * bound["alpha"]
    amp_start = decay.amplitude(est.theta)
    snr_db = float(10 * np.log10(amp_start ** 2 / (2 * sigma ** 2)))

    result_extra = dict(est.extra)
    result_extra.pop("fit", None)
    amp_dep = sweep = stiffness = None
    if diagnostics:
        amp_dep = amplitude_dependence(tau, yw, fit, t0, unit, warnings)
        sweep = start_sweep(tau, yw, fit, t0, warnings)
        if modes == 1:
            second = _residual_mode(tau, yw, fit, unit, warnings)
    if sag_m is not None:
        stiffness = _static_check(params, mass_kg, sag_m, warnings)
    if snr_db < 10:
        warnings.append(f"low SNR ({snr_db:.1f} dB at the window start): expect wide intervals")

    fitted = decay.model(tau, est.theta)
    return FitResult(
        method=method, params=params, crlb=bound,
        window=Window(t0, float(t_last), onset.release_s if automatic else t0,
                      onset.transient_s if automatic else 0.0, automatic),
        snr_db=snr_db, noise_sd=sigma, unit=unit, n_samples=int(tau.size), warnings=tuple(warnings),
        amplitude_dependence=amp_dep, start_sweep=sweep,
        second_mode=None if second is None else {k: v for k, v in second.items() if k != "quantities"},
        stiffness=stiffness, extra=result_extra,
        t=t_fit, y=y_fit, fitted=fitted, theta=np.array(est.theta))


# -- checks -------------------------------------------------------------------------------

def _coloured_noise_factor(tau, r, f0, warnings) -> float:
    """How much to widen the standard errors when the residual noise is not white.

    The least-squares covariance assumes white noise. What sets the error of a damped cosine's
    pole is the noise density near its own frequency, so the factor is √(P(f0)/σ²): the
    Lomb–Scargle periodogram of the residuals (on their real time stamps; its mean is σ² for white
    noise) averaged over 0.7–1.3·f0, against the residual variance. Only a significant excess
    (3 standard errors of an average of exponential ordinates) widens the errors; nothing narrows them.
    """
    from scipy.signal import lombscargle

    T = tau[-1] - tau[0]
    f = np.arange(np.ceil(0.7 * f0 * T), np.floor(1.3 * f0 * T) + 1) / T  # independent ordinates
    f = f[f > 0]
    rr = r - r.mean()
    var = float(rr @ rr) / rr.size
    if f.size == 0 or var == 0:
        return 1.0
    p = lombscargle(tau, rr, 2 * np.pi * f, normalize=False)
    ratio = float(p.mean() / var)
    if ratio <= 1 + 3 / np.sqrt(f.size):
        return 1.0
    factor = float(np.sqrt(ratio))
    warnings.append(f"the residual noise is coloured ({ratio:.1f}× the average density near the decay's "
                    f"own frequency): standard errors widened by {factor:.2f}×; the CRLB column stays "
                    "the white-noise bound")
    return factor


def _check_significance(tau, fit, t_all, y_all, unit):
    """Is the oscillation real? Explained energy against the largest a noise fit would explain.

    Fitting a damped cosine to white noise explains about 2(ln M + …)σ² of energy, the largest of
    M ≈ N/2 exponential periodogram ordinates; ask for a false-alarm probability below 1e-3.
    """
    sigma = max(fit.sigma, 1e-12 * float(np.ptp(y_all)))  # a noiseless record is no division by zero
    expl = float(np.sum((decay.model(tau, fit.theta) - fit.theta[-1]) ** 2)) / sigma ** 2
    M = max(tau.size / 2, 2)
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


def _sub_fit(tau, y, fit, lo, hi, fixed_offset=False):
    sel = (tau >= lo) & (tau <= hi)
    th0 = _shifted_start(fit.theta[[0, 1, 2, 3, -1]], lo)
    sub = nls.fit_theta(tau[sel] - lo, y[sel], th0, fixed_offset=fixed_offset)
    return sub, int(sel.sum())


def amplitude_dependence(tau, y, fit, t0, unit, warnings, max_cycles=4.0) -> dict | None:
    """ζ and ωn fitted in sliding windows, against the envelope amplitude.

    Windows span up to ``max_cycles`` periods, fewer (down to 1.5) on a heavily damped record so
    that three of them, half-overlapping, fit where the envelope stands 3σ above the noise.

    A weighted regression on log10(amplitude) tests for a trend; |slope| > 3 sd is reported as
    significant, with the amplitude range that the single (k, c) stands for.
    """
    al, w = float(fit.theta[2]), float(fit.theta[3])
    period = 2 * np.pi / w
    amp0 = decay.amplitude(fit.theta)
    t_useful = min(float(tau[-1]), np.log(max(amp0 / (3 * fit.sigma), 1.0)) / max(al, 1e-12))
    cycles = float(np.clip(t_useful / period / 2.1, 1.5, max_cycles))
    step = cycles / 2
    rows = []
    lo = 0.0
    while lo + cycles * period <= t_useful + 1e-9:
        hi = lo + cycles * period
        try:
            sub, n = _sub_fit(tau, y, fit, lo, hi, fixed_offset=True)
        except (ValueError, np.linalg.LinAlgError):
            lo += step * period
            continue
        q = decay.modal_quantities(float(sub.theta[2]), float(sub.theta[3]), sub.cov[2:4, 2:4])
        amp_mid = decay.amplitude(sub.theta) * np.exp(-sub.theta[2] * 0.5 * (hi - lo))
        rows.append({"t_mid_s": t0 + 0.5 * (lo + hi), "amplitude": float(amp_mid),
                     "omega_n": q["omega_n"][0], "omega_n_stderr": q["omega_n"][1],
                     "zeta": q["zeta"][0], "zeta_stderr": q["zeta"][1]})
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


def start_sweep(tau, y, fit, t0, warnings, step_cycles=0.5, n_steps=6) -> dict:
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
                sub, _ = _sub_fit(tau, y, fit, lo, tau[-1])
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
                        f"{len(rows) - 1} half-period shifts): check the release transient or try --start")
    spread = {n: float(np.ptp([r[n] for r in rows])) for n in ("omega_n", "zeta")} if rows else {}
    return {"shifts": rows, "max_z": zmax, "stable": stable, "spread": spread}


def _residual_mode(tau, y, fit, unit, warnings) -> dict | None:
    f1 = fit.theta[3] / (2 * np.pi)
    r = y - decay.model(tau, fit.theta)
    pk = spectral.residual_peak(tau, r, [(0.0, 0.2 * f1), (0.85 * f1, 1.15 * f1)])
    if pk is None:
        return None
    amp1 = decay.amplitude(fit.theta)
    pk["below_main_db"] = float(20 * np.log10(amp1 / max(pk["amplitude"], 1e-300)))
    warnings.append(f"a second line at {pk['f_hz']:.3g} Hz stands in the residuals (amplitude "
                    f"{pk['amplitude']:.3g}{' ' + unit if unit else ''}, {pk['below_main_db']:.0f} dB below the main mode, "
                    f"false-alarm probability {pk['false_alarm']:.1e}): fit it with --modes 2")
    return pk


def _two_modes(tau, y, fit1, unit):
    f1 = fit1.theta[3] / (2 * np.pi)
    r = y - decay.model(tau, fit1.theta)
    pk = spectral.residual_peak(tau, r, [(0.0, 0.2 * f1), (0.85 * f1, 1.15 * f1)], fap=0.5)
    if pk is None:
        raise IdentificationError("--modes 2: the residuals of the one-mode fit hold no second line")
    w2 = 2 * np.pi * pk["f_hz"]
    poles = [(float(fit1.theta[2]), float(fit1.theta[3])), (float(fit1.theta[2]), w2)]
    th0 = decay.linear_amplitudes(tau, y, poles)
    fit2 = nls.fit_decay(tau, y, modes=2, start=th0)
    cov2 = fit2.cov[6:8, 6:8]
    q2 = decay.modal_quantities(float(fit2.theta[6]), float(fit2.theta[7]), cov2)
    out = {"f_hz": q2["f_n"][0] * np.sqrt(1 - q2["zeta"][0] ** 2), "amplitude": decay.amplitude(fit2.theta, 1),
           "unit": unit, "quantities": q2, "fitted": True}
    return fit2, out


def _static_check(params, mass_kg, sag_m, warnings) -> dict | None:
    if mass_kg is None:
        warnings.append("--sag needs a mass (--mass or run.json) for the static stiffness m·g/sag")
        return None
    k_static = mass_kg * G / sag_m
    k_dyn = params["k"].value
    ratio = k_dyn / k_static
    if abs(ratio - 1) > 0.2:
        warnings.append(
            f"dynamic k = {k_dyn:.0f} N/m and static m·g/sag = {k_static:.0f} N/m differ by a factor "
            f"{ratio:.2f}: the line stiffens as it deflects, so k is a tangent stiffness at the loaded "
            "state, not the secant one (MODEL.md §1)")
    return {"dynamic_N_m": k_dyn, "static_N_m": k_static, "ratio": ratio, "sag_m": sag_m}
