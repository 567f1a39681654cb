"""Accuracy of the free-vibration estimators against the Cramér–Rao bound, and their speed.

Run by hand:  python benchmarks/fit_accuracy.py [--runs 200] [--workers 2]   (CI runs `--quick`)
(about 5 minutes on 2 cores; finished cells are cached in benchmarks/.cache/, delete it to rerun)

For each method and a plain scipy.optimize.curve_fit baseline, over SNR 0–40 dB at 100 and
200 Hz, it simulates the paper's free-vibration test (olident.sim.synthetic.free_vibration_imu: m =
6.6 kg, k = 6468 N/m, c = 12.54 N·s/m, IMU with 1 g offset, int16 quantisation, release shock,
jitter, lost samples), fits each record and prints, for ωn and ζ:

  bias/sd     mean error over the spread (target |·| ≤ 0.2 for nls)
  sd/CRLB     spread over the RMS Cramér–Rao bound of each run's own window (target ≤ 1.2, SNR ≥ 10 dB)
  worst       largest |error| in bounds (target ≤ 10 at SNR ≥ 5 dB)
  cover       share of runs whose ±1.96 stderr interval holds the truth (target 90–98 %)
  fail        share of records refused (no estimate)
  ms          median time per fit (identify without the diagnostics)

then the time per fit of a 2,000-sample record (target < 50 ms) beside the baseline in the same run.

With ``--daq`` it runs instead one cell per DAQ condition of olident.sim.synthetic.DAQ_CONDITIONS
(rates 100 Hz–10 kHz, ζ 5e-4–0.3, lines 0.5–50 Hz, no lead to 60 s, step/ramp/tap releases,
hum, drift, 16/24-bit; ``--long`` adds the 10⁶-sample cells), nls with hum and drift handling on
as the CLI runs, the bound evaluated with the true noise sd on each run's own window (and its
drift terms), same columns. ``python benchmarks/fit_accuracy.py --daq --long --runs 100`` takes
about 4 minutes on 2 cores (measured 2026-12-14: 227 s).
"""
from __future__ import annotations

import os

# one BLAS thread per worker: the fits are small, and two pools of threads on two cores fight
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import pickle  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from multiprocessing import Pool  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import curve_fit  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from olident.sim import synthetic  # noqa: E402
from olident.identify import IdentificationError, decay, identify  # noqa: E402

TRUTH = synthetic.Truth(6.6, 6468.0, 12.54)
X0 = 0.003
SNRS = (0.0, 5.0, 10.0, 20.0, 30.0, 40.0)
RATES = (100.0, 200.0)
METHODS = ("nls", "logdec", "hilbert", "ode", "curve_fit")


def plain_model(t, A, alpha, w, phi, d):
    return A * np.exp(-alpha * t) * np.cos(w * t + phi) + d


def baseline(t, y):
    """What a user would write: window from the largest deviation on, p0 from the FFT peak."""
    dev = y - np.median(y)
    i0 = int(np.argmax(np.abs(dev)))
    tw, yw = t[i0:] - t[i0], y[i0:]
    dt = np.median(np.diff(tw))
    spec = np.abs(np.fft.rfft(yw - yw.mean()))
    f = np.fft.rfftfreq(yw.size, dt)
    w0 = 2 * np.pi * f[1 + np.argmax(spec[1:])]
    p0 = (dev[i0], 1.0, w0, 0.0, float(np.median(y)))
    p, cov = curve_fit(plain_model, tw, yw, p0=p0, maxfev=20000)
    alpha, w = p[1], p[2]
    wn = np.hypot(alpha, w)
    g_wn = np.array([alpha / wn, w / wn])
    g_z = np.array([w ** 2 / wn ** 3, -alpha * w / wn ** 3])
    c = cov[1:3, 1:3]
    sigma = float(np.std(yw - plain_model(tw, *p), ddof=5))
    # the bound for the baseline's own window, in olident's parameterisation at its estimate
    th = np.array([p[0] * np.cos(p[3]), -p[0] * np.sin(p[3]), alpha, w, p[4]])
    return wn, alpha / wn, np.sqrt(g_wn @ c @ g_wn), np.sqrt(g_z @ c @ g_z), tw, th, sigma


