"""How reading a decay CSV scales with its length: olident's reader against plain pandas and numpy.

Run by hand (not by CI):  python benchmarks/read_scale.py [--sizes 1e4,3e4,1e5,3e5,1e6] [--repeat 3]
(about half a minute; the CSVs go to a temporary folder that is removed at the end)

For each size N it writes an imu.csv-like file (t_s, device_time_s, acc_z_g, 1 kHz, "%.6f") and
reads it, each reader in a fresh Python process so that memory figures do not leak between them:

  olident     olident.io.recording.read_signal(path): sniff, choose columns, parse, validate
  pandas      pd.read_csv(path) with its defaults (all columns, type inference) — the baseline
  loadtxt     numpy.loadtxt(path, delimiter=",", skiprows=1, usecols=(0, 2))

and prints the best wall time of --repeat reads, the largest growth of the process's peak RSS during
a read over its RSS just before it (on Linux the high-water mark is reset through
/proc/self/clear_refs before each read; elsewhere resource.getrusage's lifetime peak, a lower
bound), so the readers' C allocations count too; and per reader the growth exponent: the slope of
log time against log N over the sizes ≥ 10⁵ (1 is linear).
Target: olident reads 10⁶ rows in well under a second, at a peak of O(N) bytes.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
READERS = ("olident", "pandas", "loadtxt")

CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {root!r})
import numpy as np, pandas as pd
from olident.io.recording import read_signal
path, reader, repeat = {path!r}, {reader!r}, {repeat}

def read():
    if reader == "olident":
        s = read_signal(path)
        return s.t.size
    if reader == "pandas":
        return len(pd.read_csv(path))
    return np.loadtxt(path, delimiter=",", skiprows=1, usecols=(0, 2)).shape[0]

def status(key):   # kB
    with open("/proc/self/status") as f:
        return next(int(ln.split()[1]) for ln in f if ln.startswith(key))

def peak_growth(call):
    # Linux: reset the high-water mark to the current RSS, so the peak is the read's own
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        base = status("VmRSS:")
        out = call()
        return out, (status("VmHWM:") - base) * 1024
    except OSError:   # elsewhere: growth of the lifetime peak, a lower bound
        scale = 1 if sys.platform == "darwin" else 1024
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        out = call()
        return out, (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) * scale

times, peaks = [], []
for _ in range(repeat):
    t0 = time.perf_counter()
    n, peak = peak_growth(read)
    times.append(time.perf_counter() - t0)
    peaks.append(peak)
print(json.dumps({{"rows": n, "s": min(times), "rss_bytes": max(peaks)}}))
"""


def write_file(path: Path, n: int, rng: np.random.Generator) -> None:
    t = np.arange(n) / 1000.0
    y = 1 + 0.2 * np.exp(-0.9 * t) * np.cos(31.3 * t) + rng.normal(0, 0.002, n)
    data = np.column_stack([t, t + 36000.0, y])
    np.savetxt(path, data, fmt="%.6f", delimiter=",", header="t_s,device_time_s,acc_z_g", comments="")


def measure(path: Path, reader: str, repeat: int) -> dict:
    code = CHILD.format(root=str(ROOT), path=str(path), reader=reader, repeat=repeat)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1e4,3e4,1e5,3e5,1e6", help="row counts, comma separated")
    ap.add_argument("--repeat", type=int, default=3, help="reads per reader and size; the best time counts")
    ap.add_argument("--quick", action="store_true", help="two small sizes, once: seconds, for CI")
    a = ap.parse_args()
    if a.quick:
        a.sizes, a.repeat = "1e4,3e4", 1
    sizes = [int(float(s)) for s in a.sizes.split(",")]
    rng = np.random.default_rng(9)
    results: dict[str, list[dict]] = {r: [] for r in READERS}
    with tempfile.TemporaryDirectory(prefix="olident-read-") as tmp:
        print(f"{'rows':>9} {'MB':>7}  " + "  ".join(f"{r + ' s':>11} {r + ' MB':>11}" for r in READERS))
        for n in sizes:
            path = Path(tmp) / f"decay-{n}.csv"
            write_file(path, n, rng)
            row = f"{n:>9} {path.stat().st_size / 1e6:>7.1f}  "
            for r in READERS:
                m = measure(path, r, a.repeat)
                assert m["rows"] == n, (r, m, n)
                results[r].append(m)
                row += f"  {m['s']:>11.3f} {m['rss_bytes'] / 1e6:>11.1f}"
            print(row, flush=True)
            path.unlink()
    big = [i for i, n in enumerate(sizes) if n >= 100_000]
    big = big if len(big) >= 2 else list(range(len(sizes)))
    print("\ngrowth exponent (slope of log time vs log N over N ≥ 1e5; 1 = linear), "
          "and peak-RSS bytes per row at the largest N:")
    for r in READERS:
        x = np.log([sizes[i] for i in big])
        yt = np.log([results[r][i]["s"] for i in big])
        slope = np.polyfit(x, yt, 1)[0]
        per_row = results[r][-1]["rss_bytes"] / sizes[-1]
        print(f"  {r:<8} exponent {slope:.2f}   {per_row:.0f} B/row   {results[r][-1]['s']:.3f} s at N = {sizes[-1]:,}")


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    main()
