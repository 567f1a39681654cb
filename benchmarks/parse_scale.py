"""How the WitMotion parsers scale with their input, on adversarial byte patterns.

Run by hand: ``python benchmarks/parse_scale.py``. For each parser and pattern (repeated headers,
all 0x55, random bytes, real frames) it feeds N and 8·N bytes in 4 kB reads and prints the time
per byte and the ratio of the two times (8 for linear growth; the old WT901WIFI parser rescanned
its buffer per header and grew quadratically, 1.35 s for 64 kB of ``WT55``). The baseline is one
``bytes.count`` pass over the same bytes, timed in the same run.
"""
from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from olident.protocols import witmotion as wm  # noqa: E402

N = 64_000


def feed_all(fmt: str, data: bytes) -> float:
    p = wm.PARSERS[fmt]()
    t = time.perf_counter()
    for i in range(0, len(data), 4096):
        p.feed(data[i:i + 4096])
    return time.perf_counter() - t


def main() -> None:
    frame = wm.encode_wifi_frame("WT5500000001", (26, 1, 1, 12, 0, 0, 0), (0, 0, 1), (0, 0, 0), (0, 0, 0))
    ble = wm.encode_ble_frame((0, 0, 1), (0, 0, 0), (0, 0, 0))
    cases = [("wt901wifi", "WT55 repeated", b"WT55"), ("wt901wifi", "all 0x55", b"\x55"),
             ("wt901wifi", "real frames", frame), ("bwt901ble", "55 61 repeated", b"\x55\x61"),
             ("bwt901ble", "real frames", ble), ("wt901", "55 51 repeated", b"\x55\x51"),
             ("wt901", "random", os.urandom(4096))]
    print("| parser | input | µs/byte at 64 kB | µs/byte at 512 kB | time ratio (8 = linear) | baseline µs/byte |")
    print("|---|---|---|---|---|---|")
    for fmt, name, pat in cases:
        small = (pat * (N // len(pat) + 1))[:N]
        big = small * 8
        t1, t8 = feed_all(fmt, small), feed_all(fmt, big)
        t = time.perf_counter()
        big.count(b"\x55")
        base = time.perf_counter() - t
        print(f"| {fmt} | {name} | {1e6 * t1 / len(small):.3f} | {1e6 * t8 / len(big):.3f} | {t8 / t1:.1f} "
              f"| {1e6 * base / len(big):.4f} |")


if __name__ == "__main__":
    main()