def one_cell(job):
    method, fs, snr, runs = job
    amp = synthetic.acc_amplitude_g(TRUTH, X0)
    sigma = synthetic.noise_for_snr(amp, snr)
    rows, fails, times = [], 0, []
    for s in range(runs):
        d = synthetic.free_vibration_imu(noise_g=sigma, fs_hz=fs, seed=10_000 * int(fs) + 100 * int(snr) + s,
                                         x0_m=X0)
        t, y = d["t_s"], d["acc_z_g"]
        t0 = time.perf_counter()
        try:
            if method == "curve_fit":
                wn, z, swn, sz, tw, th, _ = baseline(t, y)
                b = decay.crlb(tw, th, sigma)
            else:
                r = identify(t, y, method=method, diagnostics=False)
                wn, z = r.value("omega_n"), r.value("zeta")
                swn, sz = r.params["omega_n"].stderr, r.params["zeta"].stderr
                w = r.window
                sel = (t >= w.start_s) & (t <= w.end_s)
                th = r.theta[[0, 1, 2, 3, -1]]
                b = decay.crlb(t[sel] - w.start_s, th, sigma)
        except IdentificationError:
            fails += 1
            continue
        except Exception:  # noqa: BLE001 - the baseline (and any estimator) failing is a data point
            fails += 1
            continue
        times.append(time.perf_counter() - t0)
        if not (np.isfinite(wn) and np.isfinite(z) and 0 < z < 1):
            fails += 1
            continue
        rows.append((wn, z, swn, sz, b["omega_n"], b["zeta"]))
    return method, fs, snr, runs, np.array(rows), fails, float(np.median(times)) if times else float("nan")


def daq_cell(job):
    name, runs = job
    kw = synthetic.DAQ_CONDITIONS[name]
    rows, fails, times, truth = [], 0, [], None
    for s in range(runs):
        rec = synthetic.daq_record(**kw, seed=1000 + s)
        truth = rec.truth
        t0 = time.perf_counter()
        try:
            r = identify(rec.t, rec.y, diagnostics=False)
        except IdentificationError:
            fails += 1
            continue
        times.append(time.perf_counter() - t0)
        if not r.params["zeta"].determined:
            fails += 1
            continue
        w = r.window
        sel = (rec.t >= w.start_s) & (rec.t <= w.end_s)
        om = r.offset_model
        b = decay.crlb(rec.t[sel] - w.start_s, r.theta, rec.noise_sd, degree=om["degree"], span=om["span_s"])
        rows.append((r.value("omega_n"), r.value("zeta"), r.params["omega_n"].stderr, r.params["zeta"].stderr,
                     b["omega_n"], b["zeta"]))
    return name, runs, np.array(rows), fails, float(np.median(times)) if times else float("nan"), truth


