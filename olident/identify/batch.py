"""Fitting many records at once: worker processes on this machine, or a Dask cluster.

Both run ``fitting.fit_one`` per record, the same function the one-process path runs, so a
record's result does not depend on where it was fitted. Results are put back in input order.
"""
from __future__ import annotations

import os
import re

from olident.common.figures import new_figure
from olident.common.workers import default_jobs  # noqa: F401 - re-exported: batch.default_jobs
from olident.errors import InputError, ParameterError, shown
from olident.identify.aggregation import aggregate
from olident.identify.fit import fit_one
from olident.io.inputs import expand_inputs  # noqa: F401 - re-exported: batch.expand_inputs
from olident.io.recording import read_run_json


def in_processes(jobs: int, sources, labels, options, progress, on_result=None) -> list:
    """Each record in one of ``jobs`` worker processes (joblib's loky: workers that never re-run the
    caller's script, unlike multiprocessing's spawn and forkserver, and that stay up for the next
    batch); a worker reads the record itself (only its path is sent), at most 2 × jobs records are
    dispatched ahead, so memory stays bounded by the workers. ``on_result(kind, value, label)`` is
    called for each record in input order as its result comes back."""
    from joblib import Parallel, delayed

    out: list = []
    run = Parallel(n_jobs=jobs, backend="loky", return_as="generator", pre_dispatch="2*n_jobs", batch_size=1)
    try:
        for i, result in enumerate(run(delayed(fit_one)(s, lab, options) for s, lab in zip(sources, labels))):
            out.append(result)
            if on_result is not None:
                on_result(result[0], result[1], labels[i])
            if progress is not None:
                progress(i + 1, len(sources), sources[i])
    except Exception as exc:  # noqa: BLE001 - a worker killed (out of memory, a signal): say so per record
        out += [("error", f"{lab}: not fitted: a worker process failed ({type(exc).__name__}: {exc})")
                for lab in labels[len(out):]]
    return out


def on_cluster(address: str, sources, labels, options, progress) -> list:
    """Each record on a worker of the Dask distributed scheduler at ``address``."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ParameterError("scheduler: Dask is not installed; pip install 'olident[cluster]'") from None
    if not isinstance(address, str) or not address.strip():
        raise ParameterError(f"scheduler must be a scheduler address such as tcp://host:8786, not {shown(address)}")
    try:
        client = Client(address, timeout="10s")
    except (OSError, ValueError, TypeError) as exc:   # ValueError: not an address (no port, unknown scheme)
        raise ParameterError(f"scheduler {shown(address)}: cannot connect ({shown(str(exc))}); give the "
                             "scheduler's address, such as tcp://host:8786") from None
    try:
        # pure=False: two identical records are still two tasks, each reported in its place
        futures = [client.submit(fit_one, src, label, options, pure=False) for src, label in zip(sources, labels)]
        index = {f.key: i for i, f in enumerate(futures)}
        out: list = [None] * len(sources)
        done = 0
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                out[i] = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost mid-task
                out[i] = ("error", f"{labels[i]}: the Dask worker fitting it failed ({type(exc).__name__}: {exc})")
            done += 1
            if progress is not None:
                progress(done, len(sources), sources[i])
        return out
    finally:
        client.close()


# -- the table: one row per record, fixed columns ----------------------------------------------------

QUANTITIES = ("omega_n", "zeta", "f_n", "k", "c")
TABLE_COLUMNS = (("input", "signal", "window_start_s", "window_end_s")
                 + tuple(f"{q}{s}" for q in QUANTITIES for s in ("", "_stderr", "_crlb"))
                 + ("snr_db", "n_warnings", "error"))


def table_row(kind: str, value, label: str) -> dict:
    """One input's row: its fit (``kind`` "run", ``value`` the FitResult; SI units: rad/s, 1, Hz,
    N/m, N·s/m), or its error (``kind`` "error", ``value`` the message)."""
    row = dict.fromkeys(TABLE_COLUMNS)
    if kind == "error":
        row["input"], row["error"] = label, value
        return row
    r = value
    row.update(input=r.input, signal=r.signal, window_start_s=r.window.start_s,
               window_end_s=r.window.end_s, snr_db=r.snr_db, n_warnings=len(r.warnings), error="")
    for q in QUANTITIES:
        p = r.params.get(q)
        if p is not None and getattr(p, "determined", True):
            row[q], row[f"{q}_stderr"] = p.value, p.stderr
            row[f"{q}_crlb"] = (r.crlb or {}).get(q)
    return row


def table_rows(fs) -> list[dict]:
    """One row per input, in input order (``table_row`` of each)."""
    order = fs.order or tuple(("run", i) for i in range(len(fs.runs)))
    return [table_row("error", fs.errors[i][1], fs.errors[i][0]) if kind == "error" else
            table_row("run", fs.runs[i], "") for kind, i in order]


class TableWriter:
    """The ``--table`` of a batch, written as its rows arrive: a ``.csv`` row by row (into a hidden
    ``.part`` file that becomes the table when the batch ends, or when it is interrupted, with the
    rows done so far), a ``.parquet`` at the end. The CSV is the one ``write_table`` writes."""

    def __init__(self, path):
        from pathlib import Path

        self.path = Path(path)
        self.ext = self.path.suffix.lower()
        if self.ext not in (".csv", ".parquet"):
            raise ParameterError(f"table: {self.path} must end in .csv or .parquet")
        self.rows: list[dict] = []
        self.n = 0
        self._file = None
        self.part = self.path.with_name(f".{self.path.name}.part")
        if self.ext == ".csv":
            import csv

            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.part.open("w", newline="", encoding="utf-8")
            self._csv = csv.writer(self._file, lineterminator="\n")
            self._csv.writerow(TABLE_COLUMNS)

    def add(self, row: dict) -> None:
        self.n += 1
        if self._file is None:
            self.rows.append(row)
            return
        self._csv.writerow([_cell(c, row.get(c)) for c in TABLE_COLUMNS])
        self._file.flush()     # a row on disk as soon as it is known: a crash keeps the rows done

    def close(self) -> int:
        """The table in its place; returns the rows written."""
        if self._file is None:
            write_table(self.rows, self.path)
            return self.n
        self._file.close()
        self.part.replace(self.path)
        return self.n

    def discard(self) -> None:
        if self._file is not None:
            self._file.close()
            self.part.unlink(missing_ok=True)


def _cell(column: str, v) -> str:
    """A CSV cell as ``write_table``'s pandas writes it: floats by %.10g, none as empty."""
    if v is None or (isinstance(v, float) and v != v):
        return ""
    if column in ("input", "signal", "error"):
        return str(v)
    if column == "n_warnings":
        return str(int(v))
    try:
        return "%.10g" % float(v)
    except (TypeError, ValueError):
        return ""


