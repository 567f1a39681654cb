"""Start-up: `import olident` and `olident --help` against the import of numpy and scipy.optimize.

Run by hand (not by CI):  python benchmarks/startup.py [--repeat 5]

Each figure is a fresh interpreter (`python -c ...` or `python -m olident --help`), timed from
spawn to exit, best of --repeat (the least-disturbed run on a shared machine), with its peak
resident memory and the number of modules it loaded. The baseline, measured in the same run, is
`python -c "import numpy, scipy.optimize"`: a fit cannot start without it. The target is every
olident figure within 1.5x of the baseline.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CASES = {
    "baseline: import numpy, scipy.optimize": [sys.executable, "-c", "import numpy, scipy.optimize"],
    "import olident": [sys.executable, "-c", "import olident"],
    "olident --help": [sys.executable, "-m", "olident", "--help"],
    "olident fit --help": [sys.executable, "-m", "olident", "fit", "--help"],
    "import olident; olident.fit (first use)": [sys.executable, "-c", "import olident; olident.fit"],
}
COUNT = "import sys, runpy\nsys.argv = {argv!r}\ntry:\n    runpy.run_module('olident', run_name='__main__')\n" \
        "except SystemExit:\n    pass\nprint(len(sys.modules), file=sys.stderr)"


def once(cmd) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one fresh process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    _, status, usage = os.wait4(p.pid, 0)
    dt = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed")
    return dt, usage.ru_maxrss / 1024


def modules(cmd) -> int:
    if cmd[1] == "-c":
        code = cmd[2] + "\nimport sys; print(len(sys.modules), file=sys.stderr)"
    else:
        code = COUNT.format(argv=["olident", *cmd[3:]])
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    return int(r.stderr.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="once each: seconds, for CI")
    args = ap.parse_args()
    if args.quick:
        args.repeat = 1
    rows = {}
    for name, cmd in CASES.items():
        runs = [once(cmd) for _ in range(args.repeat)]
        rows[name] = (min(r[0] for r in runs), min(r[1] for r in runs), modules(cmd))
    base = rows["baseline: import numpy, scipy.optimize"][0]
    print(f"{'what':42s} {'best s':>8s} {'peak MB':>8s} {'modules':>8s} {'× baseline':>11s}")
    for name, (t, mb, n) in rows.items():
        print(f"{name:42s} {t:8.3f} {mb:8.0f} {n:8d} {t / base:11.2f}")
    print(json.dumps({k: {"s": round(v[0], 4), "MB": round(v[1]), "modules": v[2]} for k, v in rows.items()}))
    # the check behind the figures, in work done rather than time: the help loads a fraction of the
    # modules that numpy and scipy.optimize alone do
    light = rows["olident --help"][2] < 0.5 * rows["baseline: import numpy, scipy.optimize"][2]
    if not light:
        print("startup: olident --help loads as many modules as numpy and scipy.optimize", file=sys.stderr)
    return 0 if light else 1


if __name__ == "__main__":
    raise SystemExit(main())
