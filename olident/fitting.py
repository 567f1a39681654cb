"""Fitting records: from a file, a Recording folder or arrays to a ``FitResult``.

This is where a record's own knowledge (run.json's load and sag, the reader's warnings) meets the
identification: ``fit`` reads, fits and tags the result with where it came from; ``fit_many``
does that for several records of one test and aggregates them.
"""
from __future__ import annotations

import html
import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .checks import is_number as _number, positive as _positive
from .errors import InputError, OlidentError, ParameterError
from .identify import FitResult, aggregate, identify
from .identify.methods import METHODS
from .recording import Signal, read_signal

log = logging.getLogger(__name__)
OFFSETS = ("auto", "constant")

Source = "str | Path | Signal | tuple[np.ndarray, np.ndarray]"


def check_options(*, mass_kg=None, mass_sd_kg=0.0, sag_m=None, method="nls", modes=1, start_s=None, end_s=None,
                  offset="auto", skip_rows=None) -> None:
    """Refuse option values outside their range, naming the parameter."""
    _positive("mass_kg", mass_kg)
    _positive("sag_m", sag_m)
    if not (_number(mass_sd_kg) and math.isfinite(mass_sd_kg) and mass_sd_kg >= 0):
        raise ParameterError(f"mass_sd_kg must be a finite number, 0 or more, not {mass_sd_kg!r}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if modes not in (1, 2):
        raise ParameterError(f"modes must be 1 or 2, not {modes!r}")
    if offset not in OFFSETS:
        raise ParameterError(f"offset must be one of {', '.join(OFFSETS)}, not {offset!r}")
    if skip_rows is not None and (not isinstance(skip_rows, int) or skip_rows < 0):
        raise ParameterError(f"skip_rows must be 0 or more, not {skip_rows!r}")
    for name, v in (("start_s", start_s), ("end_s", end_s)):
        if v is not None and not (_number(v) and math.isfinite(v)):
            raise ParameterError(f"{name} must be a finite time in seconds, not {v!r}")
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise ParameterError(f"end_s {end_s:g} must be after start_s {start_s:g}")


def one_blas_thread():
    """A fit's matrices are tall and thin (N × a few parameters): BLAS threads only contend, on
    this machine 2–6× slower than one thread (benchmarks/fit_batch.py), worse beside other work."""
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1, user_api="blas")


