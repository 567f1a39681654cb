"""Many records fitted as one test: olident.fit_many and its FitSet (every run, their aggregate, the JSON and the text). The records are fitted one by one in this process, or by olident.identify.batch in worker processes or on a Dask cluster."""
from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from olident._version import __version__
from olident.common.deprecation import RenamedReport
from olident.common.jsonsafe import json_text
from olident.errors import InputError, ParameterError
from olident.identify.aggregation import aggregate
from olident.identify.batch import in_processes, on_cluster
from olident.identify.fit import check_options, fit_one
from olident.identify.plots import amplitude_figure
from olident.identify.result import FitResult
from olident.identify.text import format_pm, format_runs, format_single
from olident.io.formats import format_of
from olident.io.schemas import FIT, json_data, loaded


@dataclass(frozen=True)
class FitSet(RenamedReport):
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
    _TEXT_METHOD = "fit_report"   # report(), the old name, calls it
    runs: list[FitResult]
    errors: list[tuple[str, str]] = field(default_factory=list)
    aggregate: dict | None = None
    mass_kg: float | None = None
    mass_sd_kg: float = 0.0
    order: tuple = field(default=(), repr=False)   # ("run" | "error", index) in input order

    def documents(self) -> list[dict]:
        """Every input's ``olident.fit/1`` document (a run, or an error) in input order, then the
        aggregate: what ``olident fit --json`` prints for several inputs."""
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
        return {"schema": FIT, "kind": "aggregate", "olident_version": __version__,
                "inputs": [r.input for r in self.runs], "n_runs": len(self.runs), "mass_kg": self.mass_kg,
                "params": self.aggregate}

    def to_json(self, indent: int | None = None) -> str:
        """``documents()`` as a JSON string: a list of ``olident.fit/1`` documents (every run or error
        in input order, then the aggregate); the samples are not in it.

        Returns
        -------
        str
        """
        return json_text(self.documents(), indent)

    @classmethod
    def from_json(cls, docs: "str | bytes | list") -> "FitSet":
        """A FitSet from its ``documents()`` (``to_json()``, or the ``olident fit --json`` list).

        Runs load as ``FitResult.from_json``; ``documents()`` and ``summary()`` of the loaded set
        equal the original's. ``mass_sd_kg`` is taken from the runs (it is not in the aggregate).

        Raises
        ------
        InputError
            Not a list of ``olident.fit/1`` documents.
        """
        docs = json_data(docs, InputError, "FitSet")
        docs = [docs] if isinstance(docs, dict) else docs
        if not isinstance(docs, list) or not docs or not all(isinstance(d, dict) and d.get("schema") == FIT for d in docs):
            raise InputError(f"FitSet.from_json: not a list of {FIT} documents (FitSet.to_json() or "
                             "olident fit --json on several inputs)")
        return loaded(lambda: cls._from_documents(docs), InputError, "FitSet", FIT)

    @classmethod
    def _from_documents(cls, docs: list) -> "FitSet":
        runs, errors, order, agg, mass = [], [], [], None, None
        for d in docs:
            if d.get("kind") == "run":
                runs.append(FitResult.from_json(d))
                order.append(("run", len(runs) - 1))
            elif d.get("kind") == "error":
                errors.append((d["input"], d["error"]))
                order.append(("error", len(errors) - 1))
            elif d.get("kind") == "aggregate":
                agg, mass = d.get("params"), d.get("mass_kg")
        if agg is None:
            masses = {r.mass_kg for r in runs}
            mass = masses.pop() if len(masses) == 1 else None
        sds = {r.mass_sd_kg for r in runs if r.mass_sd_kg is not None}
        return cls(runs, errors, agg, mass, sds.pop() if len(sds) == 1 else 0.0, tuple(order))

    def fit_report(self, errors: bool = True) -> str:
        """The table ``olident fit`` prints for several runs (with ``errors``, the refused inputs after it).

        Returns
        -------
        str
        """
        if len(self.runs) == 1 and not self.errors:
            return format_single(self.runs[0])
        text = format_runs(self.runs, self.aggregate) if self.runs else "no run could be fitted"
        if self.errors and errors:
            text += "\n\nnot fitted:\n" + "\n".join(f"  {e}" for _, e in self.errors)
        return text

    def text_report(self, errors: bool = True) -> str:
        """The same as ``fit_report()``: every result's text is ``text_report()``."""
        return self.fit_report(errors)

    def plot(self, ax=None):
        """ζ and ωn against amplitude for every run (the sliding windows of the amplitude check).

        Returns
        -------
        matplotlib.figure.Figure
        """
        return amplitude_figure(self.runs, ax)

    def _repr_html_(self) -> str:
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


def fit_many(sources: Iterable, *, progress=None, jobs: int = 1, scheduler: str | None = None,
             on_result=None, **options) -> FitSet:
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
    on_result : callable, optional
        Called as ``on_result(kind, value, label)`` for each record in input order as soon as it
        and every record before it are done: ``kind`` "run" with the FitResult, or "error" with
        the message (a table written row by row: ``batch.TableWriter``).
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
        format_of(Path("."), options["fmt"])
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 1024:
        raise ParameterError(f"jobs must be a whole number of worker processes from 1 to 1024, not {jobs!r}")
    labels_ = [str(src) if isinstance(src, (str, Path)) else f"source {i + 1}" for i, src in enumerate(sources)]
    if progress is not None:
        progress(0, len(sources), None)
    if scheduler is not None:
        outcomes = on_cluster(scheduler, sources, labels_, options, progress)
        for (kind, value), label in zip(outcomes, labels_):   # finished in any order: in order here
            if on_result is not None:
                on_result(kind, value, label)
    elif jobs > 1 and len(sources) > 1:
        outcomes = in_processes(min(jobs, len(sources)), sources, labels_, options, progress, on_result)
    else:
        outcomes = []
        for i, (src, label) in enumerate(zip(sources, labels_)):
            outcomes.append(fit_one(src, label, options))
            if on_result is not None:
                on_result(*outcomes[-1], label)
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
