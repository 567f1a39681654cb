"""How `olident decode` scales with the capture: time, frames per second and peak memory.

Run by hand: ``python benchmarks/decode_scale.py [FRAMES ...]`` (default 250,000, 1,000,000 and
4,000,000 WT901WIFI frames, 13.5, 54 and 216 MB). Each size is decoded in a fresh process (so its
peak resident memory is its own) with ``decode_to_csv``; the script prints the wall time, frames
per second, the peak memory and, between sizes, the time ratio (4 for linear growth at the default
sizes). Then the other framings (BWT901BLE, wired WT901) at 1,000,000 samples each. The baseline,
timed in the same run on the same machine, is the previous writer: the same rows formatted with
Python's ``%`` operator, 250,000 rows.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from olident.protocols import witmotion as wm  # noqa: E402

CHILD = r"""
import json, resource, sys, time
from olident.acquisition.decode import decode_to_csv
t = time.perf_counter()
counts = decode_to_csv(sys.argv[1], sys.argv[3], sys.argv[2], rate_hz=200.0)
dt = time.perf_counter() - t
print(json.dumps({"s": dt, "samples": counts["samples"], "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def write_capture(path: Path, n: int) -> None:
    """n frames 5 ms apart (200 Hz) with a 31.4 rad/s decay on Z, written a block at a time."""
    rng = np.random.default_rng(1)
    with open(path, "wb") as fh:
        for start in range(0, n, 50_000):
            frames = []
            for i in range(start, min(n, start + 50_000)):
                ms = 5 * i
                s, ms = divmod(ms, 1000)
                m, s = divmod(s, 60)
                h, m = divmod(m, 60)
                z = 1.0 + 0.2 * np.exp(-0.9 * i / 200) * np.cos(31.4 * i / 200) + 1e-3 * rng.normal()
                frames.append(wm.encode_wifi_frame("WT5500007991", (26, 12, 14, h % 24, m, s, ms), (0, 0, z),
                                                   (0, 0, 0), (0, 1.5, 0)))
            fh.write(b"".join(frames))


def write_other(path: Path, fmt: str, n: int) -> None:
    """n samples of the BWT901BLE (one 20-byte frame each) or the wired WT901 (time, acc, gyro, angle)."""
    with open(path, "wb") as fh:
        for start in range(0, n, 50_000):
            k = min(n, start + 50_000) - start
            if fmt == "bwt901ble":
                fh.write(wm.encode_ble_frame((0, 0, 1), (0, 0, 0), (-178.8, 2, 31)) * k)
            else:
                fh.write((wm.encode_packet("time", bytes([26, 12, 14, 1, 2, 3, 0, 0]))
                          + wm.encode_packet("acc", (0, 0, 2048, 0)) + wm.encode_packet("gyro", (0, 0, 0, 0))
                          + wm.encode_packet("angle", (0, 0, 0, 0))) * k)


def run(raw: Path, out: Path, fmt: str) -> dict:
    res = json.loads(subprocess.run([sys.executable, "-c", CHILD, str(raw), str(out), fmt], check=True,
                                    capture_output=True, text=True).stdout)
    raw.unlink()
    out.unlink()
    return res


def percent_writer_rate(out: Path, n: int) -> float:
    """Rows per second of the old writer: Python's % on 12 numbers a row."""
    rows = np.random.default_rng(0).normal(size=(n, 12)).tolist()
    line = ",".join(["%.6f"] * 12)
    t = time.perf_counter()
    with open(out, "w") as fh:
        for k in range(0, n, 20_000):
            fh.write("\n".join([line % tuple(r) for r in rows[k:k + 20_000]]) + "\n")
    return n / (time.perf_counter() - t)


def main() -> None:
    quick = "--quick" in sys.argv[1:]          # seconds, for CI: the counts must still add up
    sizes = [int(a) for a in sys.argv[1:] if a != "--quick"] or ([20_000, 40_000] if quick else [250_000, 1_000_000, 4_000_000])
    others = 40_000 if quick else 1_000_000
    print("| frames | MB | s | frames/s | peak MB | time ratio to previous size |")
    print("|---|---|---|---|---|---|")
    prev = None
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            raw, out = Path(d) / f"cap{n}.bin", Path(d) / f"imu{n}.csv"
            write_capture(raw, n)
            mb = raw.stat().st_size / 1e6
            res = run(raw, out, "wt901wifi")
            assert res["samples"] == n, res
            ratio = "" if prev is None else f"{res['s'] / prev[1]:.2f} (size × {n / prev[0]:.0f})"
            print(f"| {n:,} | {mb:.1f} | {res['s']:.2f} | {n / res['s']:,.0f} | {res['peak_MB']:.0f} | {ratio} |")
            prev = (n, res["s"])
        print("\n| format | samples | MB | s | samples/s | peak MB |\n|---|---|---|---|---|---|")
        for fmt in ("bwt901ble", "wt901"):
            raw, out = Path(d) / f"{fmt}.bin", Path(d) / f"{fmt}.csv"
            write_other(raw, fmt, others)
            mb = raw.stat().st_size / 1e6
            res = run(raw, out, fmt)
            assert res["samples"] == others, res
            print(f"| {fmt} | {others:,} | {mb:.0f} | {res['s']:.2f} | {others / res['s']:,.0f} | {res['peak_MB']:.0f} |")
        base = percent_writer_rate(Path(d) / "base.csv", min(sizes[-1], 250_000))
    print(f"\nbaseline: the previous `%` writer alone formats {base:,.0f} rows/s on this machine; "
          f"decode of the last size ran at {prev[0] / prev[1] / base:.2f}× that, parsing included")


if __name__ == "__main__":
    main()
