"""From a free-decay record to ωn, ζ, k, c with uncertainty, the bound and the diagnostics.

``identify`` reads as its stages, each a function of a small state (``_State``) that collects the
warnings as it goes: clean → window → first fit → refine (drift, end of window) → hum → second
mode → noise → estimate → parameters (with their covariance) → checks → result.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from olident.common.checks import is_number, positive
from olident.common.options import with_overrides
from olident.constants import G
from olident.choices import DAMPING_MODELS
from olident.errors import IdentificationError, ParameterError
from olident.identify import binning, decay, friction, methods, nls, spectral, window
from olident.identify.result import (
    UNITS,
    Covariance,
    DecayModel,
    FitResult,
    Friction,
    Param,
    SecondMode,
    Stiffness,
    Undetermined,
    Window,
)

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
MAINS_TOLERANCE = 0.005   # the grid's frequency off its nominal one at most (±0.25 Hz at 50 Hz)
MAX_HARMONIC = 40         # mains harmonics looked for: up to 2 kHz (2.4 kHz at 60 Hz)
MAX_GRID_FACTOR = 4       # a record may span at most this many times its samples' median step × N
HUM_FAP = 1e-3
SWEEP_Z = 4.0             # a start shift moving an estimate beyond this many sd of the difference matters
ALIAS_FRACTION = 0.5      # a line above this fraction of Nyquist may be an alias
COLOURED = "the residual noise is coloured"   # how that warning starts (see _coloured_noise_factor)
REPORTED = ("omega_n", "zeta", "omega_d", "alpha", "f_n")   # the main pole's quantities with a bound


@dataclass(frozen=True)
class IdentifyOptions:
    """The options of ``identify``, one frozen value (see ``identify`` for their meaning).

    Attributes
    ----------
    method : {"nls", "logdec", "hilbert", "ode"}
        The estimator of the main pole.
    modes : {1, 2}
        2 fits a second mode beside the main one.
    start_s, end_s : float or None
        Override the automatic window (same clock as ``t``).
    mass_kg, mass_sd_kg : float or None, float
        The vibrating mass and its sd; gives k and c.
    sag_m : float or None
        Static mid-span sag of the test weight; gives the static stiffness m·g/sag.
    unit : str
        The samples' unit (for the messages and the result).
    diagnostics, hum, drift : bool
        Run the amplitude, start-sweep, residual-mode and dry-friction checks; remove mains hum;
        let significance tests choose a polynomial offset for slow drift.
    model : {"viscous", "coulomb"}
        The damping the reported parameters are fitted with: viscous alone, or viscous with dry
        (Coulomb) friction beside it (the nls method, one mode).
    """
    method: str = "nls"
    modes: int = 1
    start_s: float | None = None
    end_s: float | None = None
    mass_kg: float | None = None
    mass_sd_kg: float = 0.0
    sag_m: float | None = None
    unit: str = ""
    diagnostics: bool = True
    hum: bool = True
    drift: bool = True
    model: str = "viscous"

    def __post_init__(self):
        # identify() is called from arrays as well as through olident.fit: the same checks here
        if self.modes not in (1, 2) or isinstance(self.modes, bool):
            raise ParameterError(f"modes must be 1 or 2, not {self.modes!r}")
        for name in ("mass_kg", "sag_m"):
            positive(name, getattr(self, name))
        for name in ("start_s", "end_s"):
            v = getattr(self, name)
            if v is not None and not (is_number(v) and math.isfinite(v)):
                raise ParameterError(f"{name} must be a finite number of seconds or None, not {v!r}")
        sd = self.mass_sd_kg
        if not (is_number(sd) and math.isfinite(sd) and sd >= 0):
            raise ParameterError(f"mass_sd_kg must be a finite number >= 0, not {sd!r}")
        for name in ("diagnostics", "hum", "drift"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ParameterError(f"{name} must be True or False, not {getattr(self, name)!r}")
        if self.model not in DAMPING_MODELS:
            raise ParameterError(f"model must be one of {', '.join(DAMPING_MODELS)}, not {self.model!r}")
        if self.model == "coulomb" and (self.method != "nls" or self.modes != 1):
            raise ParameterError(f"model coulomb is fitted by the nls method with one mode, not method "
                                 f"{self.method!r} with modes={self.modes!r}")
        if not isinstance(self.method, str) or not isinstance(self.unit, str):
            raise ParameterError(f"method and unit must be text, not {self.method!r} and {self.unit!r}")

    @classmethod
    def of(cls, options: "IdentifyOptions | None" = None, **overrides) -> "IdentifyOptions":
        """``options`` (default: all defaults) with ``overrides`` replacing some of its fields.

        Raises
        ------
        TypeError
            An override names no field (the message names it).
        """
        return with_overrides(cls, options, overrides, "identify")


@dataclass
class _Window:
    """The fit window at the full rate and its binned copy (see module ``binning``)."""
    tau: np.ndarray          # full-rate stamps − t0 (s)
    y: np.ndarray            # full-rate samples (hum removed once it is known)
    b: binning.Binned


@dataclass
class _State:
    """What the stages of ``identify`` pass on: the samples kept, the window, the fit so far."""
    opts: IdentifyOptions
    t: np.ndarray                    # samples kept for the fit (rails and spikes left out)
    y: np.ndarray
    dt: float                        # the sampling step (median, or the uniform grid's)
    on_grid: bool                    # the kept samples lie on a uniform grid
    warnings: list[str] = field(default_factory=list)
    n_glitch: int = 0
    first_glitch: tuple | None = None
    onset: window.Onset | None = None
    t0: float = math.nan             # window start and end (s, the input's clock)
    t_last: float = math.nan
    release: float = math.nan
    win: _Window | None = None
    fit: nls.NLSFit | None = None
    f_hz: float = math.nan           # the line the window was binned and trimmed for
    degree: int = 0                  # the drift polynomial's degree
    hum_lines: list = field(default_factory=list)
    second: dict | None = None

    @property
    def automatic(self) -> bool:
        return self.opts.start_s is None

    @property
    def fit_hz(self) -> float:
        return float(self.fit.theta[3] / (2 * np.pi))

    def rewindow(self, f_hz: float) -> None:
        self.win = _window(self.t, self.y, self.t0, self.t_last, f_hz, self.dt)


@dataclass(frozen=True)
class _Noise:
    """The window's residual noise (see ``_noise``)."""
    r_full: np.ndarray       # full-rate residuals of the final fit
    sigma_raw: float         # their sd
    sigma: float             # the sd used for the covariance and the bound, per raw sample
    use_raw: bool
    yb: np.ndarray           # the binned window with the drift taken out


def _window(t, y, t0, t1, f_hz, dt) -> _Window:
    sel = (t >= t0) & (t <= t1)
    tau, yw = t[sel] - t0, y[sel]
    q = binning.factor(f_hz, dt, PER_CYCLE) if tau.size > BIN_ABOVE else 1
    q = q if q >= MIN_BLOCK else 1  # blocks of two or three samples save little
    return _Window(tau, yw, binning.bin_means(tau, yw, q * dt))


