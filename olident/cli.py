"""The ``olident`` command line: one sub-command per stage.

Results go to stdout (a table, or JSON with ``--json``), messages to stderr. Exit codes: 0 done,
1 an input could not be processed (the message says why), 2 usage.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

from . import __version__
from .identify import IdentificationError, aggregate, identify
from .identify.methods import METHODS
from .identify.result import format_pm as _fmt
from .recording import InputError, read_signal

log = logging.getLogger("olident")
FIT_SCHEMA = "olident.fit/1"

FIT_EXAMPLES = """\
examples:
  olident fit data/free-vibration/*.csv --mass 6.6
  olident fit data/free-vibration/run1.csv --mass 6.6 --mass-sd 0.05 --sag 0.09 --plot fit.png
  olident fit data/seismometer/Q2_20.txt --json
  olident fit log.csv --time 0 --signal 3 --start 2.1 --end 9 --method logdec
  olident fit daq.csv --time-unit ms --signal accel_g      # kHz DAQ record, stamps in ms
  olident fit drift.csv --offset constant --no-hum         # switch the drift and hum handling off
"""

SYMBOLS = {"omega_n": "ωn", "omega_d": "ωd", "f_n": "fn", "zeta": "ζ", "alpha": "α", "k": "k", "c": "c",
           "omega_n_2": "ωn₂", "f_n_2": "fn₂", "zeta_2": "ζ₂"}


def _sig(x, n=2):
    return "—" if x is None or not math.isfinite(x) else f"{x:.{n}g}"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="olident",
        description="Record, identify, simulate and analyze overhead-line robot experiments: the line's "
                    "stiffness and damping from free-vibration tests, the rigid–flexible coupled model, the end error.",
        epilog="example:\n  olident fit data/free-vibration/*.csv --mass 6.6\n\n"
               "Run 'olident COMMAND --help' for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"olident {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    fit = sub.add_parser(
        "fit", help="identify ωn, ζ, k and c from free-vibration decays",
        description=FIT_EXAMPLES + "\nIdentify the natural frequency, damping ratio and (given a mass) "
        "stiffness and damping of one or more free decays. INPUT is a Recording folder or a delimited "
        "text file (comma, tab or semicolon) with a header row.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    fit.add_argument("inputs", nargs="+", metavar="INPUT", help="Recording folder(s) or CSV file(s)")
    g = fit.add_argument_group("input")
    g.add_argument("--time", metavar="COL", help="time column, name or 0-based index (default t_s, or the first)")
    g.add_argument("--signal", metavar="COL",
                   help="signal column, name or index; in a Recording STREAM:COLUMN (default acc_z_g, "
                        "then distance_mm, or the only other column)")
    g.add_argument("--skip-rows", type=int, metavar="N", help="preamble lines before the header (default: found)")
    g.add_argument("--time-unit", choices=("s", "ms", "us", "ns", "min", "h"),
                   help="unit of the time column (default: the header's, as in t_ms, 'Time (s)', 'time [us]'; "
                        "seconds when it names none, but whole-number stamps stepping by 1 or more are refused "
                        "as ambiguous). Times are converted to seconds")
    g = fit.add_argument_group("identification")
    g.add_argument("--method", choices=METHODS, default="nls",
                   help="nls: damped-cosine least squares (default, at the Cramér–Rao bound); logdec: peak "
                        "log-decrement; hilbert: envelope and phase; ode: the paper's ODE tuning")
    g.add_argument("--modes", type=int, choices=(1, 2), default=1, help="fit a second mode too (2)")
    g.add_argument("--start", type=float, metavar="S",
                   help="window start on the input's time axis [s], in seconds whatever the file's time unit")
    g.add_argument("--end", type=float, metavar="S", help="window end [s]")
    g.add_argument("--mass", type=float, metavar="KG", help="vibrating mass [kg] (default: run.json's load)")
    g.add_argument("--mass-sd", type=float, default=0.0, metavar="KG", help="standard uncertainty of the mass [kg]")
    g.add_argument("--sag", type=float, metavar="M", help="static mid-span sag of the test weight [m]")
    g.add_argument("--no-diagnostics", action="store_true",
                   help="skip the amplitude, start-sweep and second-mode checks")
    g.add_argument("--no-hum", action="store_true",
                   help="do not look for mains hum (50/60 Hz and harmonics) to remove")
    g.add_argument("--offset", choices=("auto", "constant"), default="auto",
                   help="auto (default): an F-test chooses a polynomial offset of degree 0–3 for slow drift; "
                        "constant: a constant offset only")
    g = fit.add_argument_group("output")
    g.add_argument("--json", action="store_true", help=f"print JSON ({FIT_SCHEMA}) instead of a table")
    g.add_argument("--plot", metavar="FILE.png", type=Path,
                   help="decay, fit, residuals and envelope; several inputs get -1, -2 … suffixes")
    fit.set_defaults(func=cmd_fit)

    from .commands.simulate import add_parser as add_simulate
    from .commands.decode import add_parser as add_decode
    from .commands.record import add_parser as add_record
    from .commands.analyze import add_parser as add_analyze
    from .commands.report import add_parsers as add_report
    add_simulate(sub)
    add_record(sub)
    add_analyze(sub)
    add_report(sub)
    add_decode(sub)
    return parser


def _check_fit_args(args, parser):
    for name in ("mass", "sag"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            parser.error(f"--{name} must be a positive number (finite, > 0), not {v:g}")
    if not (math.isfinite(args.mass_sd) and args.mass_sd >= 0):
        parser.error(f"--mass-sd must be a finite number, 0 or more, not {args.mass_sd:g}")
    if args.skip_rows is not None and args.skip_rows < 0:
        parser.error(f"--skip-rows must be 0 or more, not {args.skip_rows}")
    for name in ("start", "end"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            parser.error(f"--{name} must be a finite time in seconds, not {v:g}")
    if args.start is not None and args.end is not None and args.end <= args.start:
        parser.error(f"--end {args.end:g} must be after --start {args.start:g}")


def fit_one(path: str, args) -> tuple[dict, object]:
    """Read and identify one input; returns its JSON view and the FitResult."""
    sig = read_signal(path, time=args.time, signal=args.signal, skip_rows=args.skip_rows,
                      time_unit=getattr(args, "time_unit", None))   # report.build passes a Namespace without it
    mass = args.mass if args.mass is not None else sig.meta.get("mass_kg")
    mass_warning = []
    if mass is None and getattr(args, "mass_sd", 0.0):
        mass_warning = ["--mass-sd given without a mass (--mass or run.json's load): k and c are not computed"]
    sag = args.sag if args.sag is not None else sig.meta.get("sag_m")
    res = identify(sig.t, sig.y, method=args.method, modes=args.modes, start_s=args.start, end_s=args.end,
                   mass_kg=mass, mass_sd_kg=args.mass_sd, sag_m=sag, unit=sig.unit,
                   diagnostics=not args.no_diagnostics, hum=not getattr(args, "no_hum", False),
                   drift=getattr(args, "offset", "auto") == "auto")
    doc = {"schema": FIT_SCHEMA, "kind": "run", "olident_version": __version__, "input": path,
           "signal": sig.signal_column, "time_column": sig.time_column, "time_unit": sig.time_unit,
           "mass_kg": mass, "mass_sd_kg": args.mass_sd if mass is not None else None}
    d = res.to_dict()
    d["warnings"] = list(sig.warnings) + mass_warning + d["warnings"]
    doc.update(d)
    return doc, res


def cmd_fit(args) -> int:
    docs, results, failed = [], [], 0
    for i, path in enumerate(args.inputs):
        if len(args.inputs) > 1:
            log.info("fitting %s (%d/%d)", path, i + 1, len(args.inputs))
        try:
            doc, res = fit_one(path, args)
        except (InputError, IdentificationError) as exc:
            failed += 1
            print(f"olident fit: error: {path}: {exc}" if not str(exc).startswith(path)
                  else f"olident fit: error: {exc}", file=sys.stderr)
            docs.append({"schema": FIT_SCHEMA, "kind": "error", "input": path, "error": str(exc)})
            continue
        except Exception as exc:  # a bug of ours: say so plainly, keep going with the other inputs
            failed += 1
            log.debug("internal error", exc_info=True)
            msg = f"internal error ({type(exc).__name__}: {exc}); please report it with this input (-v shows where)"
            print(f"olident fit: error: {path}: {msg}", file=sys.stderr)
            docs.append({"schema": FIT_SCHEMA, "kind": "error", "input": path, "error": msg})
            continue
        docs.append(doc)
        results.append((doc, res))
        if args.plot:
            from .plots import plot_fit
            out = args.plot if len(args.inputs) == 1 else \
                args.plot.with_name(f"{args.plot.stem}-{i + 1}{args.plot.suffix or '.png'}")
            plot_fit(res, f"{path} ({doc['signal']})", out)
            print(f"olident fit: plot written to {out}", file=sys.stderr)
    agg = None
    if len(results) > 1:
        masses = {d["mass_kg"] for d, _ in results}
        mass = masses.pop() if len(masses) == 1 else None
        agg = {"schema": FIT_SCHEMA, "kind": "aggregate", "olident_version": __version__,
               "inputs": [d["input"] for d, _ in results], "n_runs": len(results), "mass_kg": mass,
               "params": aggregate([r for _, r in results], mass, args.mass_sd)}
    if args.json:
        out = docs[0] if len(args.inputs) == 1 else docs + ([agg] if agg else [])
        print(json.dumps(out, indent=2, ensure_ascii=False))
    elif len(results) == 1 and len(args.inputs) == 1:
        print(format_single(*results[0]))
    elif results:
        print(format_runs(results, agg))
    if failed:
        print(f"olident fit: {failed} of {len(args.inputs)} input(s) could not be fitted", file=sys.stderr)
        return 1
    return 0


def format_single(doc: dict, res) -> str:
    w = res.window
    lines = [f"olident fit — {doc['input']}",
             f"  signal {doc['signal']} [{res.unit or '?'}] against {doc['time_column']}, method {res.method}",
             f"  window {w.start_s:.3f} … {w.end_s:.3f} s ({'automatic' if w.automatic else 'as given'}; "
             f"release at {w.release_s:.3f} s), {res.n_samples} samples",
             f"  SNR {res.snr_db:.1f} dB at the window start, noise sd {_sig(res.noise_sd, 3)} {res.unit}",
             "",
             f"  {'quantity':<10}{'value ± stderr':>26}{'CRLB':>12}  unit"]
    for name, p in res.params.items():
        bound = res.crlb.get(name)
        shown = _fmt(p.value, p.stderr) if p.determined else "not determined"
        lines.append(f"  {SYMBOLS.get(name, name):<10}{shown:>26}{_sig(bound):>12}  {p.unit}")
    if res.stiffness:
        s = res.stiffness
        lines.append(f"\n  static stiffness m·g/sag = {s['static_N_m']:.0f} N/m (sag {s['sag_m']:g} m); "
                     f"dynamic/static = {s['ratio']:.2f}")
    if res.amplitude_dependence:
        a = res.amplitude_dependence
        rng = a["amplitude_range"]
        if len(a["windows"]) >= 3:
            lines.append(f"\n  amplitude check: {len(a['windows'])} windows of {a['window_cycles']:.3g} cycles, "
                         f"trend {'significant' if a['significant'] else 'not significant'}; "
                         f"(k, c) stand for {rng[0]:.3g}–{rng[1]:.3g} {res.unit}")
        else:
            lines.append(f"\n  amplitude check: too few cycles above 3× the noise for sliding windows "
                         f"({len(a['windows'])} of 3 needed); (k, c) stand for {rng[0]:.3g}–{rng[1]:.3g} {res.unit}")
    if res.start_sweep and res.start_sweep["shifts"]:
        s = res.start_sweep
        lines.append(f"  start sweep: {len(s['shifts'])} starts over {0.5 * (len(s['shifts']) - 1):g} cycles, "
                     f"ωn spread {_sig(s['spread']['omega_n'])} rad/s, ζ spread {_sig(s['spread']['zeta'])}, "
                     f"{'stable' if s['stable'] else 'NOT stable'} (max {s['max_z']:.1f} sd)")
    warns = doc.get("warnings") or []
    if warns:
        lines.append("\n  warnings:")
        lines += [f"  - {w_}" for w_ in warns]
    return "\n".join(lines)


def format_runs(results, agg) -> str:
    has_k = all("k" in r.params for _, r in results)
    cols = ["fn [Hz]", "ωn [rad/s]", "ζ"] + (["k [N/m]", "c [N·s/m]"] if has_k else []) + ["SNR [dB]", "window [s]"]
    names = ["f_n", "omega_n", "zeta"] + (["k", "c"] if has_k else [])
    width = max(12, max(len(Path(d["input"]).name) for d, _ in results) + 2)
    head = f"{'run':<{width}}" + "".join(f"{c:>22}" for c in cols[:-2]) + f"{cols[-2]:>10}{cols[-1]:>15}"
    lines = [head]
    for doc, r in results:
        row = f"{Path(doc['input']).name:<{width}}"
        row += "".join(f"{_fmt(r.params[n].value, r.params[n].stderr):>22}" for n in names)
        row += f"{r.snr_db:>10.1f}{f'{r.window.start_s:.2f}–{r.window.end_s:.2f}':>15}"
        lines.append(row)
        for w_ in doc.get("warnings") or []:
            lines.append(f"{'':<{width}}  ! {w_}")
    if agg:
        p = agg["params"]
        lines.append("-" * len(head))
        lines.append(f"{'mean':<{width}}" + "".join(f"{_fmt(p[n]['value'], p[n]['stderr']):>22}" for n in names))
        lines.append(f"{'sd':<{width}}" + "".join(f"{_sig(p[n]['sd'], 3):>22}" for n in names))
        lines.append(f"{'95 % CI':<{width}}" + "".join(
            f"{_sig(p[n]['ci95'][0], 5) + ' … ' + _sig(p[n]['ci95'][1], 5):>22}" for n in names))
        lines.append(f"\n{agg['n_runs']} runs; the 95 % interval is Student's t on the run-to-run spread"
                     + (", with the mass uncertainty added for k and c" if has_k else ""))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="olident: %(message)s", stream=sys.stderr)
    log.setLevel(logging.DEBUG if args.verbose else logging.WARNING)
    if args.command == "fit":
        _check_fit_args(args, parser)
    from .commands.decode import DecodeError
    from .analysis.trial import AnalysisError
    from .commands.record import RecordError
    from .report.build import ReportError
    from .commands.simulate import SimulateError
    try:
        return args.func(args)
    except (InputError, IdentificationError, SimulateError, DecodeError, RecordError, AnalysisError,
            ReportError) as exc:
        print(f"olident {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader (head, less) closed stdout: nothing more to say
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"olident {args.command}: interrupted", file=sys.stderr)
        return 130
