"""`olident fit` in batch: 1,000 records of 2,000 samples with --jobs 1 and 2, all checks on.

Run by hand (not by CI):  python benchmarks/fit_batch.py [--records 1000] [--samples 2000]
(about a minute on 2 cores).

The records are CSVs of free decays from olident.synthetic.decay (200 Hz, 10 s, fn from 3 to 8 Hz,
ζ from 0.005 to 0.05, 30 dB), written once to a temporary folder. Each run is the full command line
(`olident fit FOLDER --mass 6.6 --jobs N --table t.csv`) in a fresh process: interpreter start,
imports, reading, every check, the table. It prints the wall time and records per second for each
--jobs, the speed-up of 2 jobs over 1, and checks that the two tables are identical. The baseline,
timed in the same run, is one process fitting the records in a loop with BLAS left at its default
thread count (what olident did before it asked for one BLAS thread per fit), on the first 100
records.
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

from olident.recording import write_csv  # noqa: E402
from olident.synthetic import decay  # noqa: E402

BASELINE = r"""
import glob, sys, time
import olident.fitting as f
from contextlib import nullcontext
f.one_blas_thread = nullcontext          # BLAS threads as numpy starts them
paths = sorted(glob.glob(sys.argv[1] + "/*.csv"))[:100]
t = time.perf_counter()
for p in paths:
    f.fit(p, mass_kg=6.6)
print(len(paths) / (time.perf_counter() - t))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=1000)
    ap.add_argument("--samples", type=int, default=2000)
    a = ap.parse_args()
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
        print(f"\nspeed-up of 2 jobs: {walls[1] / walls[2]:.2f}×; tables identical: {same}")
        base = float(subprocess.run([sys.executable, "-c", BASELINE, str(recs)], capture_output=True, text=True,
                                    cwd=HERE.parent, check=True).stdout)
        one = a.records / walls[1]
        print(f"baseline (default BLAS threads, one process, 100 records): {base:.1f} records/s; "
              f"--jobs 1 runs at {one / base:.2f}× that, --jobs 2 at {a.records / walls[2] / base:.2f}×")
        os.sync()


if __name__ == "__main__":
    main()
