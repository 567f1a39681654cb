"""Dry (Coulomb) friction: the viscous + Coulomb fit against the Cramér–Rao bound, the test's
detection rate and false alarms, and its cost beside the viscous fit.

Run by hand:  python benchmarks/friction.py [--runs 100]   (CI runs `--quick`: 12 runs a cell)

Each cell simulates releases from rest (10 signal units after a 0.5 s lead, the exact piecewise
solution of olident.identify.friction, which tests/test_friction.py checks against an ODE
integration) with white noise, and fits each through the whole pipeline (identify: window, drift,
hum, checks) with model="coulomb". Printed for ζ, ωn and d:

  bias/CRB, sd/CRB   mean and spread of the error in units of the bound at the truth on each
                     run's own window (targets |bias| ≤ 0.3, sd 0.8–1.25 with 100 runs)
  cover              share of ±1.96 stderr intervals holding the truth (target 90–98 %)

and the share of records where the default (viscous) fit names the friction (detected); on the
purely viscous cells that share is the false-alarm rate (the test's nominal 5·10⁻⁴). The time per
fit is the median of identify with model="coulomb" and, in the same run, of the viscous fit with
the friction test off (the baseline) — the ratio is what the test costs.
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from olident.identify import friction  # noqa: E402
from olident.identify.pipeline import identify  # noqa: E402

# kind, unit, f_n [Hz], ζ, d / M0, sample rate [Hz], length [s], SNR [dB]
CELLS = [
    ("displacement", "mm", 2.0, 0.03, 0.02, 200, 6, 30),
    ("displacement", "mm", 2.0, 0.01, 0.03, 200, 8, 30),
    ("displacement", "mm", 10.0, 0.02, 0.005, 2000, 3, 40),
    ("acceleration", "m/s^2", 5.0, 0.03, 0.01, 200, 4, 30),
    ("velocity", "mm/s", 5.0, 0.02, 0.01, 200, 4, 30),
    ("displacement", "mm", 2.0, 0.03, 0.0, 200, 6, 30),       # viscous only: false alarms
    ("acceleration", "m/s^2", 5.0, 0.03, 0.0, 200, 4, 30),
]


def record(seed, kind, fn, zeta, dfrac, fs, T, snr_db, lead=0.5):
    rng = np.random.default_rng(seed)
    wn = 2 * math.pi * fn
    p = np.array([0.0, 10.0, lead, zeta * wn, wn * math.sqrt(1 - zeta ** 2), dfrac * 10.0])
    t = np.arange(0.0, T, 1 / fs)
    y = friction.response(t, p, kind)
    y[t < lead] = 10.0 if kind == "displacement" else 0.0
    sigma = np.max(np.abs(y)) / math.sqrt(2) / 10 ** (snr_db / 20)
    return t, y + rng.normal(0, sigma, t.size), p, sigma


def cell(args, runs):
    kind, unit, fn, zeta, dfrac, fs, T, snr = args
    z = {"zeta": [], "omega_n": [], "d": []}
    cover = {k: 0 for k in z}
    detected, t_coul, t_visc = 0, [], []
    scale = friction.displacement_unit(unit)[1]
    for seed in range(runs):
        t, y, p, sigma = record(seed, kind, fn, zeta, dfrac, fs, T, snr)
        viscous = identify(t, y, unit=unit)
        detected += bool(viscous.friction and viscous.friction.detected)
        t1 = time.perf_counter()
        r = identify(t, y, unit=unit, model="coulomb")
        t2 = time.perf_counter()
        identify(t, y, unit=unit, diagnostics=False)
        t3 = time.perf_counter()
        t_coul.append(t2 - t1)
        t_visc.append(t3 - t2)
        sel = (t >= r.window.start_s) & (t <= r.window.end_s)
        p_w = p.copy()
        p_w[2] -= r.window.start_s
        b = friction.modal(p_w, friction.fisher_covariance(t[sel] - r.window.start_s, p_w, kind, sigma))
        truth = {"zeta": b["zeta"][0], "omega_n": b["omega_n"][0], "d": p[5] * scale}
        sd = {"zeta": b["zeta"][1], "omega_n": b["omega_n"][1], "d": b["d"][1] * scale}
        got = {"zeta": r.params["zeta"], "omega_n": r.params["omega_n"], "d": r.params["friction_d"]}
        for k in z:
            z[k].append((got[k].value - truth[k]) / sd[k])
            cover[k] += abs(got[k].value - truth[k]) < 1.96 * got[k].stderr
    out = {"detected": detected / runs, "ms": 1e3 * float(np.median(t_coul)),
           "ms_viscous": 1e3 * float(np.median(t_visc))}
    for k, v in z.items():
        v = np.array(v)
        out[k] = (float(v.mean()), float(v.std(ddof=1)), cover[k] / runs)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="12 runs a cell, looser targets (CI)")
    a = ap.parse_args()
    runs = 12 if a.quick else a.runs
    ok = True
    print(f"{runs} runs a cell; errors in units of the Cramér–Rao bound at the truth")
    print(f"{'cell':<44}{'ζ bias/sd/cover':>22}{'ωn bias/sd/cover':>22}{'d bias/sd/cover':>22}"
          f"{'detected':>10}{'ms':>7}{'× viscous':>10}")
    for args in CELLS:
        kind, _, fn, zeta, dfrac, fs, _, snr = args
        o = cell(args, runs)
        name = f"{kind[:5]} {fn:g} Hz ζ {zeta:g} d/M0 {dfrac:g} {fs} Hz {snr} dB"
        row = f"{name:<44}"
        for k in ("zeta", "omega_n", "d"):
            m, s, c = o[k]
            row += f"{f'{m:+.2f} {s:.2f} {c:.0%}':>22}"
        print(row + f"{o['detected']:>10.0%}{o['ms']:>7.0f}{o['ms'] / o['ms_viscous']:>10.1f}", flush=True)
        # quick: 42 checks of 12 runs each; at a family-wise 1 % (Bonferroni, 2.4e-4 a check) a
        # right fit keeps the mean within ±1.06 and the sd within 0.33–1.83 (χ² with 11 dof)
        lim_m, lim_s = (1.06, (0.33, 1.83)) if a.quick else (0.3, (0.8, 1.25))
        for k in ("zeta", "omega_n", "d"):
            m, s, c = o[k]
            ok &= abs(m) <= lim_m and lim_s[0] <= s <= lim_s[1]
        ok &= (o["detected"] == 1.0) if dfrac > 0 else (o["detected"] <= (0.1 if a.quick else 0.02))
    print(f"friction targets hold: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