def identify(t: np.ndarray, y: np.ndarray, options: IdentifyOptions | None = None, **overrides) -> FitResult:
    """Identify one free decay.

    Parameters
    ----------
    t, y : array_like
        Sample times (s, strictly increasing, may be uneven) and signal (any unit).
    options : IdentifyOptions, optional
        All the options at once; default ``IdentifyOptions()``.
    **overrides
        Any field of ``IdentifyOptions`` by name, replacing the one in ``options``:
        ``method`` (``nls`` | ``logdec`` | ``hilbert`` | ``ode``), ``modes`` (1 or 2),
        ``start_s``, ``end_s`` (override the automatic window), ``mass_kg``, ``mass_sd_kg``
        (give k and c), ``sag_m`` (static stiffness m·g/sag), ``unit``, ``diagnostics``
        (amplitude-dependence, start-sweep and residual-mode checks), ``hum`` (find and remove
        mains hum), ``drift`` (a polynomial offset of degree 0–5 chosen by significance tests).

    Returns
    -------
    FitResult

    Raises
    ------
    TypeError
        An override that is no option.
    IdentificationError
        The record holds no usable free decay (the message says why).

    Notes
    -----
    Cost: O(N log N) time and O(N) memory in the record length N. Records sampled far above
    their line are fitted on block means (exactly the same damped cosine, white noise of
    variance σ²/q); the bound, the residual checks and the noise are taken on every sample.
    """
    opts = IdentifyOptions.of(options, **overrides)
    if opts.method not in methods.METHODS:
        raise IdentificationError(f"unknown method {opts.method!r}; choose one of {', '.join(methods.METHODS)}")
    s = _clean(np.asarray(t, float), np.asarray(y, float), opts)
    try:
        _place_window(s)
        _first_fit(s)
    except IdentificationError as exc:
        s = _short_decay(np.asarray(t, float), np.asarray(y, float), opts, exc)
    _refine(s)
    if opts.hum:
        _hum(s)
    fdom = s.fit_hz
    if opts.modes == 2:
        s.win, s.fit, s.second = _two_modes(s, s.win, s.fit)
    noise = _noise(s)
    est, inflate = _estimate(s, noise, fdom)
    tested = _friction_test(s, noise, fdom)
    params, bound, undetermined, cov = _parameters(s, est, inflate, noise.sigma)
    theta_raw = decay.ungain(est.theta, s.win.b.width, s.win.b.q)
    model = _decay_model(s, est, theta_raw, (noise.sigma / s.fit.sigma * inflate) ** 2)
    fitted = _predict(s.win, replace(s.fit, theta=np.array(est.theta)))
    if opts.model == "coulomb":
        s.warnings[:] = [w for w in s.warnings if not w.startswith(COLOURED)] + tested["notes"]
        inflate = tested["inflate"]
        params, bound, undetermined, cov, model, fitted = _coulomb(s, tested, inflate, noise.sigma, model)
        noise = replace(noise, r_full=s.win.y - fitted)
    snr_db = float(10 * np.log10(decay.amplitude(theta_raw) ** 2 / (2 * noise.sigma ** 2)))
    _line_checks(fdom, s.dt, s.warnings)
    checks = _checks(s, noise, params, snr_db)
    if opts.model == "viscous":
        params, cov = _with_systematic(params, cov, checks["start_sweep"], opts.mass_kg)
    fric = _friction_record(s, tested, tested["inflate"] if tested else 1.0)
    return FitResult(
        method=opts.method, params=params, crlb=bound, window=_result_window(s), snr_db=snr_db,
        noise_sd=noise.sigma_raw, unit=opts.unit, n_samples=int(s.win.tau.size), warnings=tuple(s.warnings),
        **checks, extra=_method_details(est, s.win.b), offset_model=_offset_model(s, est), hum=s.hum_lines,
        undetermined=undetermined, covariance=cov, model=model, friction=fric,
        t=s.t, y=s.y, fitted=fitted, theta=np.array(theta_raw))


# -- the stages ----------------------------------------------------------------------------

def _clean(t: np.ndarray, y: np.ndarray, opts: IdentifyOptions) -> _State:
    """Refuse what is no record; leave out samples on the rails and gross spikes; find the grid."""
    unit = opts.unit
    if t.size < 20:
        raise IdentificationError(f"only {t.size} samples; a free decay needs at least 20")
    if not np.all(np.isfinite(t)) or not np.all(np.isfinite(y)):
        raise IdentificationError("the record holds NaN or infinite values")
    if np.ptp(y) == 0:
        raise IdentificationError(f"the signal is constant ({y[0]:g} {unit}): nothing moves, nothing to fit")
    if np.any(np.diff(t) <= 0):
        raise IdentificationError("the time stamps must increase strictly")
    warnings: list[str] = []
    clipped = window.clipped_mask(y)
    if clipped.any():
        share = float(clipped.mean())
        hard = (f"; {share:.0%} of the record is on them: what is left is mostly the swings between the "
                "rails, and the estimates may be biased (record again with a wider range)") if share >= 0.2 else ""
        warnings.append(f"{int(clipped.sum())} samples sit on the signal's rails (saturated at "
                        f"{y[clipped].min():g}…{y[clipped].max():g} {unit}); they are left out of the fit{hard}")
        t, y = t[~clipped], y[~clipped]
    spikes = window.gross_spikes(y)
    n_glitch, first_glitch = int(spikes.sum()), None
    if n_glitch:
        i = int(np.flatnonzero(spikes)[0])
        first_glitch = (float(t[i]), float(y[i]))
        t, y = t[~spikes], y[~spikes]
    grid = spectral.uniform_grid(t)
    dt = grid[0] if grid is not None else float(np.median(np.diff(t)))
    span_steps = float(t[-1] - t[0]) / dt
    if span_steps > MAX_GRID_FACTOR * t.size + 1000:
        # the spectral stages work on a uniform copy: long gaps would make it huge
        gaps = np.diff(t)
        i = int(np.argmax(gaps))
        raise IdentificationError(
            f"the record has long gaps: it spans {t[-1] - t[0]:.6g} s, {span_steps:.3g} median steps "
            f"of {dt:.3g} s, with only {t.size} samples (the longest gap {gaps[i]:.6g} s after "
            f"t = {t[i]:.6g} s); fit a stretch without long gaps (start/end)")
    return _State(opts, t, y, dt, grid is not None, warnings, n_glitch, first_glitch)


def _place_window(s: _State) -> None:
    """The release, the window's start and end: found, or as given and checked."""
    start_s, end_s = s.opts.start_s, s.opts.end_s
    onset = window.find_onset(s.t, s.y)
    if not np.isfinite(onset.f_hz):
        raise IdentificationError("no oscillation found: the record has no spectral line to fit")
    s.onset = onset
    s.t0 = onset.start_s if s.automatic else float(start_s)
    s.t_last = float(s.t[-1]) if end_s is None else min(float(end_s), float(s.t[-1]))
    if start_s is not None and not (s.t[0] <= start_s < s.t[-1]):
        raise IdentificationError(f"start {start_s:g} s is outside the record ({s.t[0]:g}…{s.t[-1]:g} s)")
    if end_s is not None and end_s <= s.t0:
        raise IdentificationError(f"end {end_s:g} s is not after the window start {s.t0:g} s")
    s.release = onset.release_s if s.automatic else s.t0
    if not s.automatic and s.t0 < onset.release_s - 0.25 / onset.f_hz:
        raise IdentificationError(
            f"start {s.t0:.3f} s is before the release found at {onset.release_s:.3f} s: the samples before "
            f"it are no free decay; start at or after {onset.release_s:.3f} s")
    if end_s is not None and _too_short(s, onset.f_hz):  # a window the user cut too short: say so first
        raise _too_short(s, onset.f_hz)


def _short_decay(t: np.ndarray, y: np.ndarray, opts: IdentifyOptions, exc: IdentificationError) -> _State:
    """A second look at a record in which no oscillation was found: a short, strongly damped decay
    (two or three visible cycles, ζ up to 0.6) has no peak in the spectrum the window is placed
    from, but has one in its rate of change (window.velocity_line). Placed from that line, the
    window starts before the envelope has fallen to a third. ``exc`` is raised when this finds
    nothing either, or when the window was given."""
    if opts.start_s is not None or not ("no oscillation found" in exc.args[0] or isinstance(exc, _TooFewCycles)):
        raise exc
    s = _clean(t, y, opts)
    f_v, release = window.short_decay_line(s.t, s.y)
    if not np.isfinite(f_v):
        f_v, release = window.velocity_line(s.t, s.y), float("nan")
    if not np.isfinite(f_v):
        raise exc
    onset = window.find_onset(s.t, s.y, f_hz=f_v)
    if np.isfinite(release) and onset.start_s > release + 0.1 / f_v:
        # the decay was fitted from its release in the time domain: a strongly damped one keeps
        # little past the half period find_onset skips, so the window starts a tenth of a period in
        at = min(int(np.searchsorted(s.t, release + 0.1 / f_v)), s.t.size - 1)
        onset = window.Onset(release, float(s.t[at]), f_v, float(s.t[at]) - release,
                             "a tenth of a period after the release of a short decay fitted in the time domain")
    s.onset, s.t0, s.release = onset, onset.start_s, onset.release_s
    s.t_last = float(s.t[-1]) if opts.end_s is None else min(float(opts.end_s), float(s.t[-1]))
    try:
        # a line from the time-domain fit was tested there against a release without oscillation,
        # with the lead's level as well: more than the window alone can tell
        _first_fit(s, underdamped_tested=bool(np.isfinite(release)))
    except IdentificationError:
        raise exc from None
    how = "a time-domain fit of its release" if np.isfinite(release) else "the line of its rate of change"
    s.warnings.append(f"a short, strongly damped decay: its window placed from {how} ({f_v:.3g} Hz), "
                      f"starting {s.t0 - s.release:.3g} s after the release")
    return s