def write_table(rows: list[dict], path) -> None:
    """``.csv`` or ``.parquet`` by the extension; the columns always TABLE_COLUMNS, in that order."""
    from pathlib import Path

    import pandas as pd

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".csv", ".parquet"):
        raise ParameterError(f"table: {path} must end in .csv or .parquet")
    frame = pd.DataFrame(rows, columns=list(TABLE_COLUMNS))
    for c in TABLE_COLUMNS:
        if c not in ("input", "signal", "error"):
            frame[c] = pd.to_numeric(frame[c], errors="coerce").astype("float64")
    frame["n_warnings"] = frame["n_warnings"].astype("Int64")
    for c in ("input", "signal", "error"):
        frame[c] = frame[c].astype("string")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.part")
    if ext == ".csv":
        frame.to_csv(tmp, index=False, float_format="%.10g")
    else:
        frame.to_parquet(tmp, index=False)
    tmp.replace(path)


# -- groups: by a run.json field or a pattern in the file name ---------------------------------------

def group_key(run_input: str, key: str):
    """The group of one record: a regular expression with a group, searched in the file's name
    (``load(\\d+)kg``), or a run.json field, dotted (``experiment.load_kg``) or bare (searched in
    ``experiment`` then at the top). A number when it reads as one."""
    from pathlib import Path
    if "(" in key:
        m = re.search(key, Path(run_input).name)
        value = None if m is None else (m.group(1) if m.groups() else m.group(0))
    else:
        p = Path(run_input)
        folder = p if p.is_dir() else None
        if folder is None:
            return None
        doc = read_run_json(folder)
        if "." in key:
            value = doc
            for part in key.split("."):
                value = value.get(part) if isinstance(value, dict) else None
        else:
            value = (doc.get("experiment") or {}).get(key, doc.get(key))
    if value is None or isinstance(value, (dict, list)):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def check_group_key(key) -> None:
    """A group key is a run.json field name, or a regular expression with one group (…)."""
    import re
    if not isinstance(key, str) or not key.strip():
        raise ParameterError("group_by must be a run.json field (experiment.load_kg) or a file-name pattern "
                             "with a group ('load(\\d+)kg'), not empty")
    if len(key) > 200 or not key.isprintable():   # a field name or a file-name pattern is a short line
        raise ParameterError(f"group_by must be a run.json field or a file-name pattern of at most 200 printable "
                             f"characters, not {shown(key)}")
    if any(c in key for c in "\\[]*+?{}|^$") or "(" in key or ")" in key:
        try:
            rx = re.compile(key)
        except re.error as exc:
            raise ParameterError(f"group_by: {shown(key)} is not a regular expression ({exc})") from None
        if rx.groups != 1:
            raise ParameterError(f"group_by: the pattern {shown(key)} needs exactly one group in parentheses, the "
                                 "part of the file name that names the group (span(\\d))")


def writable_table(path) -> None:
    """Refuse a table path that cannot be written before any record is fitted."""
    import os
    from pathlib import Path
    path = Path(path)
    if path.suffix.lower() not in (".csv", ".parquet"):
        raise ParameterError(f"table: {path} must end in .csv or .parquet")
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir() or (folder.exists() and not (folder.is_dir() and os.access(folder, os.W_OK))):
        raise ParameterError(f"table: cannot write {path} (not a writable folder, or a folder itself)")
    if not folder.exists() and not os.access(next((p for p in folder.parents if p.exists()), Path(".")), os.W_OK):
        raise ParameterError(f"table: cannot create {folder}")


