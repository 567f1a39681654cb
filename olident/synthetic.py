"""A simulator of the paper's free-vibration test (MODEL.md §8), for sample data, tests and benchmarks.

A weight equal to the robot hangs at mid-span, settles, is removed at ``release_s``; the line then
rings down as the SDOF m·ÿ + c·ẏ + k·y = 0 from rest at ``x0_m`` below its new equilibrium. The
angle sensor (Z axis vertical) reads specific force in g: 1 g at rest plus ÿ/g. On top: the shock
of the weight coming off (a short burst at ``transient_hz``), white noise, int16 quantisation of the
±16 g range, sample-time jitter, lost samples, and optionally a weak second mode.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G = 9.80665  # m/s², standard gravity
PAPER = {"mass_kg": 6.6, "k_N_m": 6468.0, "c_Ns_m": 12.54}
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


def free_vibration_imu(*, mass_kg=PAPER["mass_kg"], k_N_m=PAPER["k_N_m"], c_Ns_m=PAPER["c_Ns_m"],
                       fs_hz=200.0, duration_s=6.0, release_s=1.0, x0_m=0.003, noise_g=0.008,
                       jitter_s=2e-4, lost_fraction=0.005, lost_burst=5, quantise=True,
                       transient_g=0.15, transient_hz=38.0, transient_tau_s=0.04,
                       offset_g=1.0, second_mode=None, seed=0) -> dict[str, np.ndarray]:
    """Simulated ``imu.csv`` columns of one free-vibration run.

    Parameters
    ----------
    second_mode : optional (f_hz, zeta, amplitude_g) of a weak extra mode excited at release.

    Returns
    -------
    dict with ``t_s`` (sample times, uneven), ``device_time_s`` (the sensor clock, ms resolution),
    ``acc_z_g``, and ``truth`` (a :class:`Truth`).
    """
    rng = np.random.default_rng(seed)
    truth = Truth(mass_kg, k_N_m, c_Ns_m)
    n = int(round(duration_s * fs_hz))
    t = np.arange(n) / fs_hz + rng.normal(0.0, jitter_s, n)
    t = np.sort(t - t.min())
    tr = t - release_s
    after = tr >= 0
    acc = np.zeros(n)
    _, _, a = sdof_free(tr[after], truth, x0_m)
    acc[after] = a / G
    # before release the line holds still with the weight on it
    shock = transient_g * np.exp(-np.clip(tr, 0, None) / transient_tau_s) * np.sin(2 * np.pi * transient_hz * tr)
    acc[after] += shock[after]
    if second_mode is not None:
        f2, z2, a2 = second_mode
        w2 = 2 * np.pi * f2
        acc[after] += a2 * np.exp(-z2 * w2 * tr[after]) * np.cos(w2 * np.sqrt(1 - z2 ** 2) * tr[after])
    y = offset_g + acc + rng.normal(0.0, noise_g, n)
    if quantise:
        y = np.clip(np.round(y / INT16_G), -32768, 32767) * INT16_G
    keep = np.ones(n, bool)
    keep[rng.random(n) < lost_fraction] = False
    if lost_burst:
        i = int(rng.integers(n // 3, 2 * n // 3))
        keep[i:i + lost_burst] = False
    dev = np.floor(t * 1000.0) / 1000.0
    return {"t_s": t[keep], "device_time_s": dev[keep], "acc_z_g": y[keep], "truth": truth}


def decay(*, fs_hz=200.0, duration_s=5.0, f_hz=5.0, zeta=0.03, amplitude=1.0, snr_db=30.0,
          offset=0.0, phase=0.0, seed=0) -> tuple[np.ndarray, np.ndarray, float]:
    """A bare damped cosine in white noise from t = 0: (t, y, noise_sd). ``f_hz`` is the damped frequency."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * fs_hz))) / fs_hz
    wn = 2 * np.pi * f_hz / np.sqrt(1 - zeta ** 2)
    wd = 2 * np.pi * f_hz
    sd = noise_for_snr(amplitude, snr_db)
    y = offset + amplitude * np.exp(-zeta * wn * t) * np.cos(wd * t + phase) + rng.normal(0, sd, t.size)
    return t, y, sd


def nonlinear_decay(*, fs_hz=200.0, duration_s=8.0, omega_n=31.3, zeta=0.01, quad=0.0, cubic=0.0,
                    x0=1.0, noise_sd=0.0, seed=0) -> tuple[np.ndarray, np.ndarray]:
    """Free decay of ÿ + 2ζωn·ẏ + quad·ẏ|ẏ| + ωn²·y + cubic·y³ = 0 from rest at x0, in white noise.

    Quadratic (aerodynamic-like) damping makes ζ grow with amplitude; a cubic (hardening) spring
    makes ωn grow with it: the nonlinear lines that the amplitude check must catch.
    """
    from scipy.integrate import solve_ivp

    t = np.arange(int(round(duration_s * fs_hz))) / fs_hz

    def rhs(_, s):
        y, v = s
        return (v, -2 * zeta * omega_n * v - quad * v * abs(v) - omega_n ** 2 * y - cubic * y ** 3)

    sol = solve_ivp(rhs, (0.0, t[-1]), (x0, 0.0), t_eval=t, rtol=1e-10, atol=1e-12 * abs(x0), method="DOP853")
    rng = np.random.default_rng(seed)
    return t, sol.y[0] + rng.normal(0.0, noise_sd, t.size)


SAMPLE_RUNS = 5


def sample_runs(n: int = SAMPLE_RUNS) -> list[dict]:
    """The bundled sample decays: the paper's test repeated n times, each release a little different."""
    rng = np.random.default_rng(2025)
    runs = []
    for i in range(n):
        runs.append(free_vibration_imu(x0_m=float(rng.uniform(0.0025, 0.0035)),
                                       release_s=float(rng.uniform(0.8, 1.3)), seed=100 + i))
    return runs


def main(argv: list[str] | None = None) -> int:
    """Regenerate ``data/free-vibration/run{1..5}.csv``: ``python -m olident.synthetic [FOLDER]``."""
    import sys

    from .recording import write_csv

    folder = (argv if argv is not None else sys.argv[1:]) or ["data/free-vibration"]
    for i, run in enumerate(sample_runs(), 1):
        cols = {k: run[k] for k in ("t_s", "device_time_s", "acc_z_g")}
        p = write_csv(f"{folder[0]}/run{i}.csv", cols)
        print(f"wrote {p} ({cols['t_s'].size} rows)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