class _TooFewCycles(IdentificationError):
    """A record or window of too few cycles of the line it was placed from (a short decay's
    misread line, a long lead's drift, can be that line: the short-decay route looks again)."""


def _decay_is_over(s: _State) -> bool:
    """Has the first fit's envelope fallen below 3 noise sd before the record ends? Then the record
    holds every cycle the decay has: fewer than MIN_CYCLES is the damping's doing, and a longer
    record would add nothing (a strongly damped mass on a spring)."""
    if s.opts.end_s is not None or s.fit is None:
        return False
    al = float(s.fit.theta[2])
    left = decay.amplitude(s.fit.theta) * np.exp(-al * (s.t_last - s.t0)) if al > 0 else np.inf
    return bool(left < 3.0 * s.fit.sigma)


def _too_short(s: _State, f_hz: float) -> IdentificationError | None:
    """The error for a record or window of too few cycles of ``f_hz``; None when long enough."""
    cycles = (s.t_last - s.release) * f_hz
    if cycles < MIN_CYCLES:
        return _TooFewCycles(
            f"the record holds only {cycles:.1f} cycles of its {f_hz:.3g} Hz line after the release "
            f"at {s.release:.3f} s; at least {MIN_CYCLES:g} are needed (record a longer decay)")
    if (s.t_last - s.t0) * f_hz < MIN_WINDOW_CYCLES:
        return _TooFewCycles(
            f"the window {s.t0:.3f}…{s.t_last:.3f} s holds only {(s.t_last - s.t0) * f_hz:.1f} cycles; at "
            f"least {MIN_WINDOW_CYCLES:g} are needed (set an earlier start or a later end)")
    return None


def _first_fit(s: _State, underdamped_tested: bool = False) -> None:
    """The first damped-cosine fit; is there an oscillation? glitches out; is the record long enough?"""
    unit, f_onset = s.opts.unit, s.onset.f_hz
    s.rewindow(f_onset)
    b = s.win.b
    try:
        if b.tau.size < 8:
            raise ValueError(f"only {b.tau.size} samples in the window")
        s.fit = nls.fit_decay(b.tau, b.y, f_hint=f_onset, weights=b.w)
    except ValueError as exc:
        raise (_too_short(s, f_onset) or _no_oscillation(s.t, s.y, unit, str(exc))) from None
    if s.fit_hz >= 0.49 / s.dt:   # past Nyquist: an alias of a slow drift (near the rate), no line
        raise _no_oscillation(s.t, s.y, unit, f"the best damped cosine ({s.fit_hz:.4g} Hz) lies at or above half "
                              f"the sample rate ({0.5 / s.dt:.4g} Hz): no line the samples can hold")
    if (b.tau[-1] - b.tau[0]) * s.fit_hz < 1.0:
        raise _no_oscillation(s.t, s.y, unit, f"the best damped cosine ({s.fit_hz:.3g} Hz) makes less "
                              "than one cycle in the window")
    _check_significance(b, s.fit, s.t, s.y, unit)
    if not underdamped_tested:
        _check_underdamped(b, s.fit, s.t, s.y, unit)
    # glitches the first fit shows: isolated residuals far beyond the noise; out, and fit again
    glitch = window.residual_spikes(s.win.y - _predict(s.win, s.fit))
    if glitch.any():
        t_bad = s.win.tau[glitch] + s.t0
        if s.first_glitch is None:
            s.first_glitch = (float(t_bad[0]), float(s.win.y[glitch][0]))
        s.n_glitch += int(glitch.sum())
        keep = ~np.isin(s.t, t_bad)
        s.t, s.y = s.t[keep], s.y[keep]
        s.on_grid = spectral.uniform_grid(s.t) is not None
        s.rewindow(s.fit_hz)
        s.fit = _refit(s.win, s.fit)
    if s.n_glitch:
        g = s.first_glitch
        s.warnings.append(f"{s.n_glitch} isolated glitch sample(s) left out of the fit (first at t = "
                          f"{g[0]:.6g} s, value {g[1]:.4g}{' ' + unit if unit else ''}: far "
                          "from its neighbours and from the fit, a spike or a bit error)")
    s.f_hz = s.fit_hz
    err = None if _decay_is_over(s) else _too_short(s, s.f_hz)
    if err:
        raise err
    if abs(s.f_hz - f_onset) > 0.25 * f_onset:  # binned for another line: bin again for this one
        theta = s.fit.theta
        if s.automatic and not underdamped_tested:
            # the start was placed from the misread line (half of its period): place it from this one
            onset = window.find_onset(s.t, s.y, f_hz=s.f_hz)
            if s.release - 0.25 / s.f_hz <= onset.start_s < s.t0:
                theta = _shifted_start(theta, onset.start_s - s.t0)
                s.onset, s.t0 = onset, onset.start_s
        s.rewindow(s.f_hz)
        s.fit = _refit(s.win, replace(s.fit, theta=theta))
        s.f_hz = s.fit_hz
    if s.automatic and not underdamped_tested:
        _early_start(s)


def _early_start(s: _State) -> None:
    """A strongly damped decay (ζ ≥ 0.2) keeps a quarter of its amplitude or less half a period
    after its release: where no transient made the start later, start a tenth of a period after
    the release, when the time-domain fit of the release (window.short_decay_line) confirms the
    line to 30 % and the release to a quarter period (the later of the two releases is taken)."""
    al, w = float(s.fit.theta[2]), float(s.fit.theta[3])
    if al / np.hypot(al, w) < 0.2 or not s.onset.reason.startswith("half a period"):
        return
    f_v, release = window.short_decay_line(s.t, s.y)
    if not (np.isfinite(f_v) and abs(f_v - s.f_hz) < 0.3 * s.f_hz and abs(release - s.release) < 0.25 / s.f_hz):
        return
    # never before the release found on the record itself: the time-domain fit assumes a
    # displacement, continuous at the release, which an acceleration or a velocity is not
    release = max(release, s.release)
    at = min(int(np.searchsorted(s.t, release + 0.1 / s.f_hz)), s.t.size - 1)
    if not s.t[at] < s.t0:
        return
    theta = _shifted_start(s.fit.theta, float(s.t[at]) - s.t0)
    s.onset = window.Onset(s.release, float(s.t[at]), s.f_hz, float(s.t[at]) - s.release,
                           "a tenth of a period after the release (no transient seen; a strongly damped decay keeps "
                           "little of itself half a period on)")
    s.t0 = s.onset.start_s
    s.rewindow(s.f_hz)
    s.fit = _refit(s.win, replace(s.fit, theta=theta))
    s.f_hz = s.fit_hz


