"""`olident fit` in batch: 1,000 records of 2,000 samples with --jobs 1 and 2, all checks on.

Run by hand (not by CI):  python benchmarks/fit_batch.py [--records 1000] [--samples 2000] [--log-hours 24]
(about two minutes on 2 cores).

The records are CSVs of free decays from olident.sim.synthetic.decay (200 Hz, 10 s, fn from 3 to 8 Hz,
ζ from 0.005 to 0.05, 30 dB), written once to a temporary folder. Each run is the full command line
(`olident fit FOLDER --mass 6.6 --jobs N --table t.csv`) in a fresh process: interpreter start,
imports, reading, every check, the table. It prints the wall time and records per second for each
--jobs, the speed-up of 2 jobs over 1, and checks that the two tables are identical. The baseline,
timed in the same run, is one process fitting the records in a loop with BLAS left at its default
thread count (what olident did before it asked for one BLAS thread per fit), on the first 100
records.

Then a monitoring log: --log-hours at 200 Hz (24 h: 17.3 M samples, a 2 Hz line, ζ = 0.01, one
pluck every 10 minutes, every fifth one 10 s after the one before, and an hour's gap), written as a
CSV and run through `olident fit LOG --events --mass 6.6 --jobs 2` in a fresh process: wall time,
peak resident memory (target ≤ 500 MB), events found against events plucked.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from olident.io.recording import write_csv  # noqa: E402
from olident.sim.synthetic import decay  # noqa: E402

BASELINE = r"""
import glob, sys, time
import olident.identify.fit as f
from contextlib import nullcontext
f.one_blas_thread = nullcontext          # BLAS threads as numpy starts them
paths = sorted(glob.glob(sys.argv[1] + "/*.csv"))[:100]
t = time.perf_counter()
for p in paths:
    f.fit(p, mass_kg=6.6)
print(len(paths) / (time.perf_counter() - t))
"""

# The yardstick: a plain loop of scipy's curve_fit over the same records in one process
# (pandas reads each file; the window starts at the largest deviation from the median, the start is
# the FFT peak), no checks, no table. Divided by the cores, it is what a bare script would cost.
CURVE_FIT_LOOP = r"""
import glob, sys, time
import numpy as np, pandas as pd
from scipy.optimize import curve_fit
model = lambda x, A, a, w, p, d: A * np.exp(-a * x) * np.cos(w * x + p) + d
paths = sorted(glob.glob(sys.argv[1] + "/*.csv"))
t0 = time.perf_counter()
for path in paths:
    f = pd.read_csv(path)
    t, y = f.iloc[:, 0].to_numpy(), f.iloc[:, 1].to_numpy()
    i0 = int(np.argmax(np.abs(y - np.median(y))))
    tw, yw = t[i0:] - t[i0], y[i0:]
    spec = np.abs(np.fft.rfft(yw - yw.mean()))
    w0 = 2 * np.pi * np.fft.rfftfreq(yw.size, float(np.median(np.diff(tw))))[1 + np.argmax(spec[1:])]
    try:
        curve_fit(model, tw, yw, p0=[np.ptp(yw) / 2, 0.05 * w0, w0, 0.0, yw.mean()])
    except RuntimeError:
        pass
print(time.perf_counter() - t0)
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=1000)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--log-hours", type=float, default=24.0)
    ap.add_argument("--quick", action="store_true",
                    help="40 records and a 2 h log: seconds, for CI (the checks must hold; the figures mean little)")
    a = ap.parse_args()
    if a.quick:
        a.records, a.log_hours = 40, 2.0
    ok = True
    rng = np.random.default_rng(7)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        recs = d / "records"
        recs.mkdir()
        for i in range(a.records):
            t, y, _ = decay(fs_hz=200.0, duration_s=a.samples / 200.0, f_hz=rng.uniform(3, 8),
                            zeta=rng.uniform(0.005, 0.05), snr_db=30.0, offset=1.0, seed=i)
            write_csv(recs / f"r{i:05d}.csv", {"t_s": t, "acc_z_g": y})
        print(f"{a.records} records of {a.samples} samples\n")
        print("| --jobs | wall s | records/s |\n|---|---|---|")
        walls = {}
        for jobs in (1, 2):
            out = d / f"t{jobs}.csv"
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "olident", "fit", str(recs), "--mass", "6.6", "--jobs", str(jobs),
                                "--table", str(out)], capture_output=True, text=True, cwd=HERE.parent)
            walls[jobs] = time.perf_counter() - t0
            if r.returncode not in (0, 1):
                sys.exit(r.stderr[-2000:])
            print(f"| {jobs} | {walls[jobs]:.1f} | {a.records / walls[jobs]:.1f} |")
        same = (d / "t1.csv").read_text() == (d / "t2.csv").read_text()
        ok &= same
        print(f"\nspeed-up of 2 jobs: {walls[1] / walls[2]:.2f}×; tables identical: {same}")
        base = float(subprocess.run([sys.executable, "-c", BASELINE, str(recs)], capture_output=True, text=True,
                                    cwd=HERE.parent, check=True).stdout)
        one = a.records / walls[1]
        print(f"baseline (default BLAS threads, one process, 100 records): {base:.1f} records/s; "
              f"--jobs 1 runs at {one / base:.2f}× that, --jobs 2 at {a.records / walls[2] / base:.2f}×")
        loop = float(subprocess.run([sys.executable, "-c", CURVE_FIT_LOOP, str(recs)], capture_output=True,
                                    text=True, check=True).stdout)
        cores = len(os.sched_getaffinity(0))
        print(f"\n| records | olident fit --jobs 2 (s) | curve_fit loop (s) | loop / {cores} cores (s) | ratio |")
        print("|---|---|---|---|---|")
        print(f"| {a.records} | {walls[2]:.1f} | {loop:.1f} | {loop / cores:.1f} | {walls[2] / (loop / cores):.1f} |")
        os.sync()
        if a.log_hours > 0:
            ok &= events_log(d, a.log_hours)
    if not ok:
        print("fit_batch: a check failed (tables differ, or events found ≠ events plucked)", file=sys.stderr)
    return 0 if ok else 1


