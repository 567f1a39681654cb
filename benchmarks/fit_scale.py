"""How `olident fit` grows with the record: wall time and peak memory from 10³ to 10⁶ samples.

Run by hand (not by CI):  python benchmarks/fit_scale.py [--sizes 1e3,1e4,1e5,3e5,1e6] [--repeat 3]
(about 2 minutes on 2 cores).

Each size runs in a fresh Python process (so its peak resident memory is its own) on a DAQ-like
record from olident.sim.synthetic.daq_record: a 5 Hz line, ζ = 0.01, a 1 s quiet lead, step release,
40 dB, sampled at 5 kHz (10 s at N/10 Hz for the records shorter than 50,000 samples). It
prints, per size, the whole `olident fit FILE --json` process (best of 3), the CLI fit timed inside a process
(all checks on, reading included),
the stages on their own (reading the CSV, release and window, the fit without checks, the checks,
the full-record periodogram), the whole process's wall time (interpreter start and imports, about
1 s, included), and scipy.optimize.curve_fit on the same samples from an FFT start
as the baseline, then the growth exponent b of time ∝ N^b fitted over N ≥ 10⁴ (1 is linear; an
N log N stage shows about 1.05–1.1 over this range).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))


def record(n: int):
    from olident.sim import synthetic
    fs = 5000.0 if n >= 50_000 else n / 10.0
    return synthetic.daq_record(fs_hz=fs, duration_s=n / fs, f_hz=5.0, zeta=0.01, lead_s=1.0,
                                snr_db=40.0, seed=n % 9973)


def _best(f, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def child(n: int, folder: str, repeat: int, what: str) -> dict:
    """One size in this process: the CLI fit (what = cli) or the stages (what = stages)."""
    path = os.path.join(folder, f"rec{n}.csv")
    out: dict = {"n": n}
    if what == "cli":
        import contextlib
        import io

        from olident.cli import main

        buf = io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(buf):
            code = main(["fit", path, "--json"])
        out["cli_s"] = time.perf_counter() - t0
        out["exit"] = code
        out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        doc = json.loads(buf.getvalue())
        out["zeta"] = (doc.get("params") or {}).get("zeta", {}).get("value")
        return out
    from scipy.optimize import curve_fit

    from olident.identify import identify, spectral, window
    from olident.io.recording import read_signal

    out["read_s"], sig = _best(lambda: read_signal(path), repeat)
    t, y = sig.t, sig.y
    out["window_s"], _ = _best(lambda: window.find_onset(t, y), repeat)
    identify(t, y)     # warm: the first call pays lazy imports and caches, not the fit
    from olident.identify.fit import one_blas_thread

    def bare():
        with one_blas_thread():
            return identify(t, y, diagnostics=False, hum=False, drift=False)
    out["fit_s"], _ = _best(bare, repeat)
    import olident
    # what a user calls: olident.fit on the arrays, every check on (one BLAS thread, as it always runs)
    out["all_checks_s"], res = _best(lambda: olident.fit((t, y)), repeat)
    out["checks_s"] = out["all_checks_s"] - out["fit_s"]
    out["periodogram_s"], _ = _best(lambda: spectral.periodogram(t, y), repeat)

    def baseline():
        i0 = int(np.searchsorted(t, res.window.start_s))
        tw, yw = t[i0:] - t[i0], y[i0:]
        spec = np.abs(np.fft.rfft(yw - yw.mean()))
        f = np.fft.rfftfreq(yw.size, float(np.median(np.diff(tw))))
        w0 = 2 * np.pi * f[1 + np.argmax(spec[1:])]
        model = lambda x, A, a, w, p, d: A * np.exp(-a * x) * np.cos(w * x + p) + d  # noqa: E731
        return curve_fit(model, tw, yw, p0=[np.ptp(yw) / 2, 0.05 * w0, w0, 0.0, yw.mean()])

    out["curve_fit_s"], _ = _best(baseline, repeat)
    return out


def exponent(ns, ts):
    ns, ts = np.asarray(ns, float), np.asarray(ts, float)
    sel = ns >= 1e4
    if sel.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns[sel]), np.log(ts[sel]), 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e3,1e4,1e5,3e5,1e6")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--child", nargs=3, metavar=("N", "FOLDER", "WHAT"), help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="two small sizes, once each: seconds, for CI")
    a = ap.parse_args()
    if a.quick:
        a.sizes, a.repeat = "1e3,2e4", 1
    if a.child:
        print(json.dumps(child(int(a.child[0]), a.child[1], a.repeat, a.child[2])))
        return 0
    from olident.io.recording import write_csv

    sizes = [int(float(s)) for s in a.sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for n in sizes:
            rec = record(n)
            write_csv(os.path.join(folder, f"rec{n}.csv"), {"t_s": rec.t, "y_mm": rec.y}, float_format="%.9g")
            row = {}
            # the whole process, as a user runs it (interpreter, imports, reading, fit, JSON): best of 3
            walls = []
            for _ in range(3):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "olident", "fit", os.path.join(folder, f"rec{n}.csv"), "--json"],
                               capture_output=True, check=True, cwd=os.path.join(HERE, ".."))
                walls.append(time.perf_counter() - t0)
            row["process_s"] = min(walls)
            for what in ("cli", "stages"):
                p = subprocess.run([sys.executable, __file__, "--child", str(n), folder, what,
                                    "--repeat", str(a.repeat)], capture_output=True, text=True, check=True)
                row.update(json.loads(p.stdout.strip().splitlines()[-1]))
            rows.append(row)
            print(f"N = {n:>9,}: CLI {row['cli_s']:.3f} s, {row['peak_rss_mb']:.0f} MB peak; read {row['read_s']:.3f}, "
                  f"window {row['window_s']:.3f}, fit {row['fit_s']:.3f}, checks {row['checks_s']:.3f}, "
                  f"periodogram {row['periodogram_s']:.4f}; curve_fit {row['curve_fit_s']:.3f} s", flush=True)
    cols = ["cli_s", "read_s", "window_s", "fit_s", "checks_s", "periodogram_s", "curve_fit_s"]
    print("\n| N | process wall (s) | CLI fit (s) | peak RSS (MB) | read | window | fit | checks | fit with all checks "
          "| curve_fit | all checks / curve_fit | process / curve_fit |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']:,} | {r['process_s']:.2f} | {r['cli_s']:.3f} | {r['peak_rss_mb']:.0f} | {r['read_s']:.3f} | "
              f"{r['window_s']:.3f} | {r['fit_s']:.3f} | {max(r['checks_s'], 0):.3f} | {r['all_checks_s']:.4f} | "
              f"{r['curve_fit_s']:.4f} | {r['all_checks_s'] / r['curve_fit_s']:.1f} | "
              f"{r['process_s'] / r['curve_fit_s']:.1f} |")
    ns = [r["n"] for r in rows]
    print("\ngrowth exponent b (time ∝ N^b, N ≥ 10⁴): " + ", ".join(
        f"{c[:-2]} {exponent(ns, [max(r[c], 1e-6) for r in rows]):.2f}" for c in cols))
    rss = [r["peak_rss_mb"] for r in rows]
    print(f"peak memory: {rss[0]:.0f} MB at N = {ns[0]:,} → {rss[-1]:.0f} MB at N = {ns[-1]:,} "
          f"(≈ {(rss[-1] - rss[0]) / max(ns[-1] - ns[0], 1) * 1e6:.0f} MB per 10⁶ samples above the interpreter)")
    # the check behind the figures: every fit ran and found the simulated ζ = 0.01 (to 5 %)
    bad = [r["n"] for r in rows if r["exit"] != 0 or not (r["zeta"] and abs(r["zeta"] - 0.01) < 5e-4)]
    if bad:
        print(f"fit_scale: the fit failed or missed ζ = 0.01 at N = {bad}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