def _refine(s: _State) -> None:
    """The drift polynomial; a growing oscillation refused; the window's end at the noise floor."""
    drift_notes: list[str] = []
    s.degree = _drift_degree(s.win.b, s.fit, drift_notes) if s.opts.drift else 0
    if s.degree:
        drifted = _refit(s.win, s.fit, s.degree)
        if _friction_not_drift(s, drifted):
            s.degree = 0
            drift_notes = []
        else:
            s.fit = drifted
    s.warnings.extend(drift_notes)
    fit, period = s.fit, 1.0 / s.f_hz
    amp0, alpha = decay.amplitude(decay.ungain(fit.theta, s.win.b.width, s.win.b.q)), float(fit.theta[2])
    if alpha < 0 and fit.cov[2, 2] > 0 and alpha < -3 * np.sqrt(fit.cov[2, 2]):
        raise IdentificationError(
            f"the {s.f_hz:.3g} Hz oscillation grows over {s.t0:.3f}…{s.t_last:.3f} s (α = {alpha:.3g} ± "
            f"{np.sqrt(fit.cov[2, 2]):.2g} 1/s): not a free decay (is the line still being excited?)")
    # End of the window: where the envelope meets the noise floor (kept ≥ 3 cycles).
    floor = min(fit.sigma, _raw_sigma(s.win, fit)) if s.win.b.q > 1 else fit.sigma
    if s.opts.end_s is None and amp0 > floor and alpha > 0:
        t_end = s.t0 + max(np.log(amp0 / floor) / alpha, MIN_CYCLES * period)
        if t_end < s.t_last - period:
            s.t_last = float(t_end)
            s.rewindow(s.f_hz)
            s.fit = _refit(s.win, s.fit, s.degree)


def _hum(s: _State) -> None:
    """Mains hum: lines at 50/60 Hz multiples in the full-rate residuals, removed and refitted;
    a mains line on the decay's own frequency, seen in the record's quiet parts, fitted with it."""
    win, fit, unit, period = s.win, s.fit, s.opts.unit, 1.0 / s.f_hz
    hum_lines = _remove_hum(win, fit, s.on_grid, s.f_hz, s.warnings, unit)
    # the quiet parts: the lead as it is, the tail with the decay's own extrapolation taken
    # out (a coherent tail below the noise still stands out in a periodogram)
    lead = s.t < s.release - 0.5 * period
    tail = s.t > s.t_last + 2 * period
    th_raw = decay.ungain(fit.theta, win.b.width, win.b.q)
    r_q = np.concatenate([s.y[lead] - np.median(s.y[lead]) if lead.any() else np.zeros(0),
                          s.y[tail] - decay.model(s.t[tail] - s.t0, th_raw)])
    on_line = _hum_on_line(np.concatenate([s.t[lead], s.t[tail]]), r_q, s.f_hz, float(win.tau[-1]), s.warnings)
    if hum_lines or on_line:
        win.b = binning.bin_means(win.tau, win.y, win.b.width)
        lines = tuple(h["f_hz"] for h in on_line)
        s.fit = _refit(win, fit, s.degree, poly0=None if lines else fit.poly, lines=lines)
        for h, a in zip(on_line, s.fit.line_amplitudes()):
            h.update(amplitude=a, unit=unit)
        if on_line:
            u = f" {unit}" if unit else ""
            s.warnings.append("mains hum on the decay's own line, seen where the record is quiet, fitted "
                              "with the decay as a steady sinusoid: " + ", ".join(
                                  f"{h['f_hz']:.3f} Hz ({h['amplitude']:.3g}{u})" for h in on_line))
        hum_lines = hum_lines + on_line
    s.hum_lines = hum_lines


def _noise(s: _State) -> _Noise:
    """The noise sd the covariance and the bound use.

    On a binned window two white-noise readings exist, the raw samples' residual sd and the
    block means' (per raw sample). Slow, coloured residue (wander) inflates the second, noise
    above the blocks' band the first; neither reaches the decay's own frequency, so the smaller
    one is used, and the coloured-noise check on that same residual widens the errors where the
    density at f0 is higher still.
    """
    b = s.win.b
    r_full = s.win.y - _predict(s.win, s.fit)
    sigma_raw = _raw_sigma(s.win, s.fit, r_full)
    use_raw = b.q > 1 and sigma_raw < s.fit.sigma
    return _Noise(r_full, sigma_raw, sigma_raw if use_raw else s.fit.sigma, use_raw,
                  b.y - s.fit.offset_curve(b.tau))


def _estimate(s: _State, noise: _Noise, fdom: float) -> tuple[methods.Estimate, float]:
    """The chosen estimator's pole, and the factor its errors are widened by for coloured noise."""
    b, fit, yb, method = s.win.b, s.fit, noise.yb, s.opts.method
    sigma_b = noise.sigma / np.sqrt(b.q)          # per block mean
    try:
        if method == "nls":
            est = methods.estimate_nls(fit, noise.sigma, sigma_b)
        elif method == "logdec":
            est = methods.estimate_logdec(b.tau, yb, fdom, sigma_b)
        elif method == "hilbert":
            est = methods.estimate_hilbert(b.tau, yb, fdom, float(fit.theta[-1]), sigma_b)
        else:
            start = methods.Estimate(float(fit.theta[2]), float(fit.theta[3]), fit.cov[2:4, 2:4],
                                     fit.theta[[0, 1, 2, 3, -1]], sigma_b)
            est = methods.estimate_ode(b.tau, yb, start, weights=b.w)
    except methods.NoOscillation as exc:
        raise IdentificationError(f"method {method}: {exc} ({s.t0:.3f}…{s.t_last:.3f} s)") from None
    exclude = [h["f_hz"] for h in s.hum_lines]
    if noise.use_raw:
        inflate = _coloured_noise_factor(s.win.tau, noise.r_full, fdom, s.warnings, exclude=exclude)
    else:
        resid_b = (yb - decay.model(b.tau, fit.theta)) * (np.sqrt(b.w) if b.w is not None else 1.0)
        inflate = _coloured_noise_factor(b.tau, resid_b, fdom, s.warnings, exclude=exclude)
    return est, inflate


def _parameters(s: _State, est: methods.Estimate, inflate: float, sigma: float):
    """The reported parameters, their bound, why ζ is not given (when it is not), their covariance."""
    mass, mass_sd = s.opts.mass_kg, s.opts.mass_sd_kg
    cov2 = est.cov * inflate ** 2
    # one delta method for the whole table: each stderr is the root of the covariance's diagonal,
    # k = m·ωn² and c = 2·m·α with the mass sd in it (independent of the fit)
    names, matrix = decay.modal_covariance(est.alpha, est.omega_d, cov2, mass, mass_sd)
    sd = dict(zip(names, np.sqrt(np.clip(np.diag(matrix), 0.0, None))))
    values = {name: v for name, (_, v) in decay.modal_gradients(est.alpha, est.omega_d).items()}
    wn = values["omega_n"]
    al, sd_al = values["alpha"], sd["alpha"]
    if mass is not None:
        values.update(k=mass * wn ** 2, c=2 * mass * al)
    params = {name: Param(values[name], sd[name], UNITS[name]) for name in names}
    b = s.win.b
    theta_raw = decay.ungain(est.theta, b.width, b.q)
    bound = decay.crlb(s.win.tau, theta_raw, sigma, degree=s.degree, span=s.fit.span, lines=s.fit.lines)
    bound = {k: bound[k] for k in REPORTED}
    undetermined = _undetermined(s, al, sd_al, wn, bound)
    if undetermined is not None:
        for name in ("zeta", "alpha"):
            params[name] = Param(float("nan"), float("nan"), UNITS[name], determined=False)
    if mass is not None and undetermined is not None:
        params["c"] = Param(float("nan"), float("nan"), UNITS["c"], determined=False)
    if s.second is not None:
        for name in ("omega_n", "f_n", "zeta"):
            v, sd = s.second["quantities"][name]
            params[f"{name}_2"] = Param(v, sd, UNITS[f"{name}_2"])
    if mass is not None:  # the fit's own limit for k and c, with the mass taken as exact
        bound["k"] = 2 * mass * wn * bound["omega_n"]
        bound["c"] = 2 * mass * bound["alpha"]
    cov = Covariance(names, matrix).without([n for n, p in params.items() if not p.determined])
    return params, bound, undetermined, cov


