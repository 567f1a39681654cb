"""A simulator of the paper's free-vibration test (docs/model.md §8), for sample data, tests and benchmarks.

A weight equal to the robot hangs at mid-span, settles, is removed at ``release_s``; the line then
rings down as the SDOF m·ÿ + c·ẏ + k·y = 0 from rest at ``x0_m`` below its new equilibrium. The
angle sensor (Z axis vertical) reads specific force in g: 1 g at rest plus ÿ/g. On top: the shock
of the weight coming off (a short burst at ``transient_hz``), white noise, int16 quantisation of the
±16 g range, sample-time jitter, lost samples, and optionally a weak second mode.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from olident.common.options import with_overrides
from olident.constants import PAPER_C_NS_M, PAPER_K_N_M, PAPER_MASS_KG, G

PAPER = {"mass_kg": PAPER_MASS_KG, "k_N_m": PAPER_K_N_M, "c_Ns_m": PAPER_C_NS_M}
INT16_G = 16.0 / 32768.0  # WT901 acceleration LSB in g


@dataclass(frozen=True)
class Truth:
    mass_kg: float
    k_N_m: float
    c_Ns_m: float

    @property
    def omega_n(self) -> float:
        return float(np.sqrt(self.k_N_m / self.mass_kg))

    @property
    def zeta(self) -> float:
        return float(self.c_Ns_m / (2 * np.sqrt(self.k_N_m * self.mass_kg)))

    @property
    def alpha(self) -> float:
        return self.zeta * self.omega_n

    @property
    def omega_d(self) -> float:
        return self.omega_n * float(np.sqrt(1 - self.zeta ** 2))


def sdof_free(t: np.ndarray, truth: Truth, x0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacement, velocity and acceleration (SI) of a release from rest at x0, t ≥ 0."""
    a, wd, wn = truth.alpha, truth.omega_d, truth.omega_n
    e = np.exp(-a * t)
    x = x0 * e * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    v = -x0 * wn ** 2 / wd * e * np.sin(wd * t)
    acc = -(truth.c_Ns_m * v + truth.k_N_m * x) / truth.mass_kg
    return x, v, acc


def acc_amplitude_g(truth: Truth, x0: float) -> float:
    """Initial envelope of the acceleration in g for a release from x0 (= ωn²·x0/g)."""
    return truth.omega_n ** 2 * abs(x0) / G


def noise_for_snr(amplitude: float, snr_db: float) -> float:
    """Noise sd giving SNR = 10·log10(A²/(2σ²)) for an initial envelope A (olident's definition)."""
    return amplitude / np.sqrt(2.0) / 10 ** (snr_db / 20.0)


@dataclass(frozen=True)
class ImuConditions:
    """The paper's free-vibration test as ``free_vibration_imu`` simulates it (SI units, g).

    Attributes
    ----------
    mass_kg, k_N_m, c_Ns_m : float
        The line (default the paper's 6.6 kg, 6468 N/m, 12.54 N·s/m).
    fs_hz, duration_s, release_s : float
        Sampling rate, record length and the moment the weight comes off.
    x0_m : float
        Where the line starts below its new equilibrium.
    noise_g, jitter_s, lost_fraction, lost_burst, quantise : float, float, float, int, bool
        White noise (g), sample-time jitter (s), the fraction of samples lost, one burst of lost
        samples, and the int16 quantisation of ±16 g.
    transient_g, transient_hz, transient_tau_s : float
        The shock of the weight coming off: a burst of this amplitude, frequency and decay time.
    offset_g : float
        The reading at rest (1 g: Z axis vertical).
    second_mode : tuple of float, optional
        (f_hz, zeta, amplitude_g) of a weak extra mode excited at release.
    """
    mass_kg: float = PAPER["mass_kg"]
    k_N_m: float = PAPER["k_N_m"]
    c_Ns_m: float = PAPER["c_Ns_m"]
    fs_hz: float = 200.0
    duration_s: float = 6.0
    release_s: float = 1.0
    x0_m: float = 0.003
    noise_g: float = 0.008
    jitter_s: float = 2e-4
    lost_fraction: float = 0.005
    lost_burst: int = 5
    quantise: bool = True
    transient_g: float = 0.15
    transient_hz: float = 38.0
    transient_tau_s: float = 0.04
    offset_g: float = 1.0
    second_mode: tuple | None = None


