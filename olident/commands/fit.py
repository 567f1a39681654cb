"""``olident fit``: free-vibration decays to ωn, ζ, k and c, as a table, JSON and figures."""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from olident.choices import DAMPING_MODELS, FORMATS, METHODS
from olident.commands.common import describe, flagify
from olident.errors import OlidentError, ParameterError, bounded
from olident.io.schemas import FIT as FIT_SCHEMA

log = logging.getLogger("olident")

FIT_EXAMPLES = """\
examples (each runs as written in an empty folder, after the first):
  olident data --copy data                 # the sample data, into ./data
  olident fit data/free-vibration/*.csv --mass 6.6
  olident fit data/free-vibration/run1.csv --mass 6.6 --mass-sd 0.05 --sag 0.09 --plot fit.png
  olident fit data/seismometer/Q2_20.txt --json > fit.json
  olident fit data/free-vibration/run1.csv --time 0 --signal 2 --start 1.3 --end 5 --method logdec   # columns by number
  olident fit data/formats/daq-ms.csv --time-unit ms --signal accel_g       # kHz DAQ record, stamps in ms
  olident fit data/free-vibration/run2.csv --offset constant --no-hum       # the drift and hum handling off
  olident fit data/formats/decay.tdms --signal Accel/Z --mass 12             # NI TDMS: GROUP/CHANNEL, time from wf_increment
  olident fit data/formats/pluck.mat --signal acc --time t                   # MATLAB v5 or v7.3; also .lvm .h5 .parquet .wav
  olident fit data/free-vibration/ --mass 6.6 --table campaign.csv --jobs 2  # every record of a folder, on 2 cores
  olident fit data/formats/monitor.csv --events --mass 6.6 --table events.csv   # every free decay in a long log
"""