def _friction_not_drift(s: _State, drifted: nls.NLSFit) -> bool:
    """Is what the drift polynomial takes up a friction decay's linear fall? Then no drift.

    A viscous fit of a decay with dry friction leaves a slow, structured residue that the drift
    F-tests accept; when viscous + Coulomb with a constant offset is significant and fits the
    window at least as well as the drift polynomial does, the friction explains it.
    """
    opts, b = s.opts, s.win.b
    if not (opts.diagnostics or opts.model == "coulomb") or opts.modes != 1:
        return False
    kind, _ = friction.kind_of(opts.unit)
    try:
        tested = friction.test(b.tau, b.y, s.fit.theta, kind, 1.0, b.w, b.width, b.q)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return False
    r = b.y - drifted.predict(b.tau)
    rss_drift = float(np.sum((b.w if b.w is not None else 1.0) * r * r))
    if not (tested["detected"] and tested["fit"].rss <= rss_drift):
        return False
    s.warnings.append(f"no drift polynomial: the slow residue of the viscous fit is the linear fall of dry friction "
                      f"(viscous + Coulomb fits the window as well as degree {drifted.degree} drift does)")
    return True


def _friction_test(s: _State, noise: _Noise, fdom: float) -> dict | None:
    """Viscous + Coulomb fitted on the window's (binned, drift-free) samples and tested against the
    viscous fit; None when not asked for (no diagnostics, two modes) or when it cannot be fitted.

    The test's z and the fit's errors are widened by the coloured-noise factor of the friction
    fit's own residuals (``inflate``; its warning in ``notes``): the viscous fit's misfit of a
    friction decay is no noise of this model.
    """
    opts = s.opts
    if not (opts.diagnostics or opts.model == "coulomb") or opts.modes != 1 or s.second is not None:
        return None
    b = s.win.b
    kind, _ = friction.kind_of(opts.unit)
    try:
        tested = friction.test(b.tau, noise.yb, s.fit.theta, kind, 1.0, b.w, b.width, b.q)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        if opts.model == "coulomb":
            raise IdentificationError(f"the viscous + Coulomb model could not be fitted to "
                                      f"{s.t0:.3f}…{s.t_last:.3f} s ({exc})") from None
        return None
    ff = tested["fit"]
    if opts.model == "coulomb" and not np.all(np.isfinite(ff.cov)):
        raise IdentificationError(f"the viscous + Coulomb model is not determined by {s.t0:.3f}…{s.t_last:.3f} s "
                                  "(its covariance is singular)")
    resid = (noise.yb - ff.predict(b.tau, b.width, b.q)) * (np.sqrt(b.w) if b.w is not None else 1.0)
    notes: list[str] = []
    inflate = _coloured_noise_factor(b.tau, resid, fdom, notes, exclude=[h["f_hz"] for h in s.hum_lines])
    z = tested["z"] / inflate
    tested.update(z=z, p_value=friction.one_sided_p(z), detected=bool(z > friction.DETECT_Z),
                  inflate=inflate, notes=notes)
    return tested


def _friction_record(s: _State, tested: dict | None, inflate: float) -> Friction | None:
    """The friction test as the result reports it; a warning when it is detected and not modelled."""
    if tested is None:
        return None
    opts = s.opts
    f = Friction(**friction.summary(tested, opts.unit, inflate, (opts.mass_kg, opts.mass_sd_kg), s.t0,
                                    float(s.win.tau[-1])), fitted=opts.model == "coulomb")
    if f.detected and opts.model != "coulomb":
        z_v = decay.modal_quantities(float(s.fit.theta[2]), float(s.fit.theta[3]))["zeta"][0]
        s.warnings.append(
            f"the decay falls more linearly than exponentially: dry (Coulomb) friction, d = F/k = "
            f"{f.d:.3g} ± {f.d_stderr:.2g} {f.d_unit} ({f.z:.1f} sd; {f.share:.0%} of the first half cycle's "
            f"loss); a viscous fit takes it for damping (ζ {z_v:.4g} viscous, {f.zeta:.4g} ± {f.zeta_stderr:.2g} "
            "beside the friction): fit with --model coulomb for both")
    return f


def _coulomb(s: _State, tested: dict, inflate: float, sigma: float, viscous: DecayModel):
    """The parameters, bound, covariance, curve and fitted samples of the viscous + Coulomb fit."""
    opts, b, ff = s.opts, s.win.b, tested["fit"]
    mass, mass_sd = opts.mass_kg, opts.mass_sd_kg
    cov6 = ff.cov * inflate ** 2
    al, w = float(ff.p[3]), float(ff.p[4])
    names, matrix = decay.modal_covariance(al, w, cov6[3:5, 3:5], mass, mass_sd)
    sd = dict(zip(names, np.sqrt(np.clip(np.diag(matrix), 0.0, None))))
    values = {name: v for name, (_, v) in decay.modal_gradients(al, w).items()}
    wn = values["omega_n"]
    if mass is not None:
        values.update(k=mass * wn ** 2, c=2 * mass * al)
    params = {name: Param(values[name], sd[name], UNITS[name]) for name in names}
    f = friction.summary(tested, opts.unit, inflate, (mass, mass_sd), s.t0, float(s.win.tau[-1]))
    params["friction_d"] = Param(f["d"], f["d_stderr"], f["d_unit"])
    if f["force_N"] is not None:
        params["friction_N"] = Param(f["force_N"], f["force_stderr_N"], UNITS["friction_N"])
    fisher = friction.fisher_covariance(b.tau, ff.p, ff.kind, sigma, b.w, b.width, b.q)
    bq = friction.modal(ff.p, fisher)
    bound = {k: bq[k][1] for k in REPORTED}
    bound["friction_d"] = bq["d"][1] * friction.displacement_unit(opts.unit)[1]
    if mass is not None:
        bound["k"] = 2 * mass * wn * bound["omega_n"]
        bound["c"] = 2 * mass * bound["alpha"]
    undetermined = _undetermined(s, al, sd["alpha"], wn, bound)
    if undetermined is not None:
        for name in ("zeta", "alpha") + (("c",) if mass is not None else ()):
            params[name] = Param(float("nan"), float("nan"), UNITS[name], determined=False)
    cov = Covariance(names, matrix).without([n for n, p in params.items() if not p.determined])
    model = DecayModel(float(s.t0), viscous.theta, np.array(s.fit.poly, float), float(s.fit.span),
                       tuple(float(x) for x in s.fit.lines), cov6,
                       {"kind": ff.kind, "p": [float(v) for v in ff.p], "rest": ff.rest})
    fitted = ff.predict(s.win.tau) + s.fit.offset_curve(s.win.tau)
    return params, bound, undetermined, cov, model, fitted


def _undetermined(s: _State, al: float, sd_al: float, wn: float, bound: dict) -> Undetermined | None:
    """Why ζ is not determined, or None when it is.

    ζ is not determined when the fitted decay rate is not positive, or when even a rate 2 sd
    above it leaves fewer than MIN_TIME_CONSTANTS time constants in the window (the record is
    too short for the damping, whatever the noise). A merely noisy α (low SNR) is still given,
    with its wide interval.
    """
    T_w = float(s.win.tau[-1] - s.win.tau[0])
    if al > 0 and (al + 2 * sd_al) * T_w >= MIN_TIME_CONSTANTS:
        return None
    up = max(al, 0.0) + 1.96 * sd_al
    why = (f"α = {al:.3g} ± {sd_al:.2g} 1/s is not above 0" if al <= 0 else
           f"the window holds {al * T_w:.2g} time constants, fewer than {MIN_TIME_CONSTANTS:g} even at α + 2 sd: "
           "so small a fall of the envelope is as much drift, sensor gain or nonlinearity as damping")
    s.warnings.append(
        f"the decay is far longer than the window ({T_w:.3g} s; {why}): ωn is determined, ζ and c are "
        f"not; ζ < {up / wn:.3g} at 95 % (the bound on ζ is {bound['zeta']:.2g}); record a longer decay "
        "for the damping")
    return Undetermined(al, sd_al, al * T_w, up / wn, bound["zeta"], bound["alpha"])


def _line_checks(fdom: float, dt: float, warnings: list[str]) -> None:
    """A line far outside overhead lines' range (a wrong time unit?) or near Nyquist (an alias?)."""
    if not 0.01 <= fdom <= 1000.0:
        warnings.append(f"the line is at {fdom:.4g} Hz, far outside the 0.01–1000 Hz of overhead lines and "
                        "their rigs: check the time column's unit (the header's, or time_unit)")
    nyq = 0.5 / dt
    if fdom > ALIAS_FRACTION * nyq:
        warnings.append(
            f"the line at {fdom:.4g} Hz lies at {fdom / nyq:.0%} of the Nyquist frequency ({nyq:.4g} Hz), "
            f"fewer than {2 / ALIAS_FRACTION:.0f} samples per cycle: it may be an alias of a line at "
            f"{1 / dt - fdom:.4g} Hz or higher; check the sensor's rate and anti-alias filter")


