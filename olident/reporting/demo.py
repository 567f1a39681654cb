"""The whole chain on the simulated rig, ending in a PDF: five free-vibration recordings, the plans
of the original and compensated strategies, three trajectory trials, fit, simulate, analyze, report."""
from __future__ import annotations

import shutil
import time
from pathlib import Path

from olident import rigs
from olident.acquisition.record import record
from olident.errors import ReportError
from olident.io.recording import write_csv
from olident.model import coupled
from olident.reporting.build import pdf_path, report

MARKER = ".olident-demo"   # the work folder is emptied on a rerun only when the demo made it
RETRIES = 3                # a recording the recorder calls degraded is made again, at most this often


def _recorded(step, folder: Path, **how) -> Path:
    """A recording the recorder calls ``complete`` (every consumer accepts it): one that came out
    degraded or aborted (a machine too busy to keep the rates) is made again, at most RETRIES times,
    each said. A Ctrl-C ends the demo (KeyboardInterrupt); a failed recording (a full disk) too."""
    for attempt in range(RETRIES + 1):
        if attempt:
            shutil.rmtree(folder)   # the demo's own folder, made by the try before
        run = record(folder, **how)
        if run.status == "complete":
            return run.folder
        why = run.run.get("reason") or run.status
        if run.status == "interrupted":
            raise KeyboardInterrupt
        if run.status not in ("degraded", "aborted"):
            raise ReportError(f"{folder.name}: the recording {run.status}: {why}; no report was written")
        if attempt < RETRIES:
            step(f"re-recording {folder.name} ({attempt + 1} of {RETRIES}): it came out {run.status}: {why}")
    raise ReportError(f"{folder.name} came out {run.status} in {RETRIES + 1} tries (last: {why}): this machine "
                      "cannot keep the simulated rig's rates right now (other work on every core?); no report "
                      "was written")


def _prepare(work: Path) -> None:
    if work.exists():
        if not work.is_dir():
            raise ReportError(f"{work} exists and is not a folder")
        if any(work.iterdir()):
            if not (work / MARKER).exists():
                raise ReportError(f"{work} is not empty and was not made by the demo: choose another work folder "
                                  "(nothing was deleted)")
            shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    (work / MARKER).write_text("made by `olident demo`; its contents are replaced on the next run\n")


def demo(out: str | Path = "reports/demo.pdf", work: str | Path = "reports/demo-work", rig: str | Path = "sim",
         progress=None):
    """Run the whole chain on a simulated rig and write the report.

    Parameters
    ----------
    out : path
        The PDF to write.
    work : path
        Where the recordings and plans go. A folder the demo made before is replaced; any other
        non-empty folder is refused.
    rig : str or path
        A simulated rig profile (default the bundled ``sim``).
    progress : callable, optional
        Called with a message at each step.

    Returns
    -------
    Report
    """
    import numpy as np


    if not rigs.load(rig).get("rig", {}).get("simulated"):
        raise ReportError(f"rig {rig}: the demo runs on a simulated rig only ([rig] simulated = true)")
    work, t0 = Path(work), time.monotonic()
    out = pdf_path(out)    # before the minute of recordings, not after

    def step(msg):
        if progress is not None:
            progress(f"[{time.monotonic() - t0:5.1f} s] {msg}")

    _prepare(work)
    runs = []
    for i in range(1, 6):
        step(f"free-vibration recording {i}/5 on the simulated rig")
        runs.append(_recorded(step, work / f"fv{i}", rig=rig, duration_s=3.5, sag_m=0.09))
    step("plans of the original and the compensated strategies (olident.model, newton forcing)")
    plans = work / "plans"
    setup = coupled.Setup(forcing="newton")
    for name in ("original", "adjust1", "adjust2"):
        r = coupled.simulate(setup, coupled.build(setup, name))
        k = max(1, int(round(0.005 / setup.dt)))
        write_csv(plans / f"{name}.csv", {"t_s": r.t[::k], "theta2_deg": np.degrees(r.theta2[::k]),
                                          "theta3_deg": np.degrees(r.theta3[::k])})
    trials = []
    for name in ("original", "adjust1", "adjust2"):
        step(f"trajectory trial: {name}")
        trials.append(_recorded(step, work / f"trial-{name}", rig=rig, experiment="trajectory", duration_s=6.5,
                                plan=plans / f"{name}.csv", desired_from=plans / "original.csv", strategy=name,
                                plan_start_s=1.0))
    step("fit, simulate, analyze and the report")
    rep = report(runs + trials, out)
    step(f"done: {', '.join(rep.sections)}")
    return rep