def free_vibration_imu(conditions: ImuConditions | None = None, /, *, seed: int = 0,
                       **overrides) -> dict[str, np.ndarray]:
    """Simulated ``imu.csv`` columns of one free-vibration run.

    Parameters
    ----------
    conditions : ImuConditions, optional
        The test (default ``ImuConditions()``, the paper's).
    seed : int
        Seed of the noise, jitter and lost samples.
    **overrides
        Fields of ``ImuConditions`` replacing those of ``conditions`` (``fs_hz=100.0``); an unknown
        name raises TypeError.

    Returns
    -------
    dict with ``t_s`` (sample times, uneven), ``device_time_s`` (the sensor clock, ms resolution),
    ``acc_z_g``, and ``truth`` (a ``Truth``).
    """
    c = with_overrides(ImuConditions, conditions, overrides, "free_vibration_imu")
    rng = np.random.default_rng(seed)
    truth = Truth(c.mass_kg, c.k_N_m, c.c_Ns_m)
    n = int(round(c.duration_s * c.fs_hz))
    t = np.arange(n) / c.fs_hz + rng.normal(0.0, c.jitter_s, n)
    t = np.sort(t - t.min())
    tr = t - c.release_s
    after = tr >= 0
    acc = np.zeros(n)
    _, _, a = sdof_free(tr[after], truth, c.x0_m)
    acc[after] = a / G
    # before release the line holds still with the weight on it
    shock = c.transient_g * np.exp(-np.clip(tr, 0, None) / c.transient_tau_s) * np.sin(2 * np.pi * c.transient_hz * tr)
    acc[after] += shock[after]
    if c.second_mode is not None:
        f2, z2, a2 = c.second_mode
        w2 = 2 * np.pi * f2
        acc[after] += a2 * np.exp(-z2 * w2 * tr[after]) * np.cos(w2 * np.sqrt(1 - z2 ** 2) * tr[after])
    y = c.offset_g + acc + rng.normal(0.0, c.noise_g, n)
    if c.quantise:
        y = np.clip(np.round(y / INT16_G), -32768, 32767) * INT16_G
    keep = np.ones(n, bool)
    keep[rng.random(n) < c.lost_fraction] = False
    if c.lost_burst:
        i = int(rng.integers(n // 3, 2 * n // 3))
        keep[i:i + c.lost_burst] = False
    dev = np.floor(t * 1000.0) / 1000.0
    return {"t_s": t[keep], "device_time_s": dev[keep], "acc_z_g": y[keep], "truth": truth}


@dataclass(frozen=True)
class DecayConditions:
    """A bare damped cosine in white noise, as ``decay`` draws it.

    Attributes
    ----------
    fs_hz, duration_s : float
        Sampling rate and length.
    f_hz, zeta : float
        The damped frequency and the damping ratio.
    amplitude, snr_db, offset, phase : float
        Initial envelope, SNR = 10·log10(A²/2σ²), constant offset and phase (rad).
    """
    fs_hz: float = 200.0
    duration_s: float = 5.0
    f_hz: float = 5.0
    zeta: float = 0.03
    amplitude: float = 1.0
    snr_db: float = 30.0
    offset: float = 0.0
    phase: float = 0.0


def decay(conditions: DecayConditions | None = None, /, *, seed: int = 0,
          **overrides) -> tuple[np.ndarray, np.ndarray, float]:
    """A bare damped cosine in white noise from t = 0: (t, y, noise_sd). ``f_hz`` is the damped frequency.

    Parameters
    ----------
    conditions : DecayConditions, optional
        The decay (default ``DecayConditions()``).
    seed : int
        Seed of the noise.
    **overrides
        Fields of ``DecayConditions`` replacing those of ``conditions``; an unknown name raises TypeError.
    """
    c = with_overrides(DecayConditions, conditions, overrides, "decay")
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(c.duration_s * c.fs_hz))) / c.fs_hz
    wn = 2 * np.pi * c.f_hz / np.sqrt(1 - c.zeta ** 2)
    wd = 2 * np.pi * c.f_hz
    sd = noise_for_snr(c.amplitude, c.snr_db)
    y = c.offset + c.amplitude * np.exp(-c.zeta * wn * t) * np.cos(wd * t + c.phase) + rng.normal(0, sd, t.size)
    return t, y, sd


@dataclass(frozen=True)
class NonlinearDecayConditions:
    """ÿ + 2ζωn·ẏ + quad·ẏ|ẏ| + ωn²·y + cubic·y³ = 0 from rest at x0, as ``nonlinear_decay`` solves it.

    Attributes
    ----------
    fs_hz, duration_s : float
        Sampling rate and length.
    omega_n, zeta, quad, cubic : float
        The linear part, the quadratic damping and the cubic (hardening) spring.
    x0, noise_sd : float
        The start and the white noise's sd.
    """
    fs_hz: float = 200.0
    duration_s: float = 8.0
    omega_n: float = 31.3
    zeta: float = 0.01
    quad: float = 0.0
    cubic: float = 0.0
    x0: float = 1.0
    noise_sd: float = 0.0


def nonlinear_decay(conditions: NonlinearDecayConditions | None = None, /, *, seed: int = 0,
                    **overrides) -> tuple[np.ndarray, np.ndarray]:
    """Free decay of ÿ + 2ζωn·ẏ + quad·ẏ|ẏ| + ωn²·y + cubic·y³ = 0 from rest at x0, in white noise.

    Quadratic (aerodynamic-like) damping makes ζ grow with amplitude; a cubic (hardening) spring
    makes ωn grow with it: the nonlinear lines that the amplitude check must catch. ``conditions``
    (a ``NonlinearDecayConditions``) and keyword ``overrides`` of its fields set the decay.
    """
    from scipy.integrate import solve_ivp

    c = with_overrides(NonlinearDecayConditions, conditions, overrides, "nonlinear_decay")
    t = np.arange(int(round(c.duration_s * c.fs_hz))) / c.fs_hz
    zeta, omega_n, quad, cubic = c.zeta, c.omega_n, c.quad, c.cubic

    def rhs(_, s):
        y, v = s
        return (v, -2 * zeta * omega_n * v - quad * v * abs(v) - omega_n ** 2 * y - cubic * y ** 3)

    sol = solve_ivp(rhs, (0.0, t[-1]), (c.x0, 0.0), t_eval=t, rtol=1e-10, atol=1e-12 * abs(c.x0), method="DOP853")
    rng = np.random.default_rng(seed)
    return t, sol.y[0] + rng.normal(0.0, c.noise_sd, t.size)


