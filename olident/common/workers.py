"""Worker processes for the batch commands: how many, and started early.

``olident fit`` on many records fits them in joblib's loky workers. Each worker imports the fitting
stage (about a second) before its first record; ``warm_workers`` starts them, and those imports, in
a thread while the command's own process imports the same stage, and joblib then reuses the same
workers for the batch (its executor is shared by every ``Parallel`` with the same settings).
"""
from __future__ import annotations

import importlib
import os
import threading


def default_jobs() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:   # not Linux
        return max(1, os.cpu_count() or 1)


def _warm(module: str) -> int:
    importlib.import_module(module)
    return os.getpid()


def warm_workers(jobs: int, module: str) -> threading.Thread:
    """Start ``jobs`` loky workers importing ``module``, in a thread of this process; join it before
    the batch's own ``Parallel(n_jobs=jobs, backend="loky")``, which then reuses those workers."""
    def run():
        from joblib import Parallel, delayed
        try:
            Parallel(n_jobs=jobs, backend="loky", batch_size=1)(delayed(_warm)(module) for _ in range(jobs))
        except Exception:  # noqa: BLE001 - only a warm-up: the batch starts its workers itself if need be
            pass
    thread = threading.Thread(target=run, name="olident-warm-workers", daemon=True)
    thread.start()
    return thread
