#!/usr/bin/env python3
"""Identify a line from a folder of free-vibration decays, then simulate the compensated plans on it.

    python examples/fit_and_simulate.py                          # data/free-vibration, 6.6 kg load
    python examples/fit_and_simulate.py runs/bench-3 --mass 7.2 --out results/bench-3

What it does, in the order a lab engineer checks a new line:

1. fits every decay in FOLDER (``*.csv``, ``*.txt``, ``*.tsv`` files and Recording folders, i.e.
   sub-folders holding a ``run.json``) with the vibrating mass ``--mass`` [kg], and prints one row per
   run and the aggregate (mean ± standard error, run-to-run sd, 95 % interval);
2. plots ζ and ωn against the vibration amplitude (sliding windows of each run): a linear line gives
   flat curves; a trend means (k, c) only hold for the amplitude range that was tested;
3. runs the rigid–flexible coupled model with the identified k, c and mass for the original cubic
   plan and the two compensation strategies, and prints the end-effector error RMSE of each;
4. writes into ``--out`` (default ``examples-out/`` in the current directory): the figures, the fit
   document ``line.json`` (give it to ``olident simulate --line`` or ``olident analyze --line``) and
   ``plans/`` with each strategy's joint plan as a 200 Hz CSV for the motor controller.

FOLDER, when relative, is looked up in the current directory first, then in the repository root, so
``data/seismometer`` works from any directory. Figures are ``matplotlib.figure.Figure`` objects
saved with ``fig.savefig``: no pyplot, no display needed.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import olident

REPO = Path(__file__).resolve().parents[1]            # examples/ sits in the repository root
DEFAULT_FOLDER = REPO / "data" / "free-vibration"     # five simulated decays under 6.6 kg
DEFAULT_MASS_KG = 6.6                                  # the bundled runs' load
STRATEGIES = ("original", "adjust1", "adjust2")       # the cubic plan and the paper's two strategies
RECORD_SUFFIXES = (".csv", ".txt", ".tsv")


def resolve_folder(arg: str | None) -> Path:
    """The decay folder: the default, a path as given, or (when relative and absent) under the repository root."""
    if arg is None:
        return DEFAULT_FOLDER
    p = Path(arg).expanduser()
    if p.is_absolute() or p.exists():
        return p
    return REPO / p


def records_in(folder: Path) -> list[Path]:
    """The decay files and Recording folders directly inside ``folder``, sorted by name."""
    found = [p for p in folder.iterdir()
             if (p.is_file() and p.suffix.lower() in RECORD_SUFFIXES) or (p.is_dir() and (p / "run.json").is_file())]
    return sorted(found)


def line_of(fs: olident.FitSet) -> dict:
    """k, c, ζ and ωn with their standard errors: the aggregate, or the single run's values."""
    if fs.aggregate:
        return {n: (fs.aggregate[n]["value"], fs.aggregate[n]["stderr"]) for n in ("k", "c", "zeta", "omega_n")}
    p = fs.runs[0].params
    return {n: (p[n].value, p[n].stderr) for n in ("k", "c", "zeta", "omega_n")}


def pm(value: float, stderr: float) -> str:
    """``value ± stderr``, the value to the standard error's second significant digit."""
    if not (math.isfinite(stderr) and stderr > 0):
        return f"{value:.6g}"
    digits = max(0, 1 - math.floor(math.log10(stderr)))
    return f"{value:.{digits}f} ± {stderr:.{digits}f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", nargs="?", help=f"folder of decays (default {DEFAULT_FOLDER.relative_to(REPO)})")
    ap.add_argument("--mass", type=float, default=DEFAULT_MASS_KG, metavar="KG",
                    help=f"vibrating mass in kg: the test load (default {DEFAULT_MASS_KG:g})")
    ap.add_argument("--out", type=Path, default=Path("examples-out"), metavar="DIR",
                    help="output folder (default examples-out/ in the current directory)")
    ap.add_argument("--forcing", choices=("newton", "paper"), default="newton",
                    help="force of the arm on the line: newton (physically consistent, default) or paper")
    args = ap.parse_args(argv)

    folder = resolve_folder(args.folder)
    if not folder.is_dir():
        print(f"fit_and_simulate: {folder}: no such folder", file=sys.stderr)
        return 1
    records = records_in(folder)
    if not records:
        print(f"fit_and_simulate: {folder}: no decay files ({', '.join(RECORD_SUFFIXES)}) or Recording folders",
              file=sys.stderr)
        return 1

    # 1. identification: one row per run, then the aggregate
    print(f"fitting {len(records)} record(s) in {folder} with m = {args.mass:g} kg\n")
    try:
        fs = olident.fit_many(records, mass_kg=args.mass)
    except olident.OlidentError as exc:   # an option out of range, e.g. --mass 0
        print(f"fit_and_simulate: {exc}", file=sys.stderr)
        return 1
    for _, msg in fs.errors:
        print(f"fit_and_simulate: skipped {msg}", file=sys.stderr)
    if not fs.runs:
        print("fit_and_simulate: no record could be fitted", file=sys.stderr)
        return 1
    print(fs.fit_report())
    ln = line_of(fs)
    print(f"\nidentified line: k = {pm(*ln['k'])} N/m, c = {pm(*ln['c'])} N·s/m, zeta = {pm(*ln['zeta'])}, "
          f"omega_n = {pm(*ln['omega_n'])} rad/s (from {len(fs.runs)} run(s), m = {args.mass:g} kg)")

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "line.json").write_text(json.dumps(fs.documents(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")

    # 2. figures of the fits: ζ and ωn against amplitude, and each run's decay with its fit
    written = []
    fig = fs.plot()
    fig.savefig(out / "zeta_vs_amplitude.png", dpi=110)
    written.append(out / "zeta_vs_amplitude.png")
    (out / "fits").mkdir(exist_ok=True)
    for r in fs.runs:
        p = out / "fits" / f"{Path(r.input).stem}.png"
        r.plot().savefig(p, dpi=90)
        written.append(p)

    # 3. the coupled model on the identified line, for the original plan and the compensated ones
    try:
        sim = olident.simulate(line=fs, forcing=args.forcing, strategies=STRATEGIES)
    except olident.OlidentError as exc:   # e.g. a line so soft that the sagged end is out of the arm's reach
        print(f"fit_and_simulate: the model cannot run on this line: {exc}", file=sys.stderr)
        print(f"(the fit's figures and line.json are in {out})", file=sys.stderr)
        return 1
    strategies = sim.summary()["strategies"]
    rmse0 = strategies["original"]["end_error"]["rmse_mm"]
    print(f"\nsimulated end-effector error ({args.forcing} forcing, against the original plan's rigid path):")
    print(f"  {'strategy':<10}{'RMSE [mm]':>11}{'vs original':>13}{'residual [mm]':>15}")
    for name, m in strategies.items():
        rmse = m["end_error"]["rmse_mm"]
        print(f"  {name:<10}{rmse:>11.3f}{rmse / rmse0:>12.2f}×{m['residual_mm']:>15.4f}")
    fig = sim.plot(quantity="end")
    fig.savefig(out / "end_trajectories.png", dpi=110)
    written.append(out / "end_trajectories.png")
    plans = sim.write(out / "plans")

    print(f"\nwritten to {out}:")
    for p in written:
        print(f"  {p.relative_to(out)}")
    print("  line.json (fit document for `olident simulate --line` / `olident analyze --line`)")
    print(f"  {plans.relative_to(out)}/ (each strategy's joint plan at 200 Hz, and the model's figures)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