def add_parser(sub) -> None:
    fit = sub.add_parser(
        "fit", help="identify ωn, ζ, k and c from free-vibration decays",
        description=describe(FIT_EXAMPLES, "Identify the natural frequency, damping ratio and (given a mass) "
        "stiffness and damping of one or more free decays. INPUT is a Recording folder, a delimited "
        "text file (comma, tab or semicolon) with a header row, or a LabVIEW .lvm, NI .tdms, MATLAB .mat, "
        "HDF5 .h5, Parquet, Feather or WAV file (the format from the extension, or --format)."),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    fit.add_argument("inputs", nargs="+", metavar="INPUT", help="Recording folder(s) or record file(s)")
    g = fit.add_argument_group("input")
    g.add_argument("--time", metavar="COL", help="time column, name or 0-based index (default t_s, or the first)")
    g.add_argument("--signal", metavar="COL",
                   help="signal column, name or index; in a Recording STREAM:COLUMN (default acc_z_g, "
                        "then distance_mm, or the only other column)")
    g.add_argument("--skip-rows", type=int, metavar="N", help="preamble lines before the header (default: found)")
    g.add_argument("--format", dest="fmt", choices=tuple(FORMATS), metavar="FMT",
                   help="the files' format, overriding their extension: " + ", ".join(FORMATS))
    g.add_argument("--sep", type=_separator, metavar="SEP",
                   help="a text file's separator: , ; tab or space (runs of spaces); default: found from its head")
    g.add_argument("--decimal", choices=(".", ","), help="a text file's decimal mark (default: found from its cells)")
    g.add_argument("--no-header", dest="header", action="store_const", const=False, default=None,
                   help="a text file's first row is data, not column names (default: found)")
    rate = g.add_mutually_exclusive_group()
    rate.add_argument("--rate", type=float, metavar="HZ", dest="rate_hz",
                      help="sample rate of a record without a time column (one column, or no header and no "
                           "column increasing evenly): its time is i / HZ; any format")
    rate.add_argument("--dt", type=float, metavar="S", help="sample interval [s], the same as --rate 1/S")
    g.add_argument("--time-unit", choices=("s", "ms", "us", "ns", "min", "h"),
                   help="unit of the time column (default: the header's, as in t_ms, 'Time (s)', 'time [us]'; "
                        "seconds when it names none, but whole-number stamps stepping by 1 or more are refused "
                        "as ambiguous). Times are converted to seconds")
    g = fit.add_argument_group("identification")
    g.add_argument("--method", choices=METHODS, default="nls",
                   help="nls: damped-cosine least squares (default, at the Cramér–Rao bound); logdec: peak "
                        "log-decrement; hilbert: envelope and phase; ode: the paper's ODE tuning")
    g.add_argument("--modes", type=int, choices=(1, 2), default=1, help="fit a second mode too (2)")
    g.add_argument("--model", choices=DAMPING_MODELS, default="viscous",
                   help="the damping: viscous (default; a likelihood-ratio test for dry friction runs beside "
                        "it), or coulomb: viscous with dry friction, giving the friction displacement d = F/k "
                        "and, with --mass and a length unit, the force F (nls, one mode)")
    g.add_argument("--start", type=float, metavar="S",
                   help="window start on the input's time axis [s], in seconds whatever the file's time unit")
    g.add_argument("--end", type=float, metavar="S", help="window end [s]")
    g.add_argument("--mass", type=float, metavar="KG", help="vibrating mass [kg] (default: run.json's load)")
    g.add_argument("--mass-sd", type=float, default=0.0, metavar="KG", help="standard uncertainty of the mass [kg]")
    g.add_argument("--sag", type=float, metavar="M", help="static mid-span sag of the test weight [m]")
    g.add_argument("--no-diagnostics", action="store_true",
                   help="skip the amplitude, start-sweep, second-mode and dry-friction checks")
    g.add_argument("--no-hum", action="store_true",
                   help="do not look for mains hum (50/60 Hz and harmonics) to remove")
    g.add_argument("--offset", choices=("auto", "constant"), default="auto",
                   help="auto (default): an F-test chooses a polynomial offset of degree 0–5 for slow drift; "
                        "constant: a constant offset only")
    g = fit.add_argument_group("output")
    g.add_argument("--json", action="store_true", help=f"print JSON ({FIT_SCHEMA}) instead of a table")
    g.add_argument("--plot", metavar="FILE.png", type=Path,
                   help="decay, fit, residuals and envelope; several inputs get -1, -2 … suffixes "
                        "(with --group-by: k and ζ against the key)")
    g.add_argument("--table", metavar="FILE", type=Path,
                   help="one row per record, fixed columns (docs/fitting.md); .csv or .parquet by the extension")
    g.add_argument("--group-by", metavar="KEY",
                   help="aggregate per group: a run.json field (experiment.load_kg) or a file-name pattern "
                        "with a group ('load(\\d+)kg'); a numeric key also gets the trend of k and ζ")
    g.add_argument("--events", action="store_true",
                   help="INPUT is a long log: find every free decay in it (read a chunk at a time), fit each, "
                        "and give the event table and ζ, ωn against amplitude")
    g.add_argument("--max-samples", type=int, metavar="N",
                   help="the most samples a record may declare before it is read (default: what this machine's "
                        "available memory holds for a fit, about 1 per 200 bytes)")
    g = fit.add_argument_group("batch")
    g.add_argument("--jobs", type=int, metavar="N",
                   help="worker processes (default: this machine's cores from 16 records on, else 1)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="fit on a Dask cluster (tcp://host:8786; default $DASK_SCHEDULER_ADDRESS if set); "
                        "needs pip install 'olident[cluster]'")
    fit.set_defaults(func=cmd_fit)


SEP_NAMES = {",": ",", "comma": ",", ";": ";", "semicolon": ";", "tab": "tab", "\\t": "tab", "\t": "tab",
             "space": "space", " ": "space", "whitespace": "space"}


def _separator(text: str) -> str:
    if text.lower() not in SEP_NAMES:
        raise argparse.ArgumentTypeError(f"choose , ; tab or space, not {text[:20]!r}")
    return SEP_NAMES[text.lower()]


def _layout(args) -> dict:
    """The text layout and sample rate options as fit's keywords (only those given)."""
    rate = args.rate_hz
    if args.dt is not None:
        if not 1e-9 <= args.dt <= 1e6:      # NaN fails too
            raise ParameterError(f"--dt must lie between 1e-09 and 1e+06 s, not {args.dt:.6g}")
        rate = 1.0 / args.dt
    kw = {"sep": args.sep, "decimal": args.decimal, "header": args.header,
          "rate_hz": rate}
    return {k: v for k, v in kw.items() if v is not None}


def cmd_fit(args) -> int:
    import os

    # the stages load only when a command runs, so that the parser (and --help) is instant
    if args.max_samples is None:
        return _fit(args)
    # through the environment, so that worker processes see it too; as it was again afterwards (the
    # command may run inside a longer-lived process: a notebook, the tests)
    from olident.io.budget import ENV  # start-up: light
    if args.max_samples < 1:
        raise ParameterError(f"--max-samples must be 1 or more, not {args.max_samples}")
    before = os.environ.get(ENV)
    os.environ[ENV] = str(args.max_samples)
    try:
        return _fit(args)
    finally:
        if before is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = before


def _fit(args) -> int:
    import os

    from olident.common.workers import default_jobs, warm_workers  # start-up: light, before the stage
    from olident.io.inputs import expand_inputs  # start-up: light, before the stage

    inputs = expand_inputs(args.inputs)
    # by default workers only pay off beyond a handful of records: starting them costs about a second
    jobs = (default_jobs() if len(inputs) >= 16 or args.events else 1) if args.jobs is None else args.jobs
    scheduler = args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    # the workers start importing the stage now, beside this process's own imports below
    # (as many as the batch will use: fit_many runs min(jobs, records); a --jobs it refuses warms none)
    n_workers = min(jobs, len(inputs))
    warm = warm_workers(n_workers, "olident.identify.fit") if 1 < n_workers <= 64 and scheduler is None \
        and not args.events else None

    from olident.common.figures import save  # start-up
    from olident.common.jsonsafe import plain  # start-up
    from olident.identify import batch  # start-up
    from olident.identify.many import fit_many  # start-up
    if warm is not None:
        warm.join()
    if args.table is not None:   # checked before hours of fitting, not after
        batch.writable_table(args.table)
    if args.group_by is not None:
        batch.check_group_key(args.group_by)
    if args.events:
        return _events(args, inputs, jobs)
    table = _table_writer(args.table, batch)
    try:
        with _progress(len(inputs)) as progress:
            fs = fit_many(inputs, progress=progress, jobs=jobs, scheduler=scheduler, time=args.time,
                          signal=args.signal, skip_rows=args.skip_rows, time_unit=args.time_unit,
                          method=args.method, modes=args.modes, model=args.model, start_s=args.start, end_s=args.end,
                          mass_kg=args.mass, mass_sd_kg=args.mass_sd, sag_m=args.sag,
                          diagnostics=not args.no_diagnostics, hum=not args.no_hum, offset=args.offset,
                          fmt=args.fmt, **_layout(args), on_result=None if table is None else
                          (lambda kind, value, label: table.add(batch.table_row(kind, value, label))))
    except KeyboardInterrupt:
        if table is not None and table.n and table.ext == ".csv":   # the rows done are kept
            table.close()
            print(f"olident fit: interrupted; the table holds the {table.n} of {len(inputs)} record(s) "
                  f"fitted so far: {args.table}", file=sys.stderr)
        elif table is not None:
            table.discard()
        raise
    except BaseException:
        if table is not None:
            table.discard()
        raise
    for _, msg in fs.errors:
        print(f"olident fit: error: {bounded(flagify(msg))}", file=sys.stderr)
    grouped = batch.groups(fs, args.group_by) if args.group_by else None
    if table is not None:
        try:
            table.close()
        except OSError as exc:
            raise ParameterError(f"--table {args.table}: cannot write it ({exc.strerror or exc})") from None
        print(f"olident fit: table of {len(inputs)} record(s) written to {args.table}", file=sys.stderr)
    if args.plot and grouped is not None:
        if grouped["numeric"] and len(grouped["groups"]) >= 2:
            save(batch.groups_figure(grouped), args.plot)
            print(f"olident fit: trend plot written to {args.plot}", file=sys.stderr)
        else:
            print("olident fit: no trend plot: the groups' key is not a number, or there is one group",
                  file=sys.stderr)
    elif args.plot:
        for i, r in enumerate(fs.runs):
            out = args.plot if len(inputs) == 1 else \
                args.plot.with_name(f"{args.plot.stem}-{inputs.index(r.input) + 1}{args.plot.suffix or '.png'}")
            save(r.plot(title=f"{r.input} ({r.signal})"), out)
            print(f"olident fit: plot written to {out}", file=sys.stderr)
    if args.json:
        docs = fs.documents()
        for d in docs:   # the warnings are read by the person who typed the flags: said as flags
            if isinstance(d.get("warnings"), list):
                d["warnings"] = [flagify(w) if isinstance(w, str) else w for w in d["warnings"]]
        if grouped is not None:
            docs.append(plain({"schema": FIT_SCHEMA, "kind": "groups", **grouped}))
        print(json.dumps(docs[0] if len(inputs) == 1 and grouped is None else docs, indent=2, ensure_ascii=False))
    elif fs.runs:
        print(flagify(fs.fit_report(errors=False)))   # the refused ones went to stderr above
        if grouped is not None:
            print("\n" + batch.format_groups(grouped))
    if fs.errors:
        print(f"olident fit: {len(fs.errors)} of {len(inputs)} input(s) could not be fitted", file=sys.stderr)
        return 1
    return 0


def _table_writer(path, batch):
    """The --table, opened before the first record (rows go in as they are fitted); None without one."""
    if path is None:
        return None
    try:
        return batch.TableWriter(path)
    except OSError as exc:
        raise ParameterError(f"--table {path}: cannot write it ({exc.strerror or exc})") from None


def _events(args, inputs, jobs) -> int:
    from olident.common.figures import save  # start-up: loaded only when a command runs
    from olident.common.jsonsafe import plain  # start-up
    from olident.identify import events  # start-up
    if args.group_by:
        raise ParameterError("--group-by groups records; with --events each log's events are one table")
    docs, failed = [], 0
    for path in inputs:
        try:
            docs.append(events.fit_events(path, time=args.time, signal=args.signal, time_unit=args.time_unit,
                                          fmt=args.fmt, jobs=jobs, layout=_layout(args), method=args.method, model=args.model, mass_kg=args.mass,
                                          mass_sd_kg=args.mass_sd, diagnostics=not args.no_diagnostics,
                                          hum=not args.no_hum, offset=args.offset))
        except OlidentError as exc:
            print(f"olident fit: error: {bounded(flagify(str(exc)))}", file=sys.stderr)
            failed += 1
    rows = [r for d in docs for r in d["events"]]
    if args.table is not None and docs:
        events.write_events(rows, args.table)
        print(f"olident fit: table of {len(rows)} event(s) written to {args.table}", file=sys.stderr)
    if args.plot:
        for i, d in enumerate(docs):
            out = args.plot if len(docs) == 1 else args.plot.with_name(f"{args.plot.stem}-{i + 1}{args.plot.suffix}")
            save(events.events_figure(d), out)
            print(f"olident fit: plot written to {out}", file=sys.stderr)
    if args.json:
        print(json.dumps([plain({"schema": FIT_SCHEMA, "kind": "events", **d}) for d in docs], indent=2,
                         ensure_ascii=False))
    else:
        print("\n\n".join(events.format_events(d) for d in docs))
    return 1 if failed else 0


class _progress:
    """A progress bar on stderr for several records (rich), silent when stderr is not a terminal."""

    def __init__(self, n: int):
        self.n, self.bar = n, None

    def __enter__(self):
        if self.n > 1 and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn
            self.bar = Progress("fitting", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                                console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("fit", total=self.n)
        return self.update

    def update(self, done, n, source):
        if self.bar is not None:
            self.bar.update(self.task, completed=done)
        elif n > 1 and source is not None:
            log.info("fitted %s (%d/%d)", source, done, n)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False