def short_release(seed: int, zeta_range=(0.1, 0.6)) -> tuple[np.ndarray, np.ndarray, dict]:
    """A teaching lab's record of a strongly damped release from rest: (t, y, truth).

    Drawn at random: ζ in ``zeta_range``, f_n 1–8 Hz, 100 or 200 Hz sampling, a flat lead of
    0–5 s at 10 units, the decay to e⁻⁶ of its envelope, a flat tail of 1–10 s, SNR 20–40 dB
    (10·log10(A²/2σ²), white noise). With ζ ≥ 1 (``zeta_range`` above 1) the release is
    overdamped: two exponentials, no crossing of the final level — a record with no oscillation.
    ``truth`` holds zeta, omega_n, the release time and the noise sd.
    """
    g = np.random.default_rng(seed)
    zeta = float(g.uniform(*zeta_range))
    wn = 2 * np.pi * float(g.uniform(1.0, 8.0))
    fs = float(g.choice([100.0, 200.0]))
    lead, tail, snr = float(g.uniform(0.0, 5.0)), float(g.uniform(1.0, 10.0)), float(g.uniform(20.0, 40.0))
    if zeta < 1:
        al, wd = zeta * wn, wn * np.sqrt(1 - zeta ** 2)
        slowest = al
    else:   # λ1,2 = ωn(ζ ∓ √(ζ² − 1)); from rest: (λ2·e^(−λ1τ) − λ1·e^(−λ2τ)) / (λ2 − λ1)
        root = np.sqrt(max(zeta ** 2 - 1, 1e-8))
        l1, l2 = wn * (zeta - root), wn * (zeta + root)
        slowest = l1
    t = np.arange(0.0, lead + 6.0 / slowest + tail, 1.0 / fs)
    tau = np.clip(t - lead, 0.0, None)
    if zeta < 1:
        y = 10.0 * np.exp(-al * tau) * (np.cos(wd * tau) + al / wd * np.sin(wd * tau))
    else:
        y = 10.0 * (l2 * np.exp(-l1 * tau) - l1 * np.exp(-l2 * tau)) / (l2 - l1)
    sd = noise_for_snr(10.0, snr)
    y = y + g.normal(0.0, sd, t.size)
    return t, y, {"zeta": zeta, "omega_n": wn, "release_s": lead, "noise_sd": sd, "fs_hz": fs, "snr_db": snr}