def _checks(s: _State, noise: _Noise, params: dict, snr_db: float) -> dict:
    """The diagnostics (amplitude dependence, start sweep, residual mode), the static check, low SNR."""
    opts, b, fit = s.opts, s.win.b, s.fit
    amp_dep = sweep = stiffness = None
    second = s.second
    if opts.diagnostics:
        # the sliding-window and start checks refit the viscous decay: for its errors, not the
        # friction model's (whose ζ rising as the amplitude falls is the friction itself)
        viscous = opts.model == "viscous"
        amp_dep = amplitude_dependence(b.tau, noise.yb, fit, s.t0, opts.unit, s.warnings if viscous else [],
                                       blocks=Blocks(b.w, b.q))
        sweep = start_sweep(b.tau, noise.yb, fit, s.t0, s.warnings if viscous else [], weights=b.w)
        if opts.modes == 1:  # r_full: the residuals of the reported fit
            second = _residual_mode(s.win.tau, noise.r_full, fit, opts.unit, s.warnings, s.on_grid,
                                    [h["f_hz"] for h in s.hum_lines])
    if opts.sag_m is not None:
        stiffness = _static_check(params, opts.mass_kg, opts.sag_m, s.warnings)
    if snr_db < 10:
        s.warnings.append(f"low SNR ({snr_db:.1f} dB at the window start): expect wide intervals")
    return {"amplitude_dependence": amp_dep, "start_sweep": sweep, "stiffness": stiffness,
            "second_mode": None if second is None else SecondMode.of(second)}


def _result_window(s: _State) -> Window:
    a = s.automatic
    return Window(s.t0, float(s.t_last), s.onset.release_s if a else s.t0, s.onset.transient_s if a else 0.0, a,
                  s.onset.reason if a else "")


def _method_details(est: methods.Estimate, b: binning.Binned) -> dict:
    extra = dict(est.extra)
    extra.pop("fit", None)
    if b.q > 1:
        extra["binned"] = {"samples_per_block": b.q, "block_s": b.width, "blocks": int(b.tau.size)}
    return extra


def _offset_model(s: _State, est: methods.Estimate) -> dict:
    fit = s.fit
    return {"kind": "polynomial", "degree": s.degree, "basis": "Legendre in 2τ/T − 1",
            "span_s": fit.span, "constant": float(est.theta[-1]),
            "coefficients": [float(c) for c in fit.poly[:fit.degree]],  # the rest: hum on the line
            "test": f"F-tests of each degree against the one chosen before it, false-alarm "
                    f"probability < {DRIFT_FAP:g} in all"
                    if s.opts.drift else "off (drift=False)"}


def _decay_model(s: _State, est: methods.Estimate, theta_raw: np.ndarray, scale: float) -> DecayModel:
    """What ``FitResult.eval`` needs: the raw-sample θ, the offset terms and θ's covariance.

    The covariance is the nls fit's (scaled by ``scale``: the noise sd chosen and the coloured-
    noise factor), carried through the block gain when the window was binned; the other methods
    give only their pole's, so their model has none.
    """
    b = s.win.b
    cov = None
    if est.theta_cov is not None:
        J = _ungain_jacobian(np.asarray(est.theta, float), b.width, b.q)
        cov = J @ (est.theta_cov * scale) @ J.T
    return DecayModel(float(s.t0), np.array(theta_raw, float), np.array(s.fit.poly, float), float(s.fit.span),
                      tuple(float(f) for f in s.fit.lines), cov)


def _ungain_jacobian(theta: np.ndarray, width: float, q: float) -> np.ndarray:
    """∂ungain(θ)/∂θ by central differences (the identity when the window was not binned)."""
    n = theta.size
    if q <= 1:
        return np.eye(n)
    J = np.empty((n, n))
    for i in range(n):
        h = 1e-6 * max(abs(theta[i]), 1e-9)
        up, dn = theta.copy(), theta.copy()
        up[i] += h
        dn[i] -= h
        J[:, i] = (decay.ungain(up, width, q) - decay.ungain(dn, width, q)) / (2 * h)
    return J


