"""The exact O(N) line response against the paper's naive Duhamel sum, O(N²).

Run by hand:  python benchmarks/response.py

For N = 1e3, 1e4, 1e5 samples of the paper's step load (the weight m0·g applied at t = 0, then
held) over a fixed 10 s, it times olident.model.line.response and line.response_naive and
measures each one's largest error against the closed-form step response.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from olident.model import line as line_mod  # noqa: E402
from olident.model.params import Arm, Line  # noqa: E402

LINE, ARM = Line(), Arm()


def exact_step(t, F):
    a, wd = LINE.zeta * LINE.omega_n, LINE.omega_d
    return F / LINE.k * (1 - np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t)))


def best_of(fn, repeats):
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    quick = "--quick" in sys.argv[1:]     # seconds, for CI: the exact response must still be exact
    F = -ARM.m0 * ARM.g
    worst = 0.0
    print("| N | dt ms | exact O(N) ms | naive O(N²) ms | speed ratio | exact error mm | naive error mm |")
    print("|---|---|---|---|---|---|---|")
    for n in ((1_000, 10_000) if quick else (1_000, 10_000, 100_000)):
        t = np.linspace(0.0, 10.0, n)
        f = np.full(n, F)
        ref = exact_step(t, F)
        te, ye = best_of(lambda: line_mod.response(t, f, LINE), 5)
        tn, yn = best_of(lambda: line_mod.response_naive(t, f, LINE), 1 if n >= 100_000 else 3)
        print(f"| {n:,} | {1e3 * (t[1] - t[0]):.3g} | {1e3 * te:.2f} | {1e3 * tn:.1f} | {tn / te:.0f}× | "
              f"{1e3 * np.max(np.abs(ye - ref)):.1e} | {1e3 * np.max(np.abs(yn - ref)):.2g} |")
        worst = max(worst, float(np.max(np.abs(ye - ref))))
    if not worst < 1e-9:     # metres: the O(N) response is exact to rounding, not to a step size
        print(f"response: the exact response is off the closed form by {worst:.3g} m", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