def strike(seed: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """A struck tuning fork or bar as a 5 kHz DAQ records it: (t, y, truth).

    Drawn at random: the fundamental f1 100–500 Hz decaying at α1 1–4 1/s, the second mode at
    6.27·f1 (a fork's; left out above 0.45 of the rate) decaying at 30–100 1/s with 0.3–1.5× the
    fundamental's amplitude, and the strike itself, a broad-band click (white noise dying in 1 ms,
    twice the amplitude), all starting at rest at 0.2–0.5 s; 2.5 s in all, the fundamental at
    30–50 dB. ``truth`` holds the fundamental's zeta, omega_n, the strike time and the noise sd.
    """
    g = np.random.default_rng(seed)
    fs, T = 5000.0, 2.5
    f1, a1 = float(g.uniform(100.0, 500.0)), float(g.uniform(1.0, 4.0))
    strike_s, snr = float(g.uniform(0.2, 0.5)), float(g.uniform(30.0, 50.0))
    t = np.arange(0.0, T, 1.0 / fs)
    tau = np.clip(t - strike_s, 0.0, None)
    on = t >= strike_s
    y = np.where(on, np.exp(-a1 * tau) * np.sin(2 * np.pi * f1 * tau), 0.0)
    if 6.27 * f1 < 0.45 * fs:
        a2, amp2 = float(g.uniform(30.0, 100.0)), float(g.uniform(0.3, 1.5))
        y += np.where(on, amp2 * np.exp(-a2 * tau) * np.sin(2 * np.pi * 6.27 * f1 * tau + g.uniform(0, 2 * np.pi)), 0.0)
    y += np.where(on, 2.0 * np.exp(-tau / 1e-3) * g.normal(0.0, 1.0, t.size), 0.0)
    sd = noise_for_snr(1.0, snr)
    y = y + g.normal(0.0, sd, t.size)
    wd = 2 * np.pi * f1
    wn = float(np.hypot(a1, wd))
    return t, y, {"zeta": a1 / wn, "omega_n": wn, "release_s": strike_s, "noise_sd": sd, "snr_db": snr}


SAMPLE_RUNS = 5


def sample_runs(n: int = SAMPLE_RUNS) -> list[dict]:
    """The bundled sample decays: the paper's test repeated n times, each release a little different."""
    rng = np.random.default_rng(2025)
    runs = []
    for i in range(n):
        runs.append(free_vibration_imu(x0_m=float(rng.uniform(0.0025, 0.0035)),
                                       release_s=float(rng.uniform(0.8, 1.3)), seed=100 + i))
    return runs


# --------------------------------------------------------------------------------------------------
# DAQ records: the free-vibration files real labs write (a quiet lead, a release, hum, drift, an ADC)
# --------------------------------------------------------------------------------------------------

DAQ_RELEASES = ("step", "ramp", "tap")
DAQ_QUANTITIES = ("displacement", "acceleration")
DAQ_DRIFTS = ("exp", "linear", "quadratic")


@dataclass(frozen=True)
class DaqTruth:
    """The line's modal truth: fn = ωn/2π (undamped), ζ, α = ζωn, ωd = ωn√(1 − ζ²)."""
    f_n: float
    omega_n: float
    zeta: float
    alpha: float
    omega_d: float

    @property
    def f_d(self) -> float:
        return self.omega_d / (2 * np.pi)


@dataclass(frozen=True, eq=False)
class DaqRecord:
    """One simulated DAQ record of a free-vibration test (see ``daq_record``).

    ``t`` are the true sampling instants (s, strictly increasing, jittered when asked), ``y`` what
    the DAQ wrote there. ``theta`` = [a, b, α, ωd, d] is the olident decay model referred to
    τ = t − ``free_s``: ``clean`` = e^(−ατ)(a cos ωdτ + b sin ωdτ) + d for τ ≥ 0, d = offset.
    """
    t: np.ndarray
    y: np.ndarray
    noise_sd: float
    truth: DaqTruth
    release_s: float          # the excitation starts (record clock; < 0 when before the record)
    free_s: float             # the free decay starts: end of the ramp or tap, = release_s for a step
    amplitude: float          # initial envelope of the measured quantity at free_s
    hum: list                 # [(f_hz, rms), …] of the hum harmonics actually added
    drift: np.ndarray         # the drift added at each sample (same unit as y)
    theta: np.ndarray         # [a, b, alpha, omega_d, offset] referred to τ = t − free_s
    conditions: dict          # the arguments of daq_record
    clean: np.ndarray         # the noiseless signal + offset at t (no noise, hum, drift or ADC)
    quantity: str             # "displacement" or "acceleration"
    lsb: float | None         # ADC step (None without quantisation)
    full_scale: float | None  # ADC range ±full_scale (None without quantisation)


def _free_state(tau, x0, v0, alpha, wd, wn):
    """Displacement and velocity of the free SDOF (m = 1, c = 2α, k = ωn²) from (x0, v0) at τ = 0."""
    e = np.exp(-alpha * tau)
    c, s = np.cos(wd * tau), np.sin(wd * tau)
    x = e * (x0 * c + (v0 + alpha * x0) / wd * s)
    v = e * (v0 * c - (wn ** 2 * x0 + alpha * v0) / wd * s)
    return x, v


def _forced_state(s, release, T, alpha, wd, wn):
    """(x, v, F) during the excitation, 0 ≤ s ≤ T, for the unit load (m = 1, k = ωn², c = 2α).

    Closed forms, particular + homogeneous solution:
    ramp  F = k(1 − s/T) from the static rest at x = 1:  x_p = 1 − s/T + c/(kT), ẋ_p = −1/T;
    tap   F = k·sin(πs/T) from rest at 0:  x_p = Im(k·H·e^(iΩs)), H = 1/(k − Ω² + icΩ), Ω = π/T.
    """
    k, c = wn ** 2, 2 * alpha
    if release == "ramp":
        xp, vp = 1.0 - s / T + c / (k * T), np.full_like(s, -1.0 / T)
        xh, vh = _free_state(s, -c / (k * T), 1.0 / T, alpha, wd, wn)
        F = k * (1.0 - s / T)
    else:  # tap
        W = np.pi / T
        H = k / (k - W ** 2 + 1j * c * W)
        ph = H * np.exp(1j * W * s)
        xp, vp = ph.imag, (1j * W * ph).imag
        xh, vh = _free_state(s, -H.imag, -W * H.real, alpha, wd, wn)
        F = k * np.sin(W * s)
    return xp + xh, vp + vh, F


def _unit_response(t_rel, release, T, alpha, wd, wn):
    """x, ẋ, ẍ of the unit load at t_rel = t − release (any, unsorted), and the state at the free start."""
    k, c = wn ** 2, 2 * alpha
    x = np.full(t_rel.shape, 0.0 if release == "tap" else 1.0)  # before: at rest (static sag or 0)
    v = np.zeros(t_rel.shape)
    F = np.full(t_rel.shape, 0.0 if release == "tap" else k)
    if release == "step":
        xT, vT = 1.0, 0.0
    else:
        xT, vT, _ = _forced_state(np.array([T]), release, T, alpha, wd, wn)
        xT, vT = float(xT[0]), float(vT[0])
        during = (t_rel >= 0) & (t_rel < T)
        if during.any():
            x[during], v[during], F[during] = _forced_state(t_rel[during], release, T, alpha, wd, wn)
    after = t_rel >= T
    if after.any():
        x[after], v[after] = _free_state(t_rel[after] - T, xT, vT, alpha, wd, wn)
        F[after] = 0.0
    acc = F - c * v - k * x
    return x, v, acc, (xT, vT)


@dataclass(frozen=True)
class DaqConditions:
    """What ``daq_record`` simulates: the line, the release and the DAQ's imperfections.

    Attributes
    ----------
    fs_hz, duration_s : float
        Sampling rate [Hz] and record length [s].
    f_hz, zeta : float
        The line's undamped natural frequency [Hz] and damping ratio (0 < ζ < 1).
    lead_s : float
        The quiet lead before the release [s] (negative: the record starts mid-decay).
    release : {"step", "ramp", "tap"}
        How the line is let go; ``ramp_s`` and ``tap_s`` [s] set the ramp's and the tap's length.
    quantity : {"displacement", "acceleration"}
        What the DAQ measures; ``amplitude`` is its initial envelope at the free start.
    snr_db : float or None
        SNR = 10·log10(A²/2σ²) of the white noise (None or inf: none).
    hum_hz, hum_rel, hum_harmonics : float or None, float, tuple of float
        Mains hum: its frequency, its level against σ and the harmonics' relative levels.
    drift_rel, drift_kind : float, {"exp", "linear", "quadratic"}
        The drift's change over the record (× amplitude) and its shape.
    bits, full_scale : int or None, float or None
        The ADC's resolution and range ±full_scale (None: no quantisation / automatic range).
    offset, jitter_s : float
        A constant offset, and the sd of the sampling instants' jitter [s].
    """
    fs_hz: float = 1000.0
    duration_s: float = 10.0
    f_hz: float = 5.0
    zeta: float = 0.02
    lead_s: float = 1.0
    release: str = "step"
    ramp_s: float | None = None
    tap_s: float | None = None
    quantity: str = "displacement"
    amplitude: float = 1.0
    snr_db: float | None = 40.0
    hum_hz: float | None = None
    hum_rel: float = 1.0
    hum_harmonics: tuple = (1.0,)
    drift_rel: float = 0.0
    drift_kind: str = "exp"
    bits: int | None = None
    full_scale: float | None = None
    offset: float = 0.0
    jitter_s: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "hum_harmonics", tuple(self.hum_harmonics))


