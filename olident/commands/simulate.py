"""``olident simulate``: the coupled model over the paper's strategies, as a table, JSON, CSV and figures."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from olident import constants as C
from olident.choices import CONFIG_KEYS, FORCING_MODELS, SPANS_M, STRATEGIES
from olident.commands.common import describe
from olident.io.schemas import SIMULATE as SCHEMA

EXAMPLES = """\
examples:
  olident simulate                                   # the paper's 2 m case, all strategies, paper forcing
  olident simulate --forcing newton                  # the physically consistent forcing
  olident fit "$(olident data --path free-vibration/run1.csv)" --mass 6.6 --json > fit.json
  olident simulate --line fit.json --strategy adjust2 --json
  olident simulate --k 6468 --c 12.54 --mass 6.6 --out sim/   # CSV plans and PNG figures
  olident simulate --span 10 --forcing newton
"""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate", help="the rigid–flexible coupled model: trajectories, line response, compensation",
        description=describe(EXAMPLES, "Predict the line's motion under the robot and the end effector's path for "
        "the original cubic plan and the compensation strategies (docs/model.md §2–§7)."),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, metavar="FILE.toml", help=CONFIG_KEYS)
    p.add_argument("--span", type=int, choices=SPANS_M, default=2, help="line span in m (default 2, the bench)")
    p.add_argument("--span-sag", type=float, metavar="M",
                   help=f"with --span 10: mid-span static sag under the robot, calibrates EI (default {C.SPAN10_SAG_M} m, "
                        "a placeholder)")
    p.add_argument("--line", type=Path, metavar="FIT.json", help="k, c, mass from `olident fit --json` (its aggregate)")
    p.add_argument("--k", type=float, metavar="N/m", help=f"line stiffness (default {C.PAPER_K_N_M:g})")
    p.add_argument("--c", type=float, metavar="N*s/m", help=f"line damping (default {C.PAPER_C_NS_M:g})")
    p.add_argument("--mass", type=float, metavar="KG", help=f"vibrating mass (default {C.PAPER_MASS_KG:g})")
    p.add_argument("--strategy", default="all", choices=STRATEGIES + ("all",),
                   help="original: the cubic plan; adjust1/adjust2: the paper's strategies 1 and 2; zv/zvd: "
                        "shaped cubic to the compensated end; period: strategy 1 lasting whole line periods")
    p.add_argument("--forcing", choices=FORCING_MODELS, default="paper",
                   help="paper (default): Eq. (10) as published; newton: the physically consistent reaction (docs/model.md §4)")
    p.add_argument("--duration", type=float, metavar="S", help="motion duration T (default 5 s)")
    p.add_argument("--node", type=float, metavar="S",
                   help="strategy 2's node time (default the paper's: 4.3 s on 2 m, 3.5 s on 10 m, scaled with T)")
    p.add_argument("--out", type=Path, metavar="DIR", help="write a CSV per strategy and PNG figures there")
    p.add_argument("--json", action="store_true", help=f"print JSON ({SCHEMA})")
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    from olident.model.simulate import simulate  # start-up: loaded only when the command runs

    def progress(i, n, name):
        if sys.stderr.isatty():
            print(f"olident simulate: {name} ({i + 1}/{n})", file=sys.stderr)

    sim = simulate(strategies=args.strategy, line=args.line, k_N_m=args.k, c_Ns_m=args.c, mass_kg=args.mass,
                   forcing=args.forcing, span_m=args.span, span_sag_m=args.span_sag, duration_s=args.duration,
                   node_s=args.node, config=args.config, progress=progress)
    if args.out:
        sim.write(args.out)
        print(f"olident simulate: CSV and figures written to {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(sim.summary(), indent=2, ensure_ascii=False))
    else:
        print(sim.text_report())
    return 0
