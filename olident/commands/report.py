"""``olident report``: one PDF from Recordings, CSV records and stage JSON."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from olident.commands.common import describe

EXAMPLES = """\
examples:
  olident data --copy data             # the sample data, into ./data
  olident report data/trajectory/* data/free-vibration/*.csv --mass 6.6 --sag 0.09 --out reports/bench.pdf
  olident report data/trajectory/adjust2-* --out reports/adjust2.pdf      # masses and geometry from run.json
  olident fit data/free-vibration/*.csv --mass 6.6 --json > fit.json
  olident report data/trajectory/* --line fit.json --paper letter --title "Span 3, 12 kg" --out reports/span3.pdf
"""


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="one PDF: summary, identification, model, experiment",
                       description=describe(EXAMPLES, "INPUTS are Recording folders (free-vibration or trajectory), "
                       "CSV records, and the JSON of `olident fit`, `simulate` and `analyze`; missing stages are "
                       "computed. Every input number comes from the Recordings' run.json or from the options below; "
                       "what is absent is left out, and the report says so."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT")
    p.add_argument("--out", type=Path, default=Path("reports/report.pdf"), metavar="FILE.pdf",
                   help="the PDF to write (default reports/report.pdf)")
    p.add_argument("--mass", type=float, metavar="KG", help="the test mass of every free-vibration input "
                   "(default: each Recording's run.json; a CSV has none: no k or c without it)")
    p.add_argument("--mass-sd", type=float, metavar="KG", help="standard uncertainty of --mass, carried into k and c")
    p.add_argument("--sag", type=float, metavar="M", help="static mid-span sag of the test mass [m] "
                   "(default: run.json's), for the static stiffness check")
    p.add_argument("--line", metavar="FIT.json", help="the line for the model and the experiment "
                   "(default: the one identified from the inputs)")
    p.add_argument("--rig", metavar="NAME|FILE.toml", help="a rig profile whose arm geometry and masses the model "
                   "uses (default: the Recordings' run.json)")
    p.add_argument("--paper", choices=("a4", "letter"), default="a4", help="paper size (default a4)")
    p.add_argument("--title", default="olident report", help="the document's title")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from olident.reporting.build import report  # start-up: loaded only when the command runs

    rep = report(args.inputs, args.out, mass_kg=args.mass, mass_sd_kg=args.mass_sd, sag_m=args.sag, line=args.line,
                 rig=args.rig, paper=args.paper, title=args.title)
    print(f"olident report: {rep.pages} pages ({', '.join(s.split(maxsplit=1)[1] for s in rep.sections)}) "
          f"written to {rep.path}", file=sys.stderr)
    for q in rep.provenance:
        if q["value"] is None:
            print(f"olident report: note: {q['name']} {q['source']}", file=sys.stderr)
    print(rep.path)
    return 0