def _check_daq(c: DaqConditions) -> int:
    """Refuse conditions that make no free decay; the number of samples."""
    if not (c.fs_hz > 0 and c.duration_s > 0 and c.f_hz > 0):
        raise ValueError("fs_hz, duration_s and f_hz must be positive")
    if not 0 < c.zeta < 1:
        raise ValueError(f"zeta must be in (0, 1) for a decaying oscillation, got {c.zeta}")
    if c.release not in DAQ_RELEASES:
        raise ValueError(f"release must be one of {DAQ_RELEASES}, got {c.release!r}")
    if c.quantity not in DAQ_QUANTITIES:
        raise ValueError(f"quantity must be one of {DAQ_QUANTITIES}, got {c.quantity!r}")
    if c.drift_kind not in DAQ_DRIFTS:
        raise ValueError(f"drift_kind must be one of {DAQ_DRIFTS}, got {c.drift_kind!r}")
    if not c.amplitude > 0:
        raise ValueError("amplitude must be positive")
    if c.bits is not None and not 2 <= int(c.bits) <= 32:
        raise ValueError("bits must be None or 2…32")
    n = int(round(c.duration_s * c.fs_hz))
    if n < 2:
        raise ValueError("the record needs at least two samples")
    return n


def _excitation_s(c: DaqConditions) -> float:
    """How long the release's excitation lasts: 0 for a step, the ramp's or the tap's length."""
    if c.release == "step":
        return 0.0
    if c.release == "ramp":
        T = 0.25 / c.f_hz if c.ramp_s is None else float(c.ramp_s)
    else:
        T = 0.1 / c.f_hz if c.tap_s is None else float(c.tap_s)
    if not T > 0:
        raise ValueError("ramp_s / tap_s must be positive")
    return T


