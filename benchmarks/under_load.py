"""Recording, driving and the demo with other work beside them: the load harness.

Run by hand:  python benchmarks/under_load.py [--loads idle,numpy,busy,both] [--seconds 60]
              [--jobs record,drive,demo] [--repeat 1] [--src DIR]      (CI runs --quick)

Each job runs as a new process (`python -m olident ...`, as a user would run it) while the load runs
beside it; the load is started before the job and stopped after it:

- ``numpy``: one process per core multiplying 1500×1500 matrices (BLAS threads and memory traffic,
  the load that hurt a recorder sharing its interpreter with its fakes);
- ``busy``: one pure-Python busy loop;
- ``both``: the two together; ``idle``: nothing beside the job.

Jobs: ``record`` (a ``--seconds`` free-vibration recording on the simulated rig: per stream rows
expected, kept and lost, the IMU's frames lost beyond the fake link's own drops, and whether
``olident fit`` accepts what the recorder called complete), ``drive`` (a trajectory trial on the
simulated rig: late periods, the drive's outcome, whether ``olident analyze`` accepts it) and
``demo`` (``olident demo`` from an empty folder: did it end with a PDF?).

``--no-realtime`` sets ``OLIDENT_REALTIME=0`` for the jobs (no ``SCHED_RR``: a user without root or
``CAP_SYS_NICE``). ``--src DIR`` runs another checkout's olident (e.g. a git worktree of an older commit), for a
before/after table from one machine in one session.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

NUMPY_LOAD = "import numpy as n\na = n.random.rand(1500, 1500)\nwhile True:\n    a @ a\n"
BUSY_LOAD = "while True:\n    pass\n"


def start_load(kind: str) -> list[subprocess.Popen]:
    procs = []
    if kind in ("numpy", "both"):
        procs += [subprocess.Popen([sys.executable, "-c", NUMPY_LOAD]) for _ in range(os.cpu_count() or 1)]
    if kind in ("busy", "both"):
        procs.append(subprocess.Popen([sys.executable, "-c", BUSY_LOAD]))
    time.sleep(1.0 if procs else 0.0)   # the load is running before the job starts
    return procs


def stop_load(procs) -> None:
    for p in procs:
        p.kill()
    for p in procs:
        p.wait()


REALTIME = {"OLIDENT_REALTIME": "1"}   # --no-realtime: "0", as on a machine that grants no SCHED_RR


def olident(src: Path, *args, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src), **REALTIME}
    return subprocess.run([sys.executable, "-m", "olident", *map(str, args)], cwd=src, env=env,
                          capture_output=True, text=True, timeout=timeout)


def streams_of(run: dict) -> dict:
    out = {}
    for name, st in (run.get("streams") or {}).items():
        exp = st.get("expected_rows")
        out[name] = (exp, st.get("rows"), None if exp is None else max(exp - st.get("rows", 0), 0))
    return out


def imu_lost(folder: Path, run: dict) -> tuple[int, int] | None:
    """IMU frames lost while recording beyond the fake link's own drops: gaps in the sensor's clock,
    less the datagrams the simulated link dropped on purpose."""
    import numpy as np
    path = folder / "imu.csv"
    if not path.exists():
        return None
    dev = np.loadtxt(path, delimiter=",", skiprows=1, usecols=1, ndmin=1)
    if dev.size < 2:
        return None
    d = np.diff(dev)
    T = float(np.median(d))
    missing = int(np.sum(np.maximum(np.round(d / T) - 1, 0)))
    every = int((run.get("simulated_devices") or {}).get("link_drop_every") or 150)
    link = int(round((dev[-1] - dev[0]) / T / every)) if every else 0
    return missing, max(missing - link, 0)


def job_record(src: Path, work: Path, seconds: float) -> dict:
    out = work / "record"
    p = olident(src, "record", "--rig", "sim", "--duration", seconds, "--out", out, timeout=seconds + 120)
    if not (out / "run.json").exists():
        return {"ok": False, "status": f"rc {p.returncode}", "why": p.stderr.strip()[-300:]}
    run = json.loads((out / "run.json").read_text())
    fit = olident(src, "fit", out, "--json")
    lost = imu_lost(out, run)
    return {"ok": run["status"] == "complete" and fit.returncode == 0, "status": run["status"],
            "streams": streams_of(run), "imu_lost": lost, "fit_rc": fit.returncode,
            "why": (run.get("reason") or "") + (fit.stderr.strip()[-200:] if fit.returncode else "")}


def job_drive(src: Path, work: Path) -> dict:
    plans = work / "plans"
    olident(src, "simulate", "--forcing", "newton", "--out", plans)
    out = work / "drive"
    p = olident(src, "record", "--rig", "sim", "--experiment", "trajectory", "--plan", plans / "adjust2.csv",
                "--desired-from", plans / "original.csv", "--duration", 6.5, "--out", out, timeout=180)
    if not (out / "run.json").exists():
        return {"ok": False, "status": f"rc {p.returncode}", "why": p.stderr.strip()[-300:]}
    run = json.loads((out / "run.json").read_text())
    an = olident(src, "analyze", out, "--json")
    drive = run.get("drive") or {}
    return {"ok": run["status"] == "complete" and an.returncode == 0, "status": run["status"],
            "streams": streams_of(run), "skipped": drive.get("skipped_periods"),
            "late_p99_ms": (drive.get("jitter") or {}).get("late_ms_p99"), "analyze_rc": an.returncode,
            "why": (run.get("reason") or "") + (an.stderr.strip()[-200:] if an.returncode else "")}


def job_demo(src: Path, work: Path) -> dict:
    pdf = work / "demo.pdf"
    t = time.monotonic()
    p = olident(src, "demo", "--out", pdf, "--work", work / "demo-work", timeout=900)
    return {"ok": p.returncode == 0 and pdf.exists(), "status": f"rc {p.returncode}",
            "seconds": round(time.monotonic() - t, 1),
            "retries": p.stderr.count("re-record"), "why": "" if p.returncode == 0 else p.stderr.strip()[-300:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--loads", default="idle,both", help="comma-separated: idle, numpy, busy, both")
    ap.add_argument("--jobs", default="record,drive,demo", help="comma-separated: record, drive, demo")
    ap.add_argument("--seconds", type=float, default=60.0, help="the recording's length (default 60 s)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each job under each load")
    ap.add_argument("--src", type=Path, default=ROOT, help="the checkout whose olident runs (default this one)")
    ap.add_argument("--no-realtime", action="store_true",
                    help="OLIDENT_REALTIME=0: no SCHED_RR, as for a user without root or CAP_SYS_NICE")
    ap.add_argument("--quick", action="store_true",
                    help="seconds, for CI: an 8 s recording idle and under both loads; exits 1 unless the idle one "
                         "ended complete or degraded (the truth told), and the loaded one ended with a run.json")
    a = ap.parse_args()
    if a.quick:        # the harness's whole path; the loaded run's outcome is this machine's, not asserted
        a.loads, a.jobs, a.seconds, a.repeat = "idle,both", "record", 8.0, 1
    REALTIME["OLIDENT_REALTIME"] = "0" if a.no_realtime else "1"
    loads = [x for x in a.loads.split(",") if x]
    jobs = [x for x in a.jobs.split(",") if x]
    bad = [x for x in loads if x not in ("idle", "numpy", "busy", "both")] + \
          [x for x in jobs if x not in ("record", "drive", "demo")]
    if bad:
        ap.error(f"unknown load or job: {', '.join(bad)}")
    src = a.src.resolve()
    head = subprocess.run(["git", "-C", str(src), "log", "-1", "--format=%h %s"], capture_output=True,
                          text=True).stdout.strip()[:70]
    print(f"# under load: {src} at {head}; {os.cpu_count()} cores; "
          f"{'no SCHED_RR (OLIDENT_REALTIME=0)' if a.no_realtime else 'SCHED_RR where allowed'}\n")
    print("| load | job | run | ok | status | stream: expected / kept / lost | notes |")
    print("|---|---|---|---|---|---|---|")
    tally: dict = {}
    for load in loads:
        for job in jobs:
            for r in range(a.repeat):
                with tempfile.TemporaryDirectory(prefix="olident-load-") as tmp:
                    procs = start_load(load)
                    try:
                        res = (job_record(src, Path(tmp), a.seconds) if job == "record" else
                               job_drive(src, Path(tmp)) if job == "drive" else job_demo(src, Path(tmp)))
                    except subprocess.TimeoutExpired as exc:
                        res = {"ok": False, "status": "timeout", "why": str(exc)[:200]}
                    finally:
                        stop_load(procs)
                streams = "; ".join(f"{n.removesuffix('.csv')} {e} / {k} / {lo}"
                                    for n, (e, k, lo) in (res.get("streams") or {}).items())
                notes = ", ".join(f"{k} {res[k]}" for k in ("imu_lost", "skipped", "late_p99_ms", "seconds",
                                                            "retries") if res.get(k) is not None)
                if res.get("why"):
                    notes += f"; {res['why']}".replace("\n", " ").replace("|", "/")
                print(f"| {load} | {job} | {r + 1} | {'yes' if res['ok'] else 'NO'} | {res['status']} | "
                      f"{streams} | {notes} |", flush=True)
                tally.setdefault((load, job), []).append(res)
    print("\n| load | job | ok |\n|---|---|---|")
    for (load, job), runs in tally.items():
        print(f"| {load} | {job} | {sum(r['ok'] for r in runs)} of {len(runs)} |")
    if not a.quick:
        return 0
    problems = [f"{load} {job}: no run.json ({r['status']})" for (load, job), runs in tally.items() for r in runs
                if r["status"].startswith("rc ") or r["status"] == "timeout"]
    problems += [f"idle {job}: {r['status']} {r.get('why', '')}" for (load, job), runs in tally.items() for r in runs
                 if load == "idle" and r["status"] not in ("complete", "degraded")]
    print("checks hold: " + ("True" if not problems else f"False {problems}"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