def _as_signal(source, time, signal, skip_rows, time_unit, unit, fmt=None) -> Signal:
    if isinstance(source, Signal):
        return source
    for name, v in (("time", time), ("signal", signal)):
        if v is not None and not isinstance(v, (str, int)) or isinstance(v, bool):
            raise ParameterError(f"{name} must be a column name or a 0-based index, not {v!r}")
    if isinstance(source, (str, Path)):
        return read_signal(source, time=None if time is None else str(time),
                           signal=None if signal is None else str(signal), skip_rows=skip_rows, time_unit=time_unit,
                           fmt=fmt)
    if isinstance(source, tuple) and len(source) == 2:
        try:
            t, y = (np.asarray(a, dtype=float) for a in source)
        except (TypeError, ValueError):
            raise ParameterError("source: t and y must be numeric arrays") from None
        if t.ndim != 1 or y.shape != t.shape:
            raise ParameterError(f"source: t and y must be 1-D arrays of one length, not {t.shape} and {y.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ParameterError("source: t and y must be finite (no NaN or infinity)")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise ParameterError(f"source: t must increase strictly (sample {i}: {t[i - 1]!r} then {t[i]!r})")
        return Signal("arrays", t, y, "t", "y", unit or "")
    raise ParameterError(f"source must be a path, a Signal or a (t, y) pair of arrays, not {type(source).__name__}")


def fit(source, *, signal: str | None = None, time: str | None = None, time_unit: str | None = None,
        skip_rows: int | None = None, unit: str | None = None, mass_kg: float | None = None,
        mass_sd_kg: float = 0.0, sag_m: float | None = None, method: str = "nls", modes: int = 1,
        start_s: float | None = None, end_s: float | None = None, diagnostics: bool = True,
        hum: bool = True, offset: str = "auto", fmt: str | None = None) -> FitResult:
    """Identify ωn, ζ and, given a mass, k and c of one free decay.

    Parameters
    ----------
    source : str, Path, Signal or (t, y)
        A delimited text file (comma, tab or semicolon, with a header row), a Recording folder, a
        ``Signal`` from ``read``, or two arrays: times [s] and samples.
    signal, time : str, optional
        Column names or 0-based indices (in a Recording ``signal`` may be ``STREAM:COLUMN``).
        Default: ``acc_z_g``, then ``distance_mm``, or the only other column; time ``t_s`` or the first.
    time_unit : str, optional
        Unit of the time column (s, ms, us, ns, min, h) when its header does not name one.
    skip_rows : int, optional
        Preamble lines before the header (found when not given).
    unit : str, optional
        Unit of the samples when ``source`` is arrays.
    mass_kg : float, optional
        The vibrating mass [kg]. Default: the load in the Recording's run.json. Without a mass
        only ωn and ζ are given.
    mass_sd_kg : float
        Standard uncertainty of the mass [kg], propagated into k and c.
    sag_m : float, optional
        Static mid-span sag of the test weight [m], for the static-stiffness check.
    method : {"nls", "logdec", "hilbert", "ode"}
        ``nls`` (default) fits a damped cosine by least squares and reaches the Cramér–Rao bound.
    modes : {1, 2}
        Fit a second mode too with 2.
    start_s, end_s : float, optional
        The fit window on the record's time axis [s]; found automatically when not given.
    diagnostics : bool
        Run the amplitude, start-sweep and second-mode checks.
    hum : bool
        Look for mains hum (50/60 Hz and harmonics) and remove it.
    offset : {"auto", "constant"}
        ``auto`` chooses a polynomial offset for slow drift by F-tests; ``constant`` does not.
    fmt : str, optional
        The file's format (csv, lvm, tdms, mat, hdf5, parquet, feather, wav), overriding its
        extension; see ``olident.readers``.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        The source cannot be read.
    IdentificationError
        The record holds no usable free decay (the message says why).
    ParameterError
        An option is out of range.

    Examples
    --------
    >>> r = olident.fit("data/free-vibration/run1.csv", mass_kg=6.6)      # doctest: +SKIP
    >>> r.summary()["params"]["k"]                                         # doctest: +SKIP
    {'value': 6467.3, 'stderr': 2.8, 'unit': 'N/m'}
    """
    check_options(mass_kg=mass_kg, mass_sd_kg=mass_sd_kg, sag_m=sag_m, method=method, modes=modes,
                  start_s=start_s, end_s=end_s, offset=offset, skip_rows=skip_rows)
    sig = _as_signal(source, time, signal, skip_rows, time_unit, unit, fmt)
    mass = mass_kg if mass_kg is not None else sig.meta.get("mass_kg")
    if mass_kg is None and mass is not None and not (math.isfinite(mass) and mass > 0):
        raise InputError(f"{sig.source}: run.json gives the load as {mass!r} kg, not a positive mass; "
                         "give the mass as mass_kg")
    if sag_m is None and sig.meta.get("sag_m") is not None and not (math.isfinite(sig.meta["sag_m"]) and sig.meta["sag_m"] > 0):
        raise InputError(f"{sig.source}: run.json gives the sag as {sig.meta['sag_m']!r} m, not a positive length; "
                         "give it as sag_m")
    extra_warnings = []
    if mass is None and mass_sd_kg:
        extra_warnings.append("mass_sd_kg given without a mass (mass_kg or run.json's load): k and c are not computed")
    sag = sag_m if sag_m is not None else sig.meta.get("sag_m")
    with one_blas_thread():
        res = identify(sig.t, sig.y, method=method, modes=modes, start_s=start_s, end_s=end_s, mass_kg=mass,
                       mass_sd_kg=mass_sd_kg, sag_m=sag, unit=sig.unit, diagnostics=diagnostics, hum=hum,
                       drift=offset == "auto")
    where = str(source) if isinstance(source, (str, Path)) else (None if sig.source == "arrays" else sig.source)
    return replace(res, input=where, signal=sig.signal_column,
                   time_column=sig.time_column, time_unit=sig.time_unit, mass_kg=mass,
                   mass_sd_kg=mass_sd_kg if mass is not None else None,
                   warnings=tuple(sig.warnings) + tuple(extra_warnings) + tuple(res.warnings))


@dataclass(frozen=True)
class FitSet:
    """Several runs of one test, fitted, and their aggregate: what ``fit_many`` returns.

    Attributes
    ----------
    runs : list of FitResult
        The runs that could be fitted, in input order.
    errors : list of (str, str)
        The inputs that could not, each with the reason.
    aggregate : dict or None
        Per parameter: mean ``value``, ``stderr``, run-to-run ``sd``, Student-t 95 % interval ``ci95``
        and the number of runs ``n`` (None with fewer than two runs).
    mass_kg, mass_sd_kg : float or None
        The mass shared by every run (None when they differ) and its uncertainty.
    """
    runs: list[FitResult]
    errors: list[tuple[str, str]] = field(default_factory=list)
    aggregate: dict | None = None
    mass_kg: float | None = None
    mass_sd_kg: float = 0.0
    order: tuple = field(default=(), repr=False)   # ("run" | "error", index) in input order

    def documents(self) -> list[dict]:
        """Every input's ``olident.fit/1`` document (a run, or an error) in input order, then the
        aggregate: what ``olident fit --json`` prints for several inputs."""
        from .schemas import FIT
        order = self.order or tuple(("run", i) for i in range(len(self.runs))) + \
            tuple(("error", i) for i in range(len(self.errors)))
        docs = [self.runs[i].summary() if kind == "run" else
                {"schema": FIT, "kind": "error", "input": self.errors[i][0], "error": self.errors[i][1]}
                for kind, i in order]
        agg = self._aggregate_doc()
        return docs + ([agg] if agg["params"] is not None else [])

    def summary(self) -> dict:
        """The aggregate as an ``olident.fit/1`` document of kind ``aggregate``, with every run's own
        document under ``runs`` and the refused inputs under ``errors``."""
        return {**self._aggregate_doc(), "runs": [r.summary() for r in self.runs],
                "errors": [{"input": i, "error": e} for i, e in self.errors]}

    def _aggregate_doc(self) -> dict:
        from . import __version__
        from .schemas import FIT
        return {"schema": FIT, "kind": "aggregate", "olident_version": __version__,
                "inputs": [r.input for r in self.runs], "n_runs": len(self.runs), "mass_kg": self.mass_kg,
                "params": self.aggregate}

    def report(self, errors: bool = True) -> str:
        """The table ``olident fit`` prints for several runs (with ``errors``, the refused inputs after it)."""
        from .identify.text import format_runs, format_single
        if len(self.runs) == 1 and not self.errors:
            return format_single(self.runs[0])
        text = format_runs(self.runs, self.aggregate) if self.runs else "no run could be fitted"
        if self.errors and errors:
            text += "\n\nnot fitted:\n" + "\n".join(f"  {e}" for _, e in self.errors)
        return text

    def plot(self, ax=None):
        """ζ and ωn against amplitude for every run (the sliding windows of the amplitude check).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import amplitude_figure
        return amplitude_figure(self.runs, ax)

    def _repr_html_(self) -> str:
        from .identify.result import format_pm
        names = [n for n in ("f_n", "omega_n", "zeta", "k", "c") if self.runs and all(n in r.params for r in self.runs)]
        head = "".join(f"<th>{n} [{html.escape(self.runs[0].params[n].unit)}]</th>" for n in names)
        rows = "".join(
            f"<tr><td>{html.escape(Path(r.input).name if r.input else str(i + 1))}</td>"
            + "".join(f"<td>{html.escape(format_pm(r.params[n].value, r.params[n].stderr))}</td>" for n in names)
            + "</tr>" for i, r in enumerate(self.runs))
        if self.aggregate:
            rows += "<tr><th>mean</th>" + "".join(
                f"<th>{html.escape(format_pm(self.aggregate[n]['value'], self.aggregate[n]['stderr']))}</th>"
                for n in names) + "</tr>"
        errs = "".join(f"<li>{html.escape(i)}: {html.escape(e)}</li>" for i, e in self.errors)
        return f"<table><tr><th>run</th>{head}</tr>{rows}</table>" + (f"<ul>{errs}</ul>" if errs else "")


def _fit_one(src, label: str, options: dict) -> tuple[str, object]:
    """One record: ("run", FitResult) or ("error", message). A module-level function, so that a
    worker process (or a Dask worker) can run it."""
    try:
        return "run", fit(src, **options)
    except OlidentError as exc:
        msg = str(exc)
        return "error", msg if msg.startswith(label) else f"{label}: {msg}"
    except Exception as exc:  # a bug of ours: say so plainly, keep going with the other records
        log.debug("internal error on %s", label, exc_info=True)
        return "error", (f"{label}: internal error ({type(exc).__name__}: {exc}); please report it "
                         "with this input")


def fit_many(sources: Iterable, *, progress=None, jobs: int = 1, scheduler: str | None = None,
             **options) -> FitSet:
    """Fit several records of one test and aggregate them.

    Parameters
    ----------
    sources : iterable of str, Path, Signal or (t, y)
        The records; each as for ``fit``.
    progress : callable, optional
        Called as ``progress(done, n, source)`` as each record is finished (``done`` counts from 1),
        and once as ``progress(0, n, None)`` before the first.
    jobs : int
        Worker processes fitting records at once (1: in this process). Memory is bounded by the
        workers: at most ``2 × jobs`` records are in flight.
    scheduler : str, optional
        The address of a Dask distributed scheduler (``tcp://host:8786``): the records are fitted on
        its workers instead (``pip install 'olident[cluster]'``). Results are the same as locally.
    **options
        Passed to ``fit`` for every record (``mass_kg``, ``method`` …).

    Returns
    -------
    FitSet
        A record that cannot be fitted is listed in ``errors`` with its reason; the others go on.
        Runs and errors keep the input order whatever the order the workers finished in.
    """
    sources = [sources] if isinstance(sources, (str, Path)) else list(sources)
    if not sources:
        raise ParameterError("sources: give at least one record")
    check_options(**{k: v for k, v in options.items() if k in
                     ("mass_kg", "mass_sd_kg", "sag_m", "method", "modes", "start_s", "end_s", "offset", "skip_rows")})
    if options.get("fmt") is not None:   # a wrong format is the caller's error, not each record's
        from .readers import format_of
        format_of(Path("."), options["fmt"])
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 1024:
        raise ParameterError(f"jobs must be a whole number of worker processes from 1 to 1024, not {jobs!r}")
    labels_ = [str(src) if isinstance(src, (str, Path)) else f"source {i + 1}" for i, src in enumerate(sources)]
    if progress is not None:
        progress(0, len(sources), None)
    if scheduler is not None:
        from .batch import on_cluster
        outcomes = on_cluster(scheduler, sources, labels_, options, progress)
    elif jobs > 1 and len(sources) > 1:
        from .batch import in_processes
        outcomes = in_processes(min(jobs, len(sources)), sources, labels_, options, progress)
    else:
        outcomes = []
        for i, (src, label) in enumerate(zip(sources, labels_)):
            outcomes.append(_fit_one(src, label, options))
            if progress is not None:
                progress(i + 1, len(sources), src)
    runs, errors, order = [], [], []
    for (kind, value), label in zip(outcomes, labels_):
        if kind == "run":
            runs.append(value)
            order.append(("run", len(runs) - 1))
        else:
            errors.append((label, value))
            order.append(("error", len(errors) - 1))
    masses = {r.mass_kg for r in runs}
    mass = masses.pop() if len(masses) == 1 else None
    sd = float(options.get("mass_sd_kg", 0.0))
    agg = aggregate(runs, mass, sd) if len(runs) > 1 else None
    return FitSet(runs, errors, agg, mass, sd, tuple(order))


def labels(results: Sequence[FitResult]) -> list[str]:
    """Short names of runs for tables and legends."""
    return [Path(r.input).name if r.input else f"run {i + 1}" for i, r in enumerate(results)]