def _sample_times(c: DaqConditions, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """(nominal, true) sampling instants: every 1/fs_hz, jittered and sorted when asked."""
    t_nom = np.arange(n) / c.fs_hz
    t = t_nom
    if c.jitter_s and c.jitter_s > 0:
        t = np.sort(t_nom + rng.normal(0.0, c.jitter_s, n))
        d = np.diff(t)
        if np.any(d <= 0):  # exact ties (practically never): nudge by the float spacing
            t = t[0] + np.concatenate(([0.0], np.cumsum(np.maximum(d, np.spacing(np.abs(t[1:])) * 4))))
    return t_nom, t


def _scaled_response(c: DaqConditions, t: np.ndarray, T: float, truth: DaqTruth) -> tuple[np.ndarray, np.ndarray]:
    """(theta, clean): the unit-load response scaled so the measured envelope at the free start = amplitude."""
    alpha, wd, wn = truth.alpha, truth.omega_d, truth.omega_n
    x, _, acc, (xT, vT) = _unit_response(t - float(c.lead_s), c.release, T, alpha, wd, wn)
    if c.quantity == "displacement":
        q, q0, dq0 = x, xT, vT
    else:
        accT = -2 * alpha * vT - wn ** 2 * xT
        q, q0, dq0 = acc, accT, -2 * alpha * accT - wn ** 2 * vT
    a_u, b_u = q0, (dq0 + alpha * q0) / wd
    scale = c.amplitude / np.hypot(a_u, b_u)
    theta = np.array([scale * a_u, scale * b_u, alpha, wd, float(c.offset)])
    return theta, c.offset + scale * q


def _add_hum(c: DaqConditions, y: np.ndarray, t: np.ndarray, sd: float, rng) -> tuple[np.ndarray, list]:
    """y with the mains hum below Nyquist added, and [(f_hz, rms), …] of what was added."""
    hum = []
    if c.hum_hz is None:
        return y, hum
    phases = rng.uniform(0.0, 2 * np.pi, len(c.hum_harmonics))
    for k, (h, ph) in enumerate(zip(c.hum_harmonics, phases), 1):
        fk = k * c.hum_hz
        if fk >= c.fs_hz / 2:
            continue
        rms = h * c.hum_rel * sd
        hum.append((float(fk), float(rms)))
        if rms:
            y = y + rms * np.sqrt(2.0) * np.cos(2 * np.pi * fk * t + ph)
    return y, hum


def _drift(c: DaqConditions, t: np.ndarray, span: float) -> np.ndarray:
    """The drift at each sample, changing by drift_rel·amplitude over the record."""
    u = (t - t[0]) / span
    if c.drift_kind == "exp":
        shape = (1 - np.exp(-3.0 * u)) / (1 - np.exp(-3.0))  # τ = span/3, scaled to change by 1
    elif c.drift_kind == "linear":
        shape = u
    else:
        shape = u ** 2
    return c.drift_rel * c.amplitude * shape


def _quantise(c: DaqConditions, y: np.ndarray, clean: np.ndarray) -> tuple[np.ndarray, float | None, float | None]:
    """(y through the ADC, its LSB, its range); y unchanged and (None, None) without ``bits``."""
    if c.bits is None:
        return y, None, None
    full_scale = c.full_scale
    if full_scale is None:
        peak = max(c.amplitude, float(np.max(np.abs(clean - c.offset))))
        full_scale = 4.0 * (peak + abs(c.drift_rel) * c.amplitude + abs(c.offset))
    fsr = float(full_scale)
    lsb = 2 * fsr / 2 ** int(c.bits)
    half = 2 ** (int(c.bits) - 1)
    return np.clip(np.round(y / lsb), -half, half - 1) * lsb, lsb, fsr


def daq_record(conditions: DaqConditions | None = None, /, *, seed: int = 0, **overrides) -> DaqRecord:
    """A free-vibration record as a lab DAQ writes it: quiet lead, release, free decay, imperfections.

    The line is the SDOF m·ẍ + c·ẋ + k·x = F(t) with undamped natural frequency ``f_hz`` and damping
    ratio ``zeta`` (0 < ζ < 1), solved in closed form at the true sampling instants (exact, also
    with jitter, vectorised: 10⁶ samples take a fraction of a second). The record's clock starts at
    0 with samples every 1/fs_hz; the excitation starts at ``release_s = lead_s`` (negative: the
    record starts −lead_s after it, mid-decay):

    - ``"step"``: a static load held, then removed at once: the line starts from rest at its static
      sag from the new equilibrium (ẍ jumps there);
    - ``"ramp"``: the load removed linearly over ``ramp_s`` (default a quarter of 1/f_hz);
    - ``"tap"``: a half-sine hammer pulse of ``tap_s`` (default a tenth of 1/f_hz) from rest at 0.

    The free decay starts at ``free_s`` (the end of the ramp or tap). Everything is scaled so that
    the initial envelope of the measured ``quantity`` (``"displacement"`` x or ``"acceleration"``
    ẍ, same unit as ``amplitude``) at ``free_s`` equals ``amplitude``: for a step in displacement
    the line starts at ``amplitude·ωd/ωn`` (the envelope of x0(cos ωdτ + α/ωd sin ωdτ) is x0·ωn/ωd).

    Imperfections, each from its own random stream of ``seed`` (toggling one leaves the others):
    white noise of sd σ with SNR = 10·log10(A²/2σ²) (``snr_db`` None or inf: none); mains hum
    Σ h_k·hum_rel·σ·√2·cos(2πk·hum_hz·t + φ_k), h_k = hum_harmonics[k−1], random φ_k, harmonics at
    or above Nyquist left out (the DAQ's anti-alias filter); a drift changing by drift_rel·A over
    the record (``"exp"`` thermal D(1 − e^(−t/τ)), τ = span/3; ``"linear"``; ``"quadratic"``);
    ``offset``; ``bits``-bit quantisation of ±``full_scale`` (LSB = 2·full_scale/2^bits, codes
    −2^(bits−1) … 2^(bits−1)−1; default full_scale = 4·(peak + |drift| + |offset|)); Gaussian
    jitter of sd ``jitter_s`` on the sampling instants (``t`` are the true, sorted instants).

    Parameters
    ----------
    conditions : DaqConditions, optional
        The record (default ``DaqConditions()``: 1 kHz, 10 s, 5 Hz, ζ 0.02, 1 s lead, step, 40 dB).
    seed : int
        Seed of the imperfections' random streams.
    **overrides
        Fields of ``DaqConditions`` replacing those of ``conditions`` (``fs_hz=200.0, zeta=0.01``;
        ``**DAQ_CONDITIONS[name]``); an unknown name raises TypeError.

    Returns
    -------
    DaqRecord
    """
    c = with_overrides(DaqConditions, conditions, overrides, "daq_record")
    n = _check_daq(c)
    wn = 2 * np.pi * c.f_hz
    truth = DaqTruth(f_n=float(c.f_hz), omega_n=float(wn), zeta=float(c.zeta), alpha=float(c.zeta * wn),
                     omega_d=float(wn * np.sqrt(1 - c.zeta ** 2)))
    T = _excitation_s(c)
    release_s = float(c.lead_s)

    r_jit, r_noise, r_hum = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    t_nom, t = _sample_times(c, n, r_jit)
    theta, clean = _scaled_response(c, t, T, truth)
    sd = 0.0 if c.snr_db is None or np.isinf(c.snr_db) else float(noise_for_snr(c.amplitude, c.snr_db))
    y = clean + (r_noise.normal(0.0, sd, n) if sd > 0 else 0.0)
    y, hum = _add_hum(c, y, t, sd, r_hum)
    drift = _drift(c, t, t_nom[-1])
    y, lsb, fsr = _quantise(c, y + drift, clean)

    for arr in (t, y, clean, drift, theta):
        arr.flags.writeable = False
    return DaqRecord(t=t, y=y, noise_sd=sd, truth=truth, release_s=release_s, free_s=release_s + T,
                     amplitude=float(c.amplitude), hum=hum, drift=drift, theta=theta,
                     conditions={**asdict(c), "seed": seed}, clean=clean, quantity=c.quantity, lsb=lsb,
                     full_scale=fsr)


# name → daq_record kwargs: the range of rigs, lines and DAQs a benchmark must cover. Every cell holds
# ≥ 3 cycles after the release at 20–40 dB; all stay ≤ 300k samples except the two "long_" cells.
DAQ_CONDITIONS: dict[str, dict] = {
    # the defaults: 1 kHz, 10 s, 5 Hz, ζ 0.02, 1 s quiet lead, step release, 40 dB
    "baseline": dict(),
    # 100 Hz DAQ (20 samples a cycle), 30 s, 5 Hz line, ζ 0.003, 0.5 s lead, step, 30 dB
    "rate_100hz": dict(fs_hz=100.0, duration_s=30.0, f_hz=5.0, zeta=0.003, lead_s=0.5, snr_db=30.0),
    # 200 Hz DAQ, 20 s, 5 Hz line, ζ 0.01, 0.5 s lead, ramp release, 35 dB
    "rate_200hz": dict(fs_hz=200.0, duration_s=20.0, f_hz=5.0, zeta=0.01, lead_s=0.5, release="ramp", snr_db=35.0),
    # 500 Hz DAQ, 60 s, 0.5 Hz line (30 cycles), ζ 0.003, 0.5 s lead, ramp, 30 dB
    "rate_500hz": dict(fs_hz=500.0, duration_s=60.0, f_hz=0.5, zeta=0.003, lead_s=0.5, release="ramp", snr_db=30.0),
    # 2 kHz DAQ, 10 s, 50 Hz line (40 samples a cycle), ζ 0.003, 0.5 s lead, hammer tap, 40 dB
    "rate_2khz": dict(fs_hz=2000.0, duration_s=10.0, f_hz=50.0, zeta=0.003, lead_s=0.5, release="tap"),
    # 10 kHz DAQ, 5 s, 50 Hz line, ζ 0.03, 0.5 s lead, tap, 40 dB
    "rate_10khz": dict(fs_hz=10000.0, duration_s=5.0, f_hz=50.0, zeta=0.03, lead_s=0.5, release="tap"),
    # ζ 5e-4 (τ = 64 s): 200 Hz, 10 min, 5 Hz, no lead (release at the first sample), step, 40 dB
    "zeta_5e-4": dict(fs_hz=200.0, duration_s=600.0, f_hz=5.0, zeta=5e-4, lead_s=0.0),
    # ζ 0.003 (τ = 10.6 s): 500 Hz, 60 s, 5 Hz, 0.5 s lead, step, 35 dB
    "zeta_0.003": dict(fs_hz=500.0, duration_s=60.0, f_hz=5.0, zeta=0.003, lead_s=0.5, snr_db=35.0),
    # ζ 0.03 (τ = 1.06 s): 1 kHz, 10 s, 5 Hz, 0.5 s lead, step, 40 dB
    "zeta_0.03": dict(fs_hz=1000.0, duration_s=10.0, f_hz=5.0, zeta=0.03, lead_s=0.5),
    # ζ 0.1: 1 kHz, 5 s, 5 Hz, 0.5 s lead, ramp, 40 dB (over in ~2 s)
    "zeta_0.1": dict(fs_hz=1000.0, duration_s=5.0, f_hz=5.0, zeta=0.1, lead_s=0.5, release="ramp"),
    # ζ 0.3: 1 kHz, 5 s, 5 Hz, 0.5 s lead, tap, 40 dB (the envelope falls ×7 a cycle)
    "zeta_0.3": dict(fs_hz=1000.0, duration_s=5.0, f_hz=5.0, zeta=0.3, lead_s=0.5, release="tap"),
    # 0.5 Hz line: 200 Hz, 120 s (60 cycles), ζ 0.01, 0.5 s lead, step, 35 dB
    "line_0.5hz": dict(fs_hz=200.0, duration_s=120.0, f_hz=0.5, zeta=0.01, lead_s=0.5, snr_db=35.0),
    # 50 Hz line on a 500 Hz DAQ (10 samples a cycle), 10 s, ζ 0.01, 0.5 s lead, tap, 30 dB
    "line_50hz": dict(fs_hz=500.0, duration_s=10.0, f_hz=50.0, zeta=0.01, lead_s=0.5, release="tap", snr_db=30.0),
    # no quiet lead: the record starts 0.3 s into the decay (lead −0.3 s), 1 kHz, 10 s, 5 Hz, ζ 0.02
    "lead_none": dict(lead_s=-0.3),
    # a ramp that began 0.02 s before the record: starts mid-ramp, the free decay 0.03 s in, 1 kHz, 10 s
    "lead_mid_ramp": dict(lead_s=-0.02, release="ramp", zeta=0.01),
    # lead 0: released at the first sample, 1 kHz, 10 s, 5 Hz, ζ 0.02, ramp
    "lead_zero": dict(lead_s=0.0, release="ramp"),
    # 60 s quiet lead before the release, 200 Hz, 90 s, 5 Hz, ζ 0.01, step, 35 dB
    "lead_60s": dict(fs_hz=200.0, duration_s=90.0, f_hz=5.0, zeta=0.01, lead_s=60.0, snr_db=35.0),
    # ramp release over a quarter period, 1 kHz, 10 s, 5 Hz, ζ 0.02, 1 s lead
    "release_ramp": dict(release="ramp"),
    # hammer tap of a tenth of a period, 1 kHz, 10 s, 5 Hz, ζ 0.02, 1 s lead
    "release_tap": dict(release="tap"),
    # decay over within a tenth of the record: 10 Hz, ζ 0.037 (envelope ×0.1 in 1 s), 1 kHz, 10 s, 40 dB, 1 s lead
    "fast_decay": dict(fs_hz=1000.0, duration_s=10.0, f_hz=10.0, zeta=0.037, lead_s=1.0, snr_db=40.0),
    # 50 Hz mains hum, fundamental + 2 harmonics each at the noise level, 1 kHz, 10 s, 5 Hz, 30 dB
    "hum_50hz": dict(hum_hz=50.0, hum_harmonics=(1.0, 1.0, 1.0), snr_db=30.0),
    # 60 Hz mains hum + 2 harmonics at the noise level, 500 Hz, 20 s, 5 Hz, ζ 0.01, 30 dB
    "hum_60hz": dict(fs_hz=500.0, duration_s=20.0, zeta=0.01, hum_hz=60.0, hum_harmonics=(1.0, 1.0, 1.0),
                     snr_db=30.0),
    # thermal (exponential) drift of 20 % of A, 1 kHz, 20 s, 5 Hz, ζ 0.01, 0.5 s lead, 35 dB
    "drift_exp": dict(duration_s=20.0, zeta=0.01, lead_s=0.5, drift_rel=0.2, drift_kind="exp", snr_db=35.0),
    # linear drift of 20 % of A, 200 Hz, 60 s, 0.5 Hz line, ζ 0.01, 0.5 s lead, ramp, 35 dB
    "drift_linear": dict(fs_hz=200.0, duration_s=60.0, f_hz=0.5, zeta=0.01, lead_s=0.5, release="ramp",
                         drift_rel=0.2, drift_kind="linear", snr_db=35.0),
    # quadratic drift of 20 % of A, 500 Hz, 30 s, 5 Hz, ζ 0.003, 0.5 s lead, step, 35 dB
    "drift_quadratic": dict(fs_hz=500.0, duration_s=30.0, zeta=0.003, lead_s=0.5, drift_rel=0.2,
                            drift_kind="quadratic", snr_db=35.0),
    # 16-bit ADC of ±10 (V) reading a 0.1 V decay: LSB ≈ σ/2.3 at 40 dB, 1 kHz, 10 s, 5 Hz
    "adc_16bit": dict(amplitude=0.1, bits=16, full_scale=10.0),
    # 24-bit ADC of ±2.5 V, 1 mV decay on a 0.5 V offset, 1 kHz, 10 s, 5 Hz, 40 dB
    "adc_24bit": dict(amplitude=0.001, offset=0.5, bits=24, full_scale=2.5),
    # the paper's IMU: 200 Hz, 6 s, 4.98 Hz, ζ 0.0303, 1 s lead, step, 0.3 g in acceleration on 1 g,
    # int16 of ±16 g, 0.2 ms jitter, 28 dB
    "imu_like": dict(fs_hz=200.0, duration_s=6.0, f_hz=4.98, zeta=0.0303, lead_s=1.0, quantity="acceleration",
                     amplitude=0.3, snr_db=28.0, offset=1.0, bits=16, full_scale=16.0, jitter_s=2e-4),
    # accelerometer and hammer: tap, acceleration, 2 kHz, 10 s, 5 Hz, ζ 0.01, 0.5 s lead, 50 Hz hum, 35 dB
    "accel_tap": dict(fs_hz=2000.0, duration_s=10.0, zeta=0.01, lead_s=0.5, release="tap",
                      quantity="acceleration", hum_hz=50.0, snr_db=35.0),
    # jittered clock (20 µs on 2 kHz), 10 s, 5 Hz, ζ 0.02, 1 s lead, step, 40 dB
    "jitter_2khz": dict(fs_hz=2000.0, jitter_s=2e-5),
    # long: 10 kHz, 60 s (600k samples), 50 Hz line, ζ 5e-4 (τ = 6.4 s), 0.5 s lead, tap, 40 dB
    "long_10khz_60s": dict(fs_hz=10000.0, duration_s=60.0, f_hz=50.0, zeta=5e-4, lead_s=0.5, release="tap"),
    # long: 2 kHz, 10 min (1.2M samples), 0.5 Hz line, ζ 5e-4 (τ = 637 s), 60 s lead, step, 30 dB, exp drift
    "long_2khz_10min": dict(fs_hz=2000.0, duration_s=600.0, f_hz=0.5, zeta=5e-4, lead_s=60.0, snr_db=30.0,
                            drift_rel=0.2),
}
DAQ_LONG = frozenset(name for name in DAQ_CONDITIONS if name.startswith("long_"))


def main(argv: list[str] | None = None) -> int:
    """Regenerate ``data/free-vibration/run{1..5}.csv``: ``python -m olident.sim.synthetic [FOLDER]``."""
    import sys

    # here, not at the top: the simulated rig's process imports this module for the line's motion, and
    # the CSV writer's pandas would add half a second to its start-up
    from olident.io.recording import write_csv


    folder = (argv if argv is not None else sys.argv[1:]) or ["data/free-vibration"]
    for i, run in enumerate(sample_runs(), 1):
        cols = {k: run[k] for k in ("t_s", "device_time_s", "acc_z_g")}
        p = write_csv(f"{folder[0]}/run{i}.csv", cols)
        print(f"wrote {p} ({cols['t_s'].size} rows)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
