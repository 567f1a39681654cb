"""``olident report`` (one PDF from Recordings and stage JSON) and ``olident demo`` (the whole chain
on the simulated rig)."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPORT_EXAMPLES = """\
examples:
  olident report data/trajectory/* --out reports/bench.pdf            # computes fit/simulate/analyze as needed
  olident report runs/fv1 runs/fv2 fit.json analyze.json --out reports/lab.pdf
"""
DEMO_EXAMPLES = """\
examples:
  olident demo                         # about a minute; ends by printing where the PDF is
  olident demo --out reports/demo.pdf --work /tmp/olident-demo
"""


def add_parsers(sub) -> None:
    p = sub.add_parser("report", help="one PDF: identification, model, experiment",
                       description=REPORT_EXAMPLES + "\nINPUTS are Recording folders (free-vibration or trajectory) and "
                       "the JSON of `olident fit`, `simulate` and `analyze`; missing stages are computed.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT")
    p.add_argument("--out", type=Path, default=Path("reports/report.pdf"), metavar="FILE.pdf")
    p.set_defaults(func=cmd_report)
    d = sub.add_parser("demo", help="the whole chain on the simulated rig, ending in a PDF",
                       description=DEMO_EXAMPLES + "\nFive free-vibration recordings, fit, simulate, three trajectory "
                       "trials, analyze and report, all on the simulated rig.",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    d.add_argument("--out", type=Path, default=Path("reports/demo.pdf"), metavar="FILE.pdf")
    d.add_argument("--work", type=Path, default=Path("reports/demo-work"), metavar="DIR",
                   help="where the recordings and JSON go (replaced on each run)")
    d.add_argument("--rig", type=Path, default=Path("acquisition/sim.toml"))
    d.set_defaults(func=cmd_demo)


def cmd_report(args) -> int:
    from ..report.build import gather, write_pdf
    info = write_pdf(gather(list(args.inputs)), args.out)
    print(f"olident report: {', '.join(info['sections'])} written to {args.out}", file=sys.stderr)
    print(args.out)
    return 0


def cmd_demo(args) -> int:
    import json
    import shutil

    from .record import cmd_record
    from ..model import coupled
    from ..recording import write_csv
    import numpy as np

    t0 = time.monotonic()

    def step(msg):
        print(f"olident demo [{time.monotonic() - t0:5.1f} s] {msg}", file=sys.stderr)

    if args.work.exists():
        shutil.rmtree(args.work)
    args.work.mkdir(parents=True)
    runs = []
    for i in range(1, 6):
        step(f"free-vibration recording {i}/5 on the simulated rig")
        out = args.work / f"fv{i}"
        ns = argparse.Namespace(rig=args.rig, experiment="free-vibration", duration=3.5, out=out, load_kg=None,
                                sag_m=0.09, force=False, plan=None, desired_from=None, strategy=None, plan_start=1.0)
        cmd_record(ns)
        runs.append(out)
    step("plans of the original and the compensated strategies (olident.model, newton forcing)")
    plans = args.work / "plans"
    setup = coupled.Setup(forcing="newton")
    for name in ("original", "adjust1", "adjust2"):
        r = coupled.simulate(setup, coupled.build(setup, name))
        step_ = max(1, int(round(0.005 / setup.dt)))
        write_csv(plans / f"{name}.csv", {"t_s": r.t[::step_], "theta2_deg": np.degrees(r.theta2[::step_]),
                                          "theta3_deg": np.degrees(r.theta3[::step_])})
    trials = []
    for name in ("original", "adjust1", "adjust2"):
        step(f"trajectory trial: {name}")
        out = args.work / f"trial-{name}"
        ns = argparse.Namespace(rig=args.rig, experiment="trajectory", duration=6.5, out=out, load_kg=None, sag_m=None,
                                force=False, plan=plans / f"{name}.csv", desired_from=plans / "original.csv",
                                strategy=name, plan_start=1.0)
        cmd_record(ns)
        trials.append(out)
    step("fit, simulate, analyze and the report")
    from ..report.build import gather, write_pdf
    info = write_pdf(gather(runs + trials), args.out)
    (args.work / "sections.json").write_text(json.dumps(info))
    step(f"done: {', '.join(info['sections'])}")
    print(args.out)
    return 0
