"""Short, strongly damped releases: found, fitted, and error bars that hold; overdamped ones refused.

Run by hand:  python benchmarks/few_cycles.py [--runs 180]   (CI runs `--quick`: 40 and 20)

Each record is drawn by olident.sim.synthetic.short_release (a teaching lab's mass on a spring:
ζ 0.1–0.6, f_n 1–8 Hz, 100 or 200 Hz, a flat lead of 0–5 s, a flat tail of 1–10 s, 20–40 dB)
and fitted by the whole pipeline with its automatic window. Printed: the share fitted, the share
with ωn within 3 stderr, the coverage of ±1.96 stderr for ωn and ζ (target 90–98 %), by ζ band;
then the overdamped releases (ζ 1–3, and bare steps) taken for an oscillation (target 0).

Baseline, in the same run: scipy.optimize.curve_fit of the same damped cosine on the same
records given the true release (an oracle window a user could not have), its coverage and time
against olident's whole automatic fit.
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import curve_fit  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from olident.errors import IdentificationError  # noqa: E402
from olident.identify.pipeline import identify  # noqa: E402
from olident.sim import synthetic  # noqa: E402

SEED0 = 1000        # a block of seeds apart from the tests' (300…, 400…)


def _oracle(t, y, truth):
    """curve_fit of d + e^(−ατ)(a cos ωd τ + b sin ωd τ) from the true release, started at the truth."""
    sel = t >= truth["release_s"]
    tau = t[sel] - truth["release_s"]
    wn, z = truth["omega_n"], truth["zeta"]
    f = lambda tt, d, a, b, al, wd: d + np.exp(-al * tt) * (a * np.cos(wd * tt) + b * np.sin(wd * tt))
    p, cov = curve_fit(f, tau, y[sel], p0=[0.0, 10.0, 10 * z / np.sqrt(1 - z * z), z * wn, wn * np.sqrt(1 - z * z)])
    al, wd = p[3], p[4]
    w = np.hypot(al, wd)
    g = np.array([al / w, wd / w])          # ∂ωn/∂(α, ωd)
    return w, float(np.sqrt(g @ cov[3:5, 3:5] @ g))


def underdamped(runs):
    rows, t_ol, t_cf, cf_cover = [], [], [], []
    for seed in range(SEED0, SEED0 + runs):
        t, y, truth = synthetic.short_release(seed)
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                r = identify(t, y, unit="mm")
        except IdentificationError:
            rows.append((truth["zeta"], None, None))
            continue
        t_ol.append(time.perf_counter() - t0)
        w, z = r.params["omega_n"], r.params["zeta"]
        rows.append((truth["zeta"], (w.value - truth["omega_n"]) / w.stderr, (z.value - truth["zeta"]) / z.stderr))
        t0 = time.perf_counter()
        try:
            wv, ws = _oracle(t, y, truth)
            cf_cover.append(abs(wv - truth["omega_n"]) < 1.96 * ws)
        except (RuntimeError, ValueError):
            cf_cover.append(False)
        t_cf.append(time.perf_counter() - t0)
    return rows, t_ol, t_cf, cf_cover


def overdamped(runs):
    invented = 0
    for seed in range(SEED0, SEED0 + runs):
        t, y, truth = synthetic.short_release(seed, zeta_range=(1.0, 3.0))
        if seed % 3 == 0:     # a bare step
            y = np.where(t < truth["release_s"], 10.0, 0.0) + np.random.default_rng(seed).normal(0, truth["noise_sd"], t.size)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                identify(t, y, unit="mm")
            invented += 1
        except IdentificationError:
            pass
    return invented


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=180)
    ap.add_argument("--quick", action="store_true", help="40 underdamped and 20 overdamped records (CI)")
    a = ap.parse_args()
    n_u, n_o = (40, 20) if a.quick else (a.runs, a.runs // 2)
    rows, t_ol, t_cf, cf_cover = underdamped(n_u)
    print(f"{n_u} short releases, ζ 0.1–0.6 (seeds {SEED0}…)")
    print(f"{'ζ band':<12}{'records':>8}{'fitted':>8}{'ωn in 3 se':>12}{'cover ωn':>10}{'cover ζ':>9}")
    ok = True
    for lo, hi in ((0.1, 0.3), (0.3, 0.45), (0.45, 0.6), (0.1, 0.6)):
        band = [r for r in rows if lo <= r[0] < hi or (hi == 0.6 and r[0] == 0.6)]
        fitted = [r for r in band if r[1] is not None]
        zw = np.abs([r[1] for r in fitted])
        zz = np.abs([r[2] for r in fitted])
        name = "all" if (lo, hi) == (0.1, 0.6) else f"{lo:g}–{hi:g}"
        print(f"{name:<12}{len(band):>8}{len(fitted) / max(len(band), 1):>8.0%}{np.mean(zw < 3):>12.0%}"
              f"{np.mean(zw < 1.96):>10.0%}{np.mean(zz < 1.96):>9.0%}")
    fitted = [r for r in rows if r[1] is not None]
    zw = np.abs([r[1] for r in fitted])
    zz = np.abs([r[2] for r in fitted])
    # quick (40): ≥ 37 fitted, ≥ 95 % in 3 se, coverage ≥ 80 % (90 % true gives less with p ≈ 5 %)
    lim_fit, lim_cov = (0.92, 0.80) if a.quick else (0.95, 0.90)
    ok &= len(fitted) / n_u >= lim_fit and np.mean(zw < 3) >= 0.95
    ok &= np.mean(zw < 1.96) >= lim_cov and np.mean(zz < 1.96) >= lim_cov
    print(f"olident's automatic fit: median {1e3 * np.median(t_ol):.0f} ms a record")
    print(f"baseline curve_fit with the true release: coverage ωn {np.mean(cf_cover):.0%}, "
          f"median {1e3 * np.median(t_cf):.1f} ms; × baseline {np.median(t_ol) / np.median(t_cf):.0f}")
    inv = overdamped(n_o)
    print(f"overdamped releases (ζ 1–3) and steps taken for an oscillation: {inv} of {n_o}")
    ok &= inv == 0
    print(f"few-cycle targets hold: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
