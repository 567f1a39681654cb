"""``olident analyze``: trajectory trials against the desired path and the model (Tables 3 and 4)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from olident import constants as C
from olident.choices import FORCING_MODELS
from olident.commands.common import describe
from olident.io.schemas import ANALYZE as SCHEMA

EXAMPLES = """\
examples:
  olident data --copy data                                # the sample data, into ./data
  olident analyze data/trajectory/*                       # Tables 3 and 4 for the bundled trials
  olident fit data/free-vibration/*.csv --mass 6.6 --json > fit.json   # the line, identified
  olident analyze data/trajectory/adjust2-1 data/trajectory/adjust2-2 --line fit.json --json
  olident analyze data/trajectory/* --out analysis/       # aligned series (CSV) and figures
"""

def add_parser(sub) -> None:
    p = sub.add_parser("analyze", help="trajectory trials: end error, model comparison, error budget",
                       description=describe(EXAMPLES, "Rebuild the end position from the lasers and the pitch geometry "
                       "(docs/model.md §9), compare it with the desired path and with the coupled model's prediction."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING")
    p.add_argument("--line", type=Path, metavar="FIT.json", help="k, c, mass from `olident fit --json`")
    p.add_argument("--k", type=float, help=f"line stiffness N/m (default {C.PAPER_K_N_M:g})")
    p.add_argument("--c", type=float, help=f"line damping N*s/m (default {C.PAPER_C_NS_M:g})")
    p.add_argument("--mass", type=float, help=f"vibrating mass kg (default {C.PAPER_MASS_KG:g})")
    p.add_argument("--forcing", choices=FORCING_MODELS, default="newton",
                   help="the model's forcing: newton (default, the physically consistent reaction) or paper")
    p.add_argument("--json", action="store_true", help=f"print JSON ({SCHEMA})")
    p.add_argument("--out", type=Path, metavar="DIR", help="aligned series per trial (CSV) and figures")
    p.set_defaults(func=cmd_analyze)


def cmd_analyze(args) -> int:
    from olident.analysis.analyze import analyze  # start-up: loaded only when the command runs

    result = analyze(args.recordings, line=args.line, k_N_m=args.k, c_Ns_m=args.c, mass_kg=args.mass,
                     forcing=args.forcing)
    if args.out:
        result.write(args.out)
        print(f"olident analyze: series and figures written to {args.out}", file=sys.stderr)
    if args.json:
        print(json.dumps(result.summary(), indent=2, ensure_ascii=False))
    else:
        print(result.text_report())
    return 0