CHILD = r"""
import json, sys, threading, time
from pathlib import Path
from olident.cli import main

def hwm(pid="self"):   # VmHWM, not ru_maxrss: Linux keeps ru_maxrss across exec (the parent's peak)
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return 0.0

workers, done = {}, threading.Event()
def watch():   # the workers' peak, read while they live
    import os
    me = os.getpid()
    while not done.is_set():
        for p in Path("/proc").iterdir():
            if p.name.isdigit():
                try:
                    ppid = int((p / "stat").read_text().split(") ")[1].split()[1])
                    if ppid == me:
                        workers[p.name] = max(workers.get(p.name, 0.0), hwm(p.name))
                except (OSError, ValueError, IndexError):
                    pass
        time.sleep(0.2)
threading.Thread(target=watch, daemon=True).start()
t = time.perf_counter()
code = main(["fit", sys.argv[1], "--events", "--mass", "6.6", "--jobs", "2", "--table", sys.argv[2]])
wall = time.perf_counter() - t
done.set()
print(json.dumps({"code": code, "s": wall, "peak_MB": hwm(), "workers_peak_MB": max(workers.values(), default=0.0),
                  "workers": len(workers)}))
"""


def events_log(d: Path, hours: float) -> bool:
    """The log through --events; True when every pluck is found and no event is invented."""
    import json

    import pyarrow as pa
    import pyarrow.csv as pc
    fs, f, zeta = 200.0, 2.0, 0.01
    wn = 2 * np.pi * f / np.sqrt(1 - zeta ** 2)
    rng = np.random.default_rng(5)
    t = np.arange(0, hours * 3600, 1 / fs)
    y = 1.0 + 1e-7 * t + rng.normal(0, 0.002, t.size)
    starts = list(np.arange(120.0, hours * 3600 - 300, 600.0))
    starts = [s + (10.0 - 600.0) if i % 5 == 4 else s for i, s in enumerate(starts)]   # chained plucks
    for s0 in starts:
        i0 = int(s0 * fs)
        n = int(120 * fs)
        tau = t[i0:i0 + n] - s0
        y[i0:i0 + n] += rng.uniform(0.1, 0.4) * np.exp(-zeta * wn * tau) * np.cos(2 * np.pi * f * tau)
    gap = (t > hours * 1800) & (t < hours * 1800 + 3600)   # the sensor off for an hour mid-log
    t, y = t[~gap], y[~gap]
    kept = [s0 for s0 in starts if not (hours * 1800 - 120 < s0 < hours * 1800 + 3600)]
    plucked = len(kept)
    log = d / "log.csv"
    pc.write_csv(pa.table({"t_s": t, "acc_z_g": y}), log)
    mb = log.stat().st_size / 1e6
    del t, y
    res = json.loads(subprocess.run([sys.executable, "-c", CHILD, str(log), str(d / "events.csv")], capture_output=True,
                                    text=True, cwd=HERE.parent, check=True).stdout.strip().splitlines()[-1])
    import pandas as pd
    found = pd.read_csv(d / "events.csv")
    got = found["start_s"].to_numpy()
    missed = [s0 for s0 in kept if not np.any((got >= s0) & (got <= s0 + 3.0))]
    print("\n| log | samples | MB | events plucked | events found (truncated) | wall s | peak MB | each worker's peak MB |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| {hours:g} h at 200 Hz | {int(hours * 3600 * 200):,} | {mb:.0f} | {plucked} | {len(found)} "
          f"({int((found['ended'] != 'noise').sum())}) | {res['s']:.1f} | {res['peak_MB']:.0f} | "
          f"{res['workers_peak_MB']:.0f} |")
    print(f"plucks without an event starting within 3 s after them: {[round(m, 1) for m in missed]}")
    return res["code"] in (0, 1) and not missed and len(found) == plucked


if __name__ == "__main__":
    raise SystemExit(main())