def _refit(win: _Window, fit: nls.NLSFit, degree: int = 0, poly0: np.ndarray | None = None,
           lines: tuple = ()) -> nls.NLSFit:
    """The damped-cosine fit of the window's blocks again, started from ``fit``."""
    return nls.fit_decay(win.b.tau, win.b.y, start=fit.theta, degree=degree, weights=win.b.w,
                         terms=nls.OffsetTerms(poly0, tuple(lines)))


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

    al, w = float(fit.theta[2]), float(fit.theta[3])
    span = float(b.tau[-1]) or 1.0
    n = b.tau.size
    # the nested models share their columns (cos, sin, 1, P1…P5): one QR of them all gives every
    # degree's residual sum of squares, the full model's plus the squared components of Qᵀy it
    # leaves out (sums of small terms: no cancellation at a high SNR)
    e = np.exp(-al * b.tau)
    X = np.column_stack([e * np.cos(w * b.tau), e * np.sin(w * b.tau), np.ones_like(b.tau),
                         decay.poly_columns(b.tau, MAX_DEGREE, span)])
    sw = np.sqrt(b.w) if b.w is not None else np.ones_like(b.tau)
    yw = b.y * sw
    Q = np.linalg.qr(X * sw[:, None], mode="reduced")[0]
    qty = Q.T @ yw
    r = yw - Q @ qty
    tail = np.concatenate([np.cumsum((qty ** 2)[::-1])[::-1], [0.0]])
    rss_of = float(r @ r) + tail                                  # rss_of[k]: the first k columns
    rss = float(rss_of[3])
    degree = 0
    for d in range(1, MAX_DEGREE + 1):
        p = 3 + d + 2  # a, b, offset, drift terms, and the two poles
        if n - p < 10:
            break
        rss_d = float(rss_of[3 + d])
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

    Each multiple k·50 or k·60 Hz below Nyquist is searched within ±MAINS_TOLERANCE (0.5 %: the
    grid's frequency stays within ±0.2–0.3 Hz of its nominal one) plus the record's resolution 1/T; the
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
            lo, hi = np.searchsorted(f, [fc * (1 - MAINS_TOLERANCE) - 1 / T,
                                         min(fc * (1 + MAINS_TOLERANCE) + 1 / T, fmax)])
            if hi - lo >= 1:
                bands.append((k, lo, hi))
        m = sum(hi - lo for _, lo, hi in bands)
        for k, lo, hi in bands:
            if abs(k * base - f0) < MAINS_TOLERANCE * k * base + 3 / T:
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
    found = _one_mains(found, tau, r, warnings)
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


def _line_sd_hz(tau: np.ndarray, r: np.ndarray, f: float) -> float:
    """The Cramér–Rao standard deviation of a steady line's frequency in white noise,
    √12·σ / (2π·A·T·√N), with its amplitude A projected from ``r`` and σ the residuals' spread."""
    n = tau.size
    T = float(tau[-1] - tau[0])
    a = 2.0 * abs(complex(np.sum(r * np.exp(-2j * np.pi * f * tau)))) / n
    return math.sqrt(12.0) * float(np.std(r)) / (2 * math.pi * max(a, 1e-300) * T * math.sqrt(n))


def _local_peak(tau: np.ndarray, r: np.ndarray, f: float) -> float:
    """Where a line found at the edge of a hum band really is: the largest |DFT| within ±4/T of
    ``f`` (81 frequencies), refined (O(81·N); only for the few lines said not to be hum)."""
    T = float(tau[-1] - tau[0])
    grid = f + np.linspace(-4.0, 4.0, 81) / T
    mag = [abs(complex(np.sum(r * np.exp(-2j * np.pi * g * tau)))) for g in grid]
    return _refine_line(tau, r, float(grid[int(np.argmax(mag))]))


def _one_mains(found: list[dict], tau: np.ndarray, r: np.ndarray, warnings) -> list[dict]:
    """The hum lines of one grid: one family (50 or 60 Hz, the one whose lines stand out most) and
    one mains frequency, set by its most significant line. Harmonics are locked to it, so a line
    off k × that frequency by more than 4 standard deviations of the two frequencies (each at its
    Cramér–Rao bound, plus 0.05/T for a grid that wanders), or of the other family, is not hum:
    it is left in the residuals (a mode of the structure, or unexplained) and said once."""
    if not found:
        return found
    T = float(tau[-1] - tau[0])
    score = {b: sum(-math.log10(max(h["false_alarm"], 1e-300)) for h in found if h["mains_hz"] == b)
             for b in MAINS_HZ}
    base = max(score, key=score.get)
    best = min((h for h in found if h["mains_hz"] == base), key=lambda h: (h["false_alarm"], h["harmonic"]))
    mains, kb = best["f_hz"] / best["harmonic"], best["harmonic"]
    sd_b = _line_sd_hz(tau, r, best["f_hz"])
    keep, other = [], []
    for h in sorted(found, key=lambda h: h["false_alarm"]):
        k = h["harmonic"]
        tol = 4.0 * math.hypot(_line_sd_hz(tau, r, h["f_hz"]), k * sd_b / kb) + 0.05 / T
        at_harmonic = h["mains_hz"] == base and abs(h["f_hz"] - k * mains) <= tol
        if at_harmonic and not any(abs(h["f_hz"] - o["f_hz"]) < 1 / T for o in keep):
            keep.append(h)
        elif not at_harmonic and not any(abs(h["f_hz"] - o["f_hz"]) < 1 / T for o in keep + other):
            other.append(h)
    if other:
        warnings.append(f"line(s) not at a harmonic of this record's mains ({mains:.3f} Hz), left in the residuals "
                        "(a mode of the structure, or unexplained): "
                        + ", ".join(f"{f:.2f} Hz" for f in sorted({round(_local_peak(tau, r, h["f_hz"]), 2)
                                                                    for h in other})))
    return sorted(keep, key=lambda h: h["f_hz"])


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
    warnings.append(f"{COLOURED} ({ratio:.1f}× the average density near the decay's "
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
    expl = _explained(b.tau, fit.theta, b.w, sigma)
    threshold = _noise_reaches(b.tau.size)
    if expl < threshold:
        raise _no_oscillation(t_all, y_all, unit,
                              f"the best damped cosine explains only {expl:.0f}σ² (noise alone reaches "
                              f"{threshold:.0f}σ²)")


def _check_underdamped(b, fit, t_all, y_all, unit):
    """Is it an oscillation, or an overdamped decay a damped cosine of large ζ mimics?

    A well-damped cosine (ζ ≳ 0.5) and two exponentials (ζ ≥ 1) have nearly the same shape over
    the window; the oscillation stands only when it explains window.DETECT_CHI2 noise variances
    more (a visible overshoot does: one is enough). Lightly damped fits (ζ < 0.15) cross zero
    too often for any exponential pair and are not tried.
    """
    al, w = float(fit.theta[2]), float(fit.theta[3])
    zeta = al / np.hypot(al, w)
    if zeta < 0.15:
        return
    sigma = max(fit.sigma, 1e-12 * float(np.ptp(y_all)) or 1e-300)
    wts = b.w if b.w is not None else np.ones(b.tau.size)
    chi_osc = float(np.sum(wts * (b.y - fit.predict(b.tau)) ** 2)) / sigma ** 2
    chi_exp = window.overdamped_chi2(b.tau, b.y, sigma, al, w=wts)
    if chi_exp - chi_osc < window.DETECT_CHI2:
        raise _no_oscillation(t_all, y_all, unit,
                              f"an overdamped decay (ζ ≥ 1) fits the window as well as the best damped cosine "
                              f"(ζ = {zeta:.2f}: it explains only {max(chi_exp - chi_osc, 0.0):.1f}σ² more, "
                              f"{window.DETECT_CHI2:.1f}σ² needed)")


class _NoOscillation(IdentificationError):
    """No oscillation, with an overdamped estimate when one fits: worked out only when the message
    is read (the short-decay route may still find the decay, and discards this)."""

    def __init__(self, t, y, why):
        super().__init__(f"no oscillation found ({why})")
        self._record, self._text = (t, y), None

    def __str__(self) -> str:
        if self._text is None:
            t, y = self._record
            msg = self.args[0]
            i0 = _leaves_its_level(y)
            od = overdamped(t[i0:] - t[i0], y[i0:]) if y.size - i0 >= 10 else None
            dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
            if od is not None and od["lambda1"] * dt > 0.5:
                msg += "; the record changes level in a step, faster than its sampling: no decay to measure"
            elif od is not None:
                msg += (f"; an overdamped decay fits: λ1 = {od['lambda1']:.3g} 1/s, λ2 = {od['lambda2']:.3g} 1/s, "
                        f"so ωn ≈ {od['omega_n']:.3g} rad/s and ζ ≈ {od['zeta']:.3g} (≥ 1)")
            self._text = msg
        return self._text


def _leaves_its_level(y: np.ndarray) -> int:
    """Where an overdamped decay starts: the last sample of the stretch farthest from the final level
    (a flat lead at the released position is no part of the decay) before the record leaves it by
    5 noise sd (the noise from sample-to-sample differences, the level a running 5-sample mean)."""
    final = float(np.median(y[-max(3, y.size // 10):]))
    far = int(np.argmax(np.abs(y - final)))
    if y.size < 16:
        return far
    d = np.diff(y)
    noise = 1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(2.0)
    level = float(np.median(y[max(0, far - 10):far + 11]))
    smooth = np.convolve(y, np.ones(5) / 5, mode="same")
    off = np.flatnonzero(np.abs(smooth[far:] - level) > 5.0 * noise / np.sqrt(5.0) + 1e-300)
    return far + max(int(off[0]) - 3, 0) if off.size else far


def _no_oscillation(t, y, unit, why) -> IdentificationError:
    """The error for a record without oscillation (its message adds an overdamped estimate)."""
    return _NoOscillation(t, y, why)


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


@dataclass(frozen=True)
class Blocks:
    """How samples were binned: per-block weights (the counts, None: raw samples) and samples per block."""
    weights: np.ndarray | None = None
    q: float = 1.0


def amplitude_dependence(tau, y, fit, t0, unit, warnings, max_cycles=4.0, blocks: Blocks | None = None) -> dict | None:
    """ζ and ωn fitted in sliding windows, against the envelope amplitude.

    Windows span up to ``max_cycles`` periods, fewer (down to 1.5) on a heavily damped record so
    that three of them, half-overlapping, fit where the envelope stands 3σ above the noise.

    A weighted regression on log10(amplitude) tests for a trend; |slope| > 3 sd is reported as
    significant, with the amplitude range that the single (k, c) stands for. ``tau, y`` may be
    block means (``blocks``: their counts and samples per block); amplitudes are reported
    for the raw samples.
    """
    blocks = Blocks() if blocks is None else blocks
    weights, q = blocks.weights, blocks.q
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
    spans = []
    lo = 0.0
    while lo + cycles * period <= t_useful + 1e-9:
        spans.append((lo, lo + cycles * period))
        lo += step * period
    th0 = fit.theta[[0, 1, 2, 3, -1]]
    subs = nls.polish_windows(tau, y, spans, [_shifted_start(th0, a) for a, _ in spans], weights=weights)
    for (lo, hi), sub in zip(spans, subs):
        if sub is None:
            continue
        qq = decay.modal_quantities(float(sub.theta[2]), float(sub.theta[3]), sub.cov[2:4, 2:4])
        gain = abs(decay.block_gain(float(sub.theta[2]), float(sub.theta[3]), width, q))
        amp_mid = decay.amplitude(sub.theta) / gain * np.exp(-sub.theta[2] * 0.5 * (hi - lo))
        rows.append({"t_mid_s": t0 + 0.5 * (lo + hi), "amplitude": float(amp_mid),
                     "omega_n": qq["omega_n"][0], "omega_n_stderr": qq["omega_n"][1],
                     "zeta": qq["zeta"][0], "zeta_stderr": qq["zeta"][1]})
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
    """Refit with the window start moved later by half periods; how much do the estimates move?

    Nested windows share data, so a shift is judged against √(se_shift² − se_0²), the sd of the
    difference between the two estimates (at least se_0/2); |z| > 4 means the start matters (transient not over,
    or a nonlinear line). Then that quantity gets a systematic term: the largest movement beyond
    what the noise explains, √max(Δ² − sd_Δ²), which the reported standard error includes.
    """
    al, w = float(fit.theta[2]), float(fit.theta[3])
    period = 2 * np.pi / w
    q0 = decay.modal_quantities(al, w, fit.cov[2:4, 2:4])
    rows, zmax = [], 0.0
    starts = [i * step_cycles * period for i in range(n_steps + 1)]
    # then geometrically later, up to a quarter of the window: a slow drift of the estimates (a
    # nonlinear line's amplitude dependence) shows over more than a few cycles
    lo = starts[-1]
    while lo * 1.6 <= 0.25 * float(tau[-1]):
        lo *= 1.6
        starts.append(lo)
    # a start is admissible while the window keeps enough cycles and its decay a quarter of its
    # amplitude: past that a strongly damped record's later window is noise, its estimate wild
    # and its spread no measure of the model
    starts = [lo for lo in starts if tau[-1] - lo >= MIN_WINDOW_CYCLES * period and al * lo <= np.log(4.0)]
    th0 = fit.theta[[0, 1, 2, 3, -1]]
    subs = nls.polish_windows(tau, y, [(lo, float(tau[-1])) for lo in starts[1:]],
                              [_shifted_start(th0, lo) for lo in starts[1:]], weights=weights, fixed_offset=False)
    moves = {name: [] for name in q0}           # (Δ, sd of Δ) of each shift
    for i, lo in enumerate(starts):
        if i == 0:
            q = q0
        else:
            sub = subs[i - 1]
            if sub is None or not _significant(tau, y, lo, sub, weights):
                continue    # a later window the noise fills: its estimate says nothing of the model
            q = decay.modal_quantities(float(sub.theta[2]), float(sub.theta[3]), sub.cov[2:4, 2:4])
            for name in q0:
                # floored at half the main fit's sd: a start moved by a sample or two leaves the two
                # estimates nearly one, and the formula's tiny sd would make noise in the fixed drift
                # and lines (not refitted here) look like a systematic movement
                dv = max(np.sqrt(max(q[name][1] ** 2 - q0[name][1] ** 2, 0.0)), 0.5 * q0[name][1])
                if dv > 0 and np.isfinite(dv):
                    moves[name].append((q[name][0] - q0[name][0], dv))
                    if name in ("omega_n", "zeta"):
                        zmax = max(zmax, abs(q[name][0] - q0[name][0]) / dv)
        rows.append({"start_s": t0 + lo, "omega_n": q["omega_n"][0], "zeta": q["zeta"][0]})
    systematic = {}
    for name, mv in moves.items():
        if mv and max(abs(d) / sd for d, sd in mv) > SWEEP_Z:
            systematic[name] = float(np.sqrt(max(d * d - sd * sd for d, sd in mv)))
    stable = zmax <= SWEEP_Z
    if not stable:
        warnings.append(f"the estimates move with the window start (up to {zmax:.1f} sd over "
                        f"{len(rows) - 1} later starts, to {(starts[-1]) / period:.3g} periods): the standard errors include that spread as a "
                        "systematic term (see start_sweep); check the release transient or try a later --start")
    spread = {n: float(np.ptp([r[n] for r in rows])) for n in ("omega_n", "zeta")} if rows else {}
    return {"shifts": rows, "max_z": zmax, "stable": stable, "spread": spread, "systematic": systematic}


def _explained(tau, theta, w, sigma) -> float:
    """The energy the damped cosine ``theta`` explains over ``tau`` (less its offset), in σ²."""
    wts = w if w is not None else 1.0
    return float(np.sum(wts * (decay.model(tau, theta) - theta[-1]) ** 2)) / sigma ** 2


def _noise_reaches(n: int) -> float:
    """The most a damped cosine fitted to n samples of white noise explains, at a false-alarm
    probability of 1e-3: 2(ln M + ln 10³) + 6 σ², M ≈ n/2 periodogram ordinates."""
    return 2 * (np.log(max(n / 2, 2)) + np.log(1e3)) + 6


def _significant(tau, y, lo, sub, weights) -> bool:
    """Does the fit ``sub`` of the window from ``lo`` explain more than noise alone would (the
    threshold of _check_significance)?"""
    sel = tau >= lo
    w = weights[sel] if weights is not None else None
    return _explained(tau[sel] - lo, sub.theta, w, max(sub.sigma, 1e-300)) >= _noise_reaches(int(sel.sum()))


def _with_systematic(params: dict, cov: Covariance, sweep: dict | None, mass: float | None):
    """The parameters and covariance with the start sweep's systematic terms added in quadrature."""
    sys_sd = dict((sweep or {}).get("systematic") or {})
    if not sys_sd:
        return params, cov
    if mass is not None:   # k = m·ωn², c = 2·m·α
        if "omega_n" in sys_sd:
            sys_sd["k"] = 2 * mass * params["omega_n"].value * sys_sd["omega_n"]
        if "alpha" in sys_sd:
            sys_sd["c"] = 2 * mass * sys_sd["alpha"]
    out = dict(params)
    m = np.array(cov.matrix, float)
    for name, extra in sys_sd.items():
        p = params.get(name)
        if p is None or not p.determined or not np.isfinite(extra):
            continue
        out[name] = Param(p.value, float(np.hypot(p.stderr, extra)), p.unit, True, p.stderr, extra)
        if name in cov.names:
            i = cov.names.index(name)
            m[i, i] += extra ** 2
    return out, Covariance(cov.names, m)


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


def _two_modes(s: _State, win: _Window, fit1: nls.NLSFit):
    """The main mode plus the strongest residual line, fitted together (binned for the higher)."""
    f1 = fit1.theta[3] / (2 * np.pi)
    T = float(win.tau[-1] - win.tau[0])
    r = win.y - _predict(win, fit1)
    exclude = [(0.0, 0.2 * f1), (0.85 * f1, 1.15 * f1)] + [(h["f_hz"] - 2 / T, h["f_hz"] + 2 / T)
                                                          for h in s.hum_lines]
    # asked for, so a lower bar than the unprompted warning's 1e-3, but not a noise peak
    pk = spectral.residual_peak(win.tau, r, exclude, fap=0.01)
    if pk is None:
        raise IdentificationError("modes=2: the residuals of the one-mode fit hold no second line")
    f2 = pk["f_hz"]
    q = binning.factor(max(f1, f2), s.dt, PER_CYCLE) if win.tau.size > BIN_ABOVE else 1
    q = q if q >= MIN_BLOCK else 1
    b = binning.bin_means(win.tau, win.y, q * s.dt)
    win = _Window(win.tau, win.y, b)
    w2 = 2 * np.pi * f2
    poles = [(float(fit1.theta[2]), float(fit1.theta[3])), (float(fit1.theta[2]), w2)]
    th0 = decay.linear_amplitudes(b.tau, b.y, poles, weights=b.w)
    fit2 = nls.fit_decay(b.tau, b.y, modes=2, start=th0, degree=s.degree, weights=b.w)
    cov2 = fit2.cov[6:8, 6:8]
    q2 = decay.modal_quantities(float(fit2.theta[6]), float(fit2.theta[7]), cov2)
    amp2 = decay.amplitude(decay.ungain(fit2.theta, b.width, b.q), 1)
    out = {"f_hz": q2["f_n"][0] * np.sqrt(1 - q2["zeta"][0] ** 2), "amplitude": amp2,
           "unit": s.opts.unit, "quantities": q2, "fitted": True}
    return win, fit2, out


def _static_check(params, mass_kg, sag_m, warnings) -> Stiffness | None:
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
    return Stiffness(k_dyn, k_static, ratio, sag_m)
