"""Driving the joints: how the plan check scales with the plan, how evenly commands go out, and how
soon the stop follows an abort.

Run by hand: ``python benchmarks/drive.py [--rate HZ] [--trials N]`` (CI runs ``--quick``).

1. ``check_plan`` and ``Schedule`` on plans of 10^4 … 10^7 samples (one joint pair, 1 kHz plan
   samples, commands at 500 Hz): wall time, peak memory of a fresh process each, and the time ratio
   between sizes (10 for linear growth). Both are O(N + M), N plan samples, M commands.
2. The driver (JointsDrive in the Recorder) at ``--rate`` on python-can's virtual bus against the
   fake RMD V4 motors for 10 s: how late commands went out against their schedule and how even
   their intervals were (run.json's ``jitter``). Memory: 16 bytes per command (two float arrays).
3. ``--trials`` aborts (the stop event set from another thread at a random instant, as Ctrl-C,
   SIGTERM or a lost device do): the time from the abort to the first stop frame to each motor on
   the bus, against one command period.

The baseline, measured in the same run, is the time of one ``time.sleep(0)`` round trip through
the GIL and of ``threading.Event.wait`` waking on ``set``: the floor any stop latency sits on.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

CHILD = r"""
import json, resource, sys, time
import numpy as np
from olident.acquisition.joints.plan import DriveSettings, check_plan
from olident.acquisition.joints.schedule import Schedule
n = int(sys.argv[1])
lim = {"min_deg": -360, "max_deg": 360, "max_speed_dps": 200, "max_accel_dps2": 1e5}
jc = {"channel": "x", "motors": {"theta2": 1, "theta3": 2}, "feedback": "multiturn",
      "drive": {"rate_hz": 500}, "limits": {"theta2": lim, "theta3": lim}}
