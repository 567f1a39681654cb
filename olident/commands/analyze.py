"""``olident analyze``: trajectory trials against the desired path and the model (Tables 3 and 4)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.analyze import analyze_trial, summarize
from ..analysis.trial import AnalysisError, load_trial
from ..identify.result import plain
from ..model.params import Line

SCHEMA = "olident.analyze/1"
EXAMPLES = """\
examples:
  olident analyze data/trajectory/*                       # Tables 3 and 4 for the bundled trials
  olident analyze trial1 trial2 --line fit.json --json
  olident analyze data/trajectory/* --out analysis/       # aligned series (CSV) and figures
"""
METRICS = (("max_mm", "max |e| mm"), ("mean_mm", "mean |e| mm"), ("rmse_mm", "RMSE mm"),
           ("velocity_change_mm_s", "Δv mm/s"))


def add_parser(sub) -> None:
    p = sub.add_parser("analyze", help="trajectory trials: end error, model comparison, error budget",
                       description=EXAMPLES + "\nRebuild the end position from the lasers and the pitch geometry "
                       "(docs/model.md §9), compare it with the desired path and with the coupled model's prediction.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING")
    p.add_argument("--line", type=Path, metavar="FIT.json", help="k, c, mass from `olident fit --json`")
    p.add_argument("--k", type=float, help="line stiffness N/m (default 6468)")
    p.add_argument("--c", type=float, help="line damping N*s/m (default 12.54)")
    p.add_argument("--mass", type=float, help="vibrating mass kg (default 6.6)")
    p.add_argument("--forcing", choices=("newton", "paper"), default="newton", help="the model's forcing")
    p.add_argument("--json", action="store_true", help=f"print JSON ({SCHEMA})")
    p.add_argument("--out", type=Path, metavar="DIR", help="aligned series per trial (CSV) and figures")
    p.set_defaults(func=cmd_analyze)


def cmd_analyze(args) -> int:
    from .simulate import SimulateError, line_from_fit

    line = {"k": 6468.0, "c": 12.54, "mass": 6.6}
    if args.line:
        try:
            line.update({k: v for k, v in line_from_fit(args.line).items() if k in line})
        except SimulateError as exc:
            raise AnalysisError(str(exc)) from None
    for k in ("k", "c", "mass"):
        if getattr(args, k) is not None:
            line[k] = getattr(args, k)
    L = Line(line["k"], line["c"], line["mass"])
    results = []
    for rec in args.recordings:
        results.append(analyze_trial(load_trial(rec), L, args.forcing))
    strategies, improvements = summarize(results)
    doc = {"schema": SCHEMA, "olident_version": __version__, "line": line, "forcing": args.forcing,
           "trials": [{k: v for k, v in r.items() if k != "series"} for r in results],
           "strategies": strategies, "improvement": improvements}
    if args.out:
        write_outputs(args.out, results)
        print(f"olident analyze: series and figures written to {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(plain(doc), indent=2, ensure_ascii=False))
    else:
        print(format_tables(doc))
    return 0


def _pm(s):
    return f"{s['mean']:.2f}" + (f" ± {s['sd']:.2f}" if s["n"] > 1 and np.isfinite(s["sd"]) else "")


def format_tables(doc) -> str:
    lines = ["Table 3 — measured end error against the desired path (Y, over the planned motion)", ""]
    head = f"{'trial':<28}{'strategy':<10}" + "".join(f"{h:>14}" for _, h in METRICS)
    lines.append(head)
    for t in doc["trials"]:
        lines.append(f"{Path(t['recording']).name:<28}{t['strategy']:<10}"
                     + "".join(f"{t['error'][k]:>14.2f}" for k, _ in METRICS))
    lines += ["", f"{'strategy (mean ± sd)':<38}" + "".join(f"{h:>14}" for _, h in METRICS)]
    for s, v in doc["strategies"].items():
        lines.append(f"{s + ' (' + str(v['trials']) + ')':<38}" + "".join(f"{_pm(v['error'][k]):>14}" for k, _ in METRICS))
    lines += ["", f"Table 4 — model ({doc['forcing']} forcing, k = {doc['line']['k']:.0f} N/m) vs experiment, mean |e| "
              "and RMSE in mm", "", f"{'strategy':<12}{'model mean':>12}{'exp. mean':>12}{'model RMSE':>12}{'exp. RMSE':>12}"]
    for s, v in doc["strategies"].items():
        lines.append(f"{s:<12}{v['model_error']['mean_mm']['mean']:>12.2f}{v['error']['mean_mm']['mean']:>12.2f}"
                     f"{v['model_error']['rmse_mm']['mean']:>12.2f}{v['error']['rmse_mm']['mean']:>12.2f}")
    if doc["improvement"]:
        lines.append("")
        for s, v in doc["improvement"].items():
            e, m = v["error"], v["model_error"]
            lines.append(f"{s}: mean error {e['ratio']:.2f}× smaller than the original ({e['reduction_pct']:.2f} % "
                         f"reduction); the model predicts {m['ratio']:.2f}× ({m['reduction_pct']:.2f} %)")
    lines.append("\nbudget (mean |part|, mm): " + "; ".join(
        f"{Path(t['recording']).name}: " + ", ".join(f"{k} {v:.2f}" for k, v in t["budget_mean_abs_mm"].items()
                                                    if k != "closure_mm") for t in doc["trials"]))
    return "\n".join(lines)


def write_outputs(out: Path, results) -> None:
    from ..recording import write_csv
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for i, r in enumerate(results):
        name = Path(r["recording"]).name
        write_csv(out / f"{name}.csv", r["series"])
        s = r["series"]
        ax[0].plot(s["tau_s"], s["y_measured_mm"], color=f"C{i}", lw=1, label=f"{name} measured")
        ax[0].plot(s["tau_s"], s["y_model_mm"], color=f"C{i}", lw=1, ls="--")
        ax[1].plot(s["tau_s"], s["base_measured_mm"], color=f"C{i}", lw=1, label=name)
        ax[1].plot(s["tau_s"], s["base_model_mm"], color=f"C{i}", lw=1, ls="--")
    s0 = results[0]["series"]
    ax[0].plot(s0["tau_s"], s0["y_desired_mm"], "k:", lw=1.5, label="desired")
    ax[0].set_ylabel("end Y [mm]")
    ax[0].set_title("end trajectories: measured (solid), model (dashed), desired (dotted)", fontsize=10)
    ax[0].legend(fontsize=7)
    ax[1].set_ylabel("base motion [mm]")
    ax[1].set_xlabel("time since the plan started [s]")
    ax[1].set_title("base motion: measured (rebuilt − laser, solid) vs the model's y0 (dashed)", fontsize=10)
    fig.savefig(out / "trajectories.png", dpi=110)
    plt.close(fig)
