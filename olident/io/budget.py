"""How many samples a record may hold before olident reads it: checked against what the file
declares, before anything is allocated.

A file's header says how much data follows (an HDF5 dataset's shape, a MAT variable's, a TDMS
channel's value count, a text file's rows, counted before parsing); a hostile or broken one can
declare far more than it holds (a 1.4 KB HDF5 file asking for 10⁹ samples). Each reader asks
``check`` with the declared count first. The budget is the available memory (the least of the
machine's, the container's cgroup limit's and ``ulimit -v``'s) over what a fit keeps per sample
(about 200 bytes: the samples, their uniform copy, filters, residuals), or ``OLIDENT_MAX_SAMPLES``
when set (the command line's ``--max-samples`` sets it, so that worker processes see it too).
"""
from __future__ import annotations

import os

from olident.errors import InputError, ParameterError, shown

BYTES_PER_SAMPLE = 200     # what the fit holds per sample of its record (benchmarks/fit_scale.py: ~175)
FLOOR = 10_000_000         # never below this: a small machine still reads a long record
ENV = "OLIDENT_MAX_SAMPLES"


def _read_int(path: str) -> int | None:
    try:
        with open(path, encoding="ascii") as f:
            raw = f.read().strip()
        return None if raw in ("", "max") else int(raw)
    except (OSError, ValueError):
        return None


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_room() -> int | None:
    """What the process's memory cgroup (a container's limit) has left: v2, else v1; None unlimited."""
    for limit_path, used_path in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                  ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                   "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        limit = _read_int(limit_path)
        if limit is not None and limit < 2 ** 60:      # v1 writes "unlimited" as a huge number
            return max(0, limit - (_read_int(used_path) or 0))
    return None


def _address_space_room() -> int | None:
    """What ``ulimit -v`` (RLIMIT_AS) leaves above the process's present size; None unlimited."""
    try:
        import resource
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft == resource.RLIM_INFINITY:
            return None
        with open("/proc/self/status", encoding="ascii") as f:
            size = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
        return max(0, soft - size)
    except (ImportError, OSError, ValueError, StopIteration):
        return None


def _available_bytes() -> int | None:
    """The least of the machine's available memory, the container's room and the address-space limit's."""
    rooms = [r for r in (_meminfo_available(), _cgroup_room(), _address_space_room()) if r is not None]
    return min(rooms) if rooms else None


def max_samples() -> int:
    """The most samples one record may declare: ``OLIDENT_MAX_SAMPLES``, else from available memory."""
    raw = os.environ.get(ENV, "").strip()
    if raw:
        try:
            n = int(raw) if raw.lstrip("+-").isdigit() else int(float(raw))   # 1e7 too; 400 digits stay exact
        except (ValueError, OverflowError):   # OverflowError: "1e400" is a float's infinity
            raise ParameterError(f"{ENV} must be a whole number of samples, not {shown(raw)}") from None
        if n < 1:
            raise ParameterError(f"{ENV} must be 1 or more, not {n}")
        return n
    avail = _available_bytes()
    return max(FLOOR, (avail or 8 * 2 ** 30) // BYTES_PER_SAMPLE)


def check(label: str, what: str, n: int) -> None:
    """Refuse ``n`` declared samples beyond the budget, naming the input, what declares them and how much."""
    limit = max_samples()
    if n > limit:
        raise InputError(
            f"{label}: {what} declares {n:,} samples ({n * 8 / 2 ** 30:.3g} GiB as 64-bit floats), more than "
            f"the {limit:,} this machine can hold for a fit (the environment variable {ENV}, or "
            f"olident fit --max-samples N, allows more)")