def main_daq(args):
    names = [n for n in synthetic.DAQ_CONDITIONS if args.long or n not in synthetic.DAQ_LONG]
    t_start = time.perf_counter()
    with Pool(args.workers) as pool:
        results = []
        for i, res in enumerate(pool.imap(daq_cell, [(n, args.runs) for n in names]), 1):
            results.append(res)
            print(f"  {i}/{len(names)} cells ({res[0]}) {time.perf_counter() - t_start:.0f} s", file=sys.stderr)
    print(f"# fit accuracy on DAQ records: {args.runs} runs per cell, nls, hum and drift handling on\n")
    print("| condition | ωn bias/sd | ωn sd/CRLB | ωn worst | ωn cover | ζ bias/sd | ζ sd/CRLB | ζ worst | ζ cover "
          "| fail | ms/fit |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, runs, rows, fails, ms, truth in results:
        print(f"| {name} | {table_cells(rows, fails, runs, ms, truth.omega_n, truth.zeta)}")
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s", file=sys.stderr)


def table_cells(rows, fails, runs, ms, omega_n, zeta) -> str:
    """The statistics columns of one cell's table row (after its label columns)."""
    if len(rows) < 3:
        return f"— | — | — | — | — | — | — | — | {fails / runs:.0%} | — |"
    a = stats(rows[:, 0], rows[:, 2], rows[:, 4], omega_n)
    b = stats(rows[:, 1], rows[:, 3], rows[:, 5], zeta)
    return (f"{a['bias/sd']:+.2f} | {a['sd/CRLB']:.2f} | {a['worst']:.1f} | {a['cover']:.0%} | "
            f"{b['bias/sd']:+.2f} | {b['sd/CRLB']:.2f} | {b['worst']:.1f} | {b['cover']:.0%} | "
            f"{fails / runs:.1%} | {1e3 * ms:.1f} |")


def stats(est, se, bound, truth):
    err = est - truth
    sd = est.std(ddof=1)
    rb = np.sqrt(np.mean(bound ** 2))
    return {"bias/sd": err.mean() / sd, "sd/CRLB": sd / rb, "worst": np.max(np.abs(err) / bound),
            "cover": np.mean(np.abs(err) <= 1.96 * se)}


def timing(repeats=30):
    """Time per fit of 2,000 samples (10 s at 200 Hz, window forced to the whole record)."""
    t, y, _ = synthetic.decay(fs_hz=200, duration_s=10.0, f_hz=TRUTH.omega_d / (2 * np.pi), zeta=0.01,
                              snr_db=20, offset=1.0)
    out = {}
    for name, fn in (("olident nls (no diagnostics)", lambda: identify(t, y, end_s=t[-1], diagnostics=False)),
                     ("olident nls (all diagnostics, as the CLI)", lambda: identify(t, y, end_s=t[-1])),
                     ("curve_fit baseline", lambda: baseline(t, y))):
        fn()
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        out[name] = float(np.median(ts))
    return out, t.size


def main_quick(args) -> int:
    """A small, seeded version of the table, its targets asserted (a wider band than the full run's:
    40 runs put the coverage's own standard error near 3.5 %), and the timing from 3 repeats."""
    jobs = [(m, 200.0, snr, 40) for m in ("nls", "curve_fit") for snr in (10.0, 30.0)]
    with Pool(args.workers) as pool:
        results = pool.map(one_cell, jobs)
    bad = []
    print("| method | fs Hz | SNR dB | ωn bias/sd | ωn sd/CRLB | ωn worst | ωn cover | ζ bias/sd | ζ sd/CRLB "
          "| ζ worst | ζ cover | fail | ms/fit |")
    for method, fs, snr, runs, rows, fails, ms in results:
        print(f"| {method} | {fs:.0f} | {snr:.0f} | {table_cells(rows, fails, runs, ms, TRUTH.omega_n, TRUTH.zeta)}")
        if method != "nls":
            continue
        for col, truth in ((0, TRUTH.omega_n), (1, TRUTH.zeta)):
            st = stats(rows[:, col], rows[:, col + 2], rows[:, col + 4], truth) if len(rows) > 2 else None
            if fails or st is None or abs(st["bias/sd"]) > 0.5 or st["sd/CRLB"] > 1.3 or st["cover"] < 0.85:
                bad.append((snr, col, fails, st))
    times, n = timing(repeats=3)
    base = times["curve_fit baseline"]
    for name, sec in times.items():
        print(f"{name}: {1e3 * sec:.1f} ms per fit of {n} samples, {sec / base:.2f}× baseline")
    print("nls targets hold: " + ("True" if not bad else f"False {bad}"))
    return 1 if bad else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=200, help="Monte Carlo runs per cell (default 200)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--daq", action="store_true", help="one cell per DAQ condition instead")
    ap.add_argument("--long", action="store_true", help="with --daq: include the 10⁶-sample cells")
    ap.add_argument("--quick", action="store_true",
                    help="seconds, for CI: nls and the baseline, 200 Hz, 10 and 30 dB, 40 runs, no cache; "
                         "exits 1 unless nls holds its targets (|bias/sd| ≤ 0.5, sd/CRLB ≤ 1.3, cover 85–100 %%)")
    args = ap.parse_args(argv)
    if args.daq:
        return main_daq(args)
    if args.quick:
        return main_quick(args)
    methods = args.methods.split(",")
    jobs = [(m, fs, snr, args.runs) for m in methods for fs in RATES for snr in SNRS]
    t_start = time.perf_counter()
    # Each finished cell is kept in a cache, so an interrupted run resumes where it stopped.
    cache_dir = os.path.join(os.path.dirname(__file__), ".cache")
    os.makedirs(cache_dir, exist_ok=True)

    def cache_file(job):
        return os.path.join(cache_dir, "fit_accuracy-{}-{:.0f}-{:.0f}-{}.pkl".format(*job))

    todo = [j for j in jobs if not os.path.exists(cache_file(j))]
    with Pool(args.workers) as pool:
        for i, res in enumerate(pool.imap_unordered(one_cell, todo), 1):
            with open(cache_file(res[:4]), "wb") as fh:
                pickle.dump(res, fh)
            print(f"  {i}/{len(todo)} cells ({res[0]}, {res[1]:.0f} Hz, {res[2]:.0f} dB) "
                  f"{time.perf_counter() - t_start:.0f} s", file=sys.stderr)
    results = []
    for j in jobs:
        with open(cache_file(j), "rb") as fh:
            results.append(pickle.load(fh))
    print(f"# fit accuracy: {args.runs} runs per cell, truth ωn = {TRUTH.omega_n:.4f} rad/s, "
          f"ζ = {TRUTH.zeta:.5f}\n")
    print("| method | fs Hz | SNR dB | ωn bias/sd | ωn sd/CRLB | ωn worst | ωn cover | ζ bias/sd | ζ sd/CRLB "
          "| ζ worst | ζ cover | fail | ms/fit |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for method, fs, snr, runs, rows, fails, ms in results:
        print(f"| {method} | {fs:.0f} | {snr:.0f} | {table_cells(rows, fails, runs, ms, TRUTH.omega_n, TRUTH.zeta)}")
    times, n = timing()
    base = times["curve_fit baseline"]
    print(f"\n# time per fit of {n} samples (median of 30, this machine, same run)\n")
    print("| fit | ms | ratio to curve_fit |")
    print("|---|---|---|")
    for name, s in times.items():
        print(f"| {name} | {1e3 * s:.1f} | {s / base:.2f} |")
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