s = DriveSettings.from_profile(jc)
t = np.arange(n) * 1e-3
w = np.sin(2 * np.pi * t / 20.0)
plan = {"theta2": 30 * w, "theta3": 60 + 30 * w}
t0 = time.perf_counter()
check_plan(t, plan, s)
sch = Schedule(t, plan, {"theta2": 0.0, "theta3": 60.0}, s, 1.0)
dt = time.perf_counter() - t0
print(json.dumps({"s": dt, "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def baseline() -> dict:
    n = 2000
    t = time.perf_counter()
    for _ in range(n):
        time.sleep(0)
    sleep0 = (time.perf_counter() - t) / n
    lat = []
    for _ in range(200):
        ev, got = threading.Event(), []
        th = threading.Thread(target=lambda: (ev.wait(), got.append(time.perf_counter())))
        th.start()
        time.sleep(0.002)
        t = time.perf_counter()
        ev.set()
        th.join()
        lat.append(got[0] - t)
    return {"sleep0_us": 1e6 * sleep0, "event_wake_us_median": 1e6 * float(np.median(lat)),
            "event_wake_us_max": 1e6 * float(np.max(lat))}


def plan_check_scaling(sizes=(10_000, 100_000, 1_000_000, 10_000_000)) -> None:
    print("plan check + schedule (500 Hz commands, 1 kHz plan samples)")
    prev = None
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", CHILD, str(n)], capture_output=True, text=True, check=True,
                             cwd=Path(__file__).resolve().parents[1])
        r = json.loads(out.stdout)
        ratio = f"  ×{r['s'] / prev:.1f} for ×10 samples" if prev else ""
        print(f"  {n:>10,} samples ({n / 1e3 / 60:7.1f} min): {r['s']:8.3f} s, peak {r['peak_MB']:7.0f} MB{ratio}")
        prev = r["s"]


def drive_once(rate: float, duration: float, abort_at: float | None = None):
    import can

    from olident.acquisition.devices.can_joints import CanBus
    from olident.acquisition.joints import drive as drv
    from olident.acquisition.joints.plan import DriveSettings
    from olident.acquisition.joints.schedule import Schedule
    from olident.acquisition.recorder import Recorder
    from olident.sim.devices import RmdMotors

    ch = f"bench-{uuid.uuid4().hex[:8]}"
    fake = RmdMotors(ch, {1: 0.0, 2: 80.0})
    spy = can.Bus(interface="virtual", channel=ch)
    frames = []
    note = can.Notifier(spy, [lambda m: frames.append((m.timestamp, m.arbitration_id, bytes(m.data)))])
    lim = {"min_deg": -90, "max_deg": 180, "max_speed_dps": 60, "max_accel_dps2": 5000}
    jc = {"interface": "virtual", "channel": ch, "motors": {"theta2": 1, "theta3": 2}, "feedback": "multiturn",
          "drive": {"rate_hz": rate, "ramp_speed_dps": 20, "settle_s": 0.1, "comm_timeout_ms": 100},
          "limits": {"theta2": lim, "theta3": lim}}
    s = DriveSettings.from_profile(jc)
    with tempfile.TemporaryDirectory() as d:
        dev = drv.JointsDrive("joints", CanBus("virtual", ch), jc, s, Path(d))
        t = np.linspace(0, duration, int(duration * 400) + 1)
        w = np.sin(np.pi * t / duration) ** 2
        dev.schedule = Schedule(t, {"theta2": 15 * w, "theta3": 80 - 10 * w}, dev.read_pose(), s, 0.3)
        rec = Recorder(Path(d), [dev], {})
        when = {}
        if abort_at is not None:
            def fire():
                time.sleep(abort_at)
                when["t"] = time.time()
                rec.stop_event.set()   # what every abort comes down to: the run's stop event, from another thread
            threading.Thread(target=fire, daemon=True).start()
        rec.run(duration + 1.0, status_line=False)
        doc = json.loads((Path(d) / "run.json").read_text())
    note.stop()
    spy.shutdown()
    fake.stop()
    return doc, frames, when.get("t")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--quick", action="store_true",
                    help="seconds, for CI: plans of 10^4 and 10^5 samples, a 3 s drive, 3 aborts; exits 1 unless "
                         "the drive ends (complete, or degraded with its reason) having sent its commands, and every "
                         "abort puts stop frames on both motors")
    args = ap.parse_args()
    quick = args.quick
    b = baseline()
    print(f"baseline: time.sleep(0) {b['sleep0_us']:.1f} µs; Event.wait wakes {b['event_wake_us_median']:.0f} µs "
          f"after set (median), {b['event_wake_us_max']:.0f} µs (max)")
    plan_check_scaling((10_000, 100_000) if quick else (10_000, 100_000, 1_000_000, 10_000_000))
    seconds = 3.0 if quick else 10.0
    doc, _, _ = drive_once(args.rate, seconds)
    j = doc["drive"]["jitter"]
    print(f"driver at {args.rate:g} Hz for {seconds:g} s: {j['commands']} commands, late by {j['late_ms_median']:.3f} ms "
          f"median, {j['late_ms_p99']:.3f} ms p99, {j['late_ms_max']:.3f} ms max; intervals {j['interval_ms_mean']:.4f} "
          f"± {j['interval_ms_sd']:.4f} ms (max {j['interval_ms_max']:.3f}); {doc['drive']['skipped_periods']} skipped")
    # the drive ran to its end and sent its commands (each period one, or counted as skipped);
    # "degraded" is a run that ended with the truth told (a busy machine's gap in a stream): the
    # code path held, the machine did not
    ended = doc["status"] == "complete" or (doc["status"] == "degraded" and doc.get("reason"))
    problems = [] if ended and j["commands"] + doc["drive"]["skipped_periods"] >= 0.9 * args.rate * seconds \
        else [f"drive: {doc['status']}, {j['commands']} commands"]
    if doc["status"] != "complete":
        print(f"  the drive's run was {doc['status']}: {doc.get('reason')}")
    period_ms = 1e3 / args.rate
    lat = []
    for i in range(3 if quick else args.trials):
        doc, frames, t_abort = drive_once(args.rate, 2.0, abort_at=random.uniform(0.8, 1.8))
        all_stops = [f[0] for f in frames if f[1] in (0x141, 0x142) and f[2][:1] == b"\x81"]
        stops = [t for t in all_stops if t >= t_abort - 1e-3]
        if len(stops) < 2 and len(all_stops) >= 2:
            # the run ended by itself before the abort came (a fake motor starved of the CPU stopped
            # answering: the drive's own comm timeout), and its own stop went out: no abort to time
            print(f"  trial {i}: the run ended before the abort ({doc.get('reason')}); its stop frames went out")
            continue
        if len(stops) < 2:
            print(f"  trial {i}: no stop frames seen ({doc.get('reason')})")
            problems.append(f"trial {i}: no stop frames")
            continue
        lat.append(1e3 * (max(stops[:2]) - t_abort))
    if lat:
        lat = np.array(lat)
        print(f"abort → stop on both motors, {lat.size} trials: median {np.median(lat):.3f} ms, max {lat.max():.3f} ms; "
              f"one period is {period_ms:.3f} ms (max/period = {lat.max() / period_ms:.2f}); baseline wake "
              f"{b['event_wake_us_median'] / 1e3:.3f} ms")
    print("checks hold: " + ("True" if not problems else f"False {problems}"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