def groups(fs, key: str) -> dict:
    """Per group: the runs' mean, sd and 95 % interval (as for all runs); for a numeric key also the
    trend of k and ζ (and ωn) against it: a straight line through every run, slope ± standard error."""
    import numpy as np

    check_group_key(key)
    by: dict = {}
    ungrouped = []
    for r in fs.runs:
        v = group_key(r.input, key) if r.input else None
        if v is None:
            ungrouped.append(r.input)
        else:
            by.setdefault(v, []).append(r)
    numeric = bool(by) and all(isinstance(v, float) for v in by)
    keys = sorted(by) if numeric or all(isinstance(v, str) for v in by) else list(by)
    out = {"key": key, "numeric": numeric, "ungrouped": ungrouped, "groups": []}
    for v in keys:
        runs = by[v]
        masses = {r.mass_kg for r in runs}
        mass = masses.pop() if len(masses) == 1 else None
        agg = aggregate(runs, mass, fs.mass_sd_kg)   # one run: its own ±1.96 standard errors
        out["groups"].append({"value": v, "n_runs": len(runs), "inputs": [r.input for r in runs], "params": agg})
    if numeric and len(keys) >= 2:
        out["trend"] = {}
        for q in ("k", "zeta", "omega_n"):
            pts = [(g["value"], r.params[q].value) for g in out["groups"] for r in by[g["value"]] if q in r.params
                   and r.params[q].value is not None]
            if len({x for x, _ in pts}) < 2 or len(pts) < 3:
                continue
            x, y = np.array(pts).T
            sxx = float(np.sum((x - x.mean()) ** 2))
            slope = float(np.sum((x - x.mean()) * (y - y.mean())) / sxx)
            intercept = float(y.mean() - slope * x.mean())
            s2 = float(np.sum((y - intercept - slope * x) ** 2)) / (len(x) - 2)   # least squares, n − 2 dof
            out["trend"][q] = {"slope": slope, "slope_stderr": float(np.sqrt(s2 / sxx)),
                               "intercept": intercept, "unit": fs.runs[0].params[q].unit,
                               "per": "unit of the key"}
    return out


def format_groups(doc: dict) -> str:
    """The per-group table olident fit --group-by prints."""
    lines = [f"groups by {doc['key']} (mean [95 % interval]):",
             f"  {'group':<16}{'runs':>5}{'ωn rad/s':>26}{'ζ':>28}{'k N/m':>26}"]
    for g in doc["groups"]:
        p = g["params"]

        def cell(q, width):
            a = p.get(q)
            if not a or a.get("value") is None:
                return f"{'—':>{width}}"
            lo, hi = a["ci95"]
            return f"{a['value']:.5g} [{lo:.4g}, {hi:.4g}]".rjust(width)
        name = f"{g['value']:g}" if isinstance(g["value"], float) else str(g["value"])
        lines.append(f"  {name:<16}{g['n_runs']:>5}{cell('omega_n', 26)}{cell('zeta', 28)}{cell('k', 26)}")
    for q, t in (doc.get("trend") or {}).items():
        lines.append(f"  trend of {q}: {t['slope']:.4g} ± {t['slope_stderr']:.2g} {t['unit']} per unit of "
                     f"{doc['key']} (straight line through every run)")
    if doc["ungrouped"]:
        lines.append(f"  not grouped (no {doc['key']}): {', '.join(map(str, doc['ungrouped']))}")
    return "\n".join(lines)


def groups_figure(doc: dict):
    """k and ζ of each group (mean, 95 % interval) against a numeric key, with the trend lines."""
    import numpy as np

    fig = new_figure((7, 6))
    axes = fig.subplots(2, 1, sharex=True)
    xs = np.array([g["value"] for g in doc["groups"]], float)
    for ax, q, label in ((axes[0], "k", "k [N/m]"), (axes[1], "zeta", "ζ [1]")):
        pts = [(x, g["params"].get(q)) for x, g in zip(xs, doc["groups"])]
        pts = [(x, a) for x, a in pts if a and a.get("value") is not None]
        if pts:
            x = np.array([p[0] for p in pts])
            v = np.array([p[1]["value"] for p in pts])
            lo = v - np.array([p[1]["ci95"][0] for p in pts])
            hi = np.array([p[1]["ci95"][1] for p in pts]) - v
            ax.errorbar(x, v, [lo, hi], fmt="o", capsize=3, label="group mean, 95 % interval")
        t = (doc.get("trend") or {}).get(q)
        if t:
            grid = np.linspace(xs.min(), xs.max(), 50)
            ax.plot(grid, t["intercept"] + t["slope"] * grid, "k--", lw=1, label="trend (every run)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel(doc["key"])
    return fig
