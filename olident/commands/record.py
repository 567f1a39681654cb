"""``olident record``: log the bench's devices into a Recording folder (docs/formats.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from olident import rigs
from olident.choices import EXPERIMENTS
from olident.commands.common import describe
from olident.errors import ParameterError

EXAMPLES = """\
examples:
  olident record --rig sim --experiment free-vibration --duration 10 --out data/run1   # the simulated rig
  olident fit data/run1                # then identify the line from it
  olident simulate --forcing newton --out plans/       # trajectory plans, then a dry run on the simulated rig:
  olident record --rig sim --experiment trajectory --plan plans/adjust2.csv --duration 7 --dry-run --out runs/dry1
  olident rigs --copy bench-2m my-rig.toml   # a lab's own profile, to edit first (ports, geometry), then:
  olident record --rig my-rig.toml --duration 60 --load-kg 6.6 --sag-m 0.09 --out runs/fv1   # (hardware)
  olident record --rig my-rig.toml --experiment trajectory --plan plans/adjust2.csv --drive --out runs/t1
                                       # (hardware) checks the plan, reads the start pose, asks, then moves the arm
"""
DEFAULT_RIG = rigs.DEFAULT
FLAG_NAMES = {"sag_m": "--sag-m"}   # this command's spelling of the library's parameters


def add_parser(sub) -> None:
    p = sub.add_parser("record", help="log the IMU, lasers and joints (or the simulated rig) into a Recording",
                       description=describe(EXAMPLES, "Record every device of a rig profile into one Recording folder: "
                       "one CSV per stream on one clock, run.json saying how the run went. Ctrl-C ends cleanly."),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rig", default=DEFAULT_RIG, metavar="NAME|FILE.toml",
                   help=f"a bundled rig profile by name ({', '.join(rigs.names())}; see `olident rigs`) or the path "
                        f"of a profile (default {DEFAULT_RIG}, the simulated rig: no hardware)")
    p.add_argument("--experiment", choices=EXPERIMENTS, default="free-vibration")
    p.add_argument("--plan", type=Path, metavar="PLAN.csv",
                   help="trajectory: the commanded plan (t_s, theta2_deg, theta3_deg), e.g. from `olident simulate --out`")
    p.add_argument("--desired-from", type=Path, metavar="ORIGINAL.csv",
                   help="trajectory: the original plan whose rigid path is the desired one (default: original.csv "
                        "beside --plan, else the plan itself)")
    p.add_argument("--strategy", help="trajectory: the strategy's name (default: the plan file's stem)")
    p.add_argument("--plan-start", type=float, default=1.0, metavar="S",
                   help="trajectory: when the plan starts on the recording's clock (default 1 s)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the Recording folder to create")
    p.add_argument("--load-kg", type=float, help="test weight (default the rig's m0)")
    p.add_argument("--sag-m", type=float, help="static mid-span sag of the test weight")
    p.add_argument("--operator", metavar="NAME", help="who runs the test (kept in run.json, shown in the report)")
    p.add_argument("--notes", metavar="TEXT", help="what to remember about this run (kept in run.json)")
    p.add_argument("--drive", action="store_true",
                   help="trajectory on a real rig: olident drives the joints along the plan over CAN (checked against "
                        "[joints.limits] first; see docs/driving.md). A simulated rig always drives its fake motors")
    p.add_argument("--yes", action="store_true",
                   help="with --drive: do not ask before moving (for scripts; the summary is still printed)")
    p.add_argument("--dry-run", action="store_true",
                   help="with a plan: check everything against this rig's limits, then play the plan on the "
                        "simulated rig instead of the real one")
    p.add_argument("--force", action="store_true", help="write into a non-empty folder")
    p.set_defaults(func=cmd_record)


def _ask(summary: str) -> bool:
    import signal
    import termios

    print(summary, file=sys.stderr)
    print("Is the robot lifted (or the line clear), the stop button in reach, and nobody near the arm?",
          file=sys.stderr)

    def refuse(signum, _frame):   # SIGTERM at the prompt: nothing moved, and the folder is left clean
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, refuse)
    try:
        try:
            termios.tcflush(sys.stdin, termios.TCIFLUSH)   # what was typed before the question is no answer
        except (termios.error, OSError, ValueError):
            pass
        return input("Type yes to move the motors: ").strip() == "yes"
    except EOFError:
        return False
    finally:
        signal.signal(signal.SIGTERM, old)


def _told(summary: str) -> bool:
    print(summary, file=sys.stderr)
    print("--yes given: moving without asking", file=sys.stderr)
    return True


def cmd_record(args) -> int:
    """The command, with SIGTERM and SIGHUP ending it like Ctrl-C from its first instant: before the
    recorder takes them over (a signal while the stage loads, the profile is read, the folder is
    made), the folder is left as it was found instead of holding a dead recorder's lock."""
    import signal
    import threading

    from olident.common import stopping  # start-up: light

    def early(signum, _frame):
        stopping.ask(signal.Signals(signum).name)   # kept even if a library swallows the exception
        raise KeyboardInterrupt
    stopping.clear()
    old = {}
    if threading.current_thread() is threading.main_thread():
        old = {sig: signal.signal(sig, early) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        return _record_command(args)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        stopping.clear()   # a long-lived process (a notebook, the tests) records again afresh


def _record_command(args) -> int:
    from olident.acquisition.record import fakes_only, record  # start-up: loaded only when the command runs

    if (args.drive or args.dry_run) and args.experiment != "trajectory":
        raise ParameterError("--drive and --dry-run move the joints along a plan: add --experiment trajectory --plan PLAN.csv")
    if args.yes and not args.drive:
        raise ParameterError("--yes only confirms --drive")
    confirm = None
    cfg = rigs.load(args.rig)
    simulated = bool(cfg.get("rig", {}).get("simulated")) and fakes_only(cfg)   # nothing real to move: no question
    if args.drive and not args.dry_run and not simulated:
        if args.yes:
            confirm = _told
        elif sys.stdin.isatty():
            confirm = _ask
        else:
            raise ParameterError("--drive moves the motors and asks first; with no terminal to ask at, confirm with --yes")
    run = record(args.out, rig=args.rig, experiment=args.experiment, duration_s=args.duration, plan=args.plan,
                 desired_from=args.desired_from, strategy=args.strategy, plan_start_s=args.plan_start,
                 load_kg=args.load_kg, sag_m=args.sag_m, operator=args.operator, notes=args.notes, force=args.force,
                 drive=args.drive, confirm=confirm, dry_run=args.dry_run)
    why = f" ({run.run.get('reason')})" if run.status not in ("complete",) and run.run.get("reason") else ""
    print(f"olident record: {run.status}{why}; recording in {run.folder}", file=sys.stderr)
    signalled = run.run.get("reason") in ("Ctrl-C", "SIGTERM", "SIGHUP")
    return 0 if run.status == "complete" else 130 if run.status == "interrupted" or signalled else 1
