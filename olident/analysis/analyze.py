"""``olident.analyze``: trajectory trials against the desired path and the model, as one result."""
from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from olident import constants as C
from olident._version import __version__
from olident.analysis.tables import analyze_trial, summarize
from olident.analysis.trial import load_trial
from olident.common.checks import positive
from olident.common.deprecation import RenamedReport
from olident.common.figures import new_figure, save
from olident.common.jsonsafe import json_text, plain
from olident.errors import AnalysisError, ParameterError
from olident.io.recording import output_folder, write_csv
from olident.io.schemas import ANALYZE, loaded, result_document
from olident.model.forcing import MODELS as FORCING_MODELS
from olident.model.params import Line
from olident.model.simulate import line_of

METRICS = (("max_mm", "max |e| mm"), ("mean_mm", "mean |e| mm"), ("rmse_mm", "RMSE mm"),
           ("velocity_change_mm_s", "Δv mm/s"))


@dataclass(frozen=True)
class Analysis(RenamedReport):
    """Trials analysed: what ``analyze`` returns.

    Attributes
    ----------
    line : Line
        The line the model predictions were made with.
    line_source : str
        Where it came from (``paper``, ``fit``, a path, ``arguments``).
    forcing : str
        The model's forcing (``newton`` or ``paper``).
    trials : list of dict
        Per trial: its error metrics, the model's, the base motion, the error budget and the
        alignment counts; ``series`` holds the aligned time series (mm, deg), absent from an
        Analysis loaded by ``from_json``.
    strategies, improvement : dict
        Per strategy, the metrics over its trials (mean ± sd), and each strategy's improvement
        over the original, measured and modelled (Tables 3 and 4).
    """
    line: Line
    line_source: str
    forcing: str
    trials: list
    strategies: dict
    improvement: dict

    def summary(self) -> dict:
        """The ``olident.analyze/1`` document ``olident analyze --json`` prints (no series)."""
        return plain({"schema": ANALYZE, "olident_version": __version__,
                      "line": {"k": self.line.k, "c": self.line.c, "mass": self.line.mass,
                               "source": self.line_source},
                      "forcing": self.forcing,
                      "trials": [{k: v for k, v in r.items() if k != "series"} for r in self.trials],
                      "strategies": self.strategies, "improvement": self.improvement})

    def to_json(self, indent: int | None = None) -> str:
        """The result as JSON text, for a notebook to keep and ``from_json`` to load.

        Returns
        -------
        str
            The ``olident.analyze/1`` document of ``summary`` (the trials' time series left out).
        """
        return json_text(self.summary(), indent)

    @classmethod
    def from_json(cls, doc) -> Analysis:
        """An Analysis from what ``to_json`` (or ``olident analyze --json``) wrote.

        Parameters
        ----------
        doc : dict or str
            An ``olident.analyze/1`` document, parsed or as JSON text.

        Returns
        -------
        Analysis
            Its ``summary`` and ``text_report`` are those of the saved result; its trials hold no
            ``series``, so ``plot`` and ``write`` raise ``AnalysisError``.

        Raises
        ------
        AnalysisError
            The document is not a complete ``olident.analyze/1`` one.
        """
        doc = result_document(doc, ANALYZE, AnalysisError, "Analysis")
        ln = doc.get("line")
        return loaded(lambda: cls(Line(ln["k"], ln["c"], ln["mass"]), ln["source"], doc["forcing"],
                                  [dict(t) for t in doc["trials"]], dict(doc["strategies"]),
                                  dict(doc["improvement"])), AnalysisError, "Analysis", ANALYZE)

    def text_report(self) -> str:
        """Tables 3 and 4 and the error budget, as ``olident analyze`` prints them.

        Returns
        -------
        str
        """
        return format_tables(self.summary())

    def _series(self, what: str) -> None:
        if any("series" not in r for r in self.trials):
            raise AnalysisError(f"this Analysis was loaded from JSON (Analysis.from_json), which keeps no time "
                                f"series: run olident.analyze on the Recordings again to {what}")

    def plot(self, ax=None):
        """End trajectories (measured, model, desired); on a new figure also the base motion.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        AnalysisError
            The Analysis was loaded from JSON and holds no time series.
        """
        self._series("plot it")
        fig = ax.figure if ax is not None else new_figure((9, 7))
        axes = [ax] if ax is not None else fig.subplots(2, 1, sharex=True)
        for i, r in enumerate(self.trials):
            name = Path(r["recording"]).name
            name = name if len(name) <= 40 else name[:19] + "…" + name[-19:]   # a legend cannot wrap
            s = r["series"]
            axes[0].plot(s["tau_s"], s["y_measured_mm"], color=f"C{i}", lw=1, label=f"{name} measured")
            axes[0].plot(s["tau_s"], s["y_model_mm"], color=f"C{i}", lw=1, ls="--")
            if len(axes) > 1:
                axes[1].plot(s["tau_s"], s["base_measured_mm"], color=f"C{i}", lw=1, label=name)
                axes[1].plot(s["tau_s"], s["base_model_mm"], color=f"C{i}", lw=1, ls="--")
        if self.trials:
            s0 = self.trials[0]["series"]
            axes[0].plot(s0["tau_s"], s0["y_desired_mm"], "k:", lw=1.5, label="desired")
        axes[0].set_ylabel("end Y [mm]")
        axes[0].set_title("end trajectories: measured (solid), model (dashed), desired (dotted)", fontsize=10)
        axes[0].legend(fontsize=7)
        if len(axes) > 1:
            axes[1].set_ylabel("base motion [mm]")
            axes[1].set_title("base motion: measured (rebuilt − laser, solid) vs the model's y0 (dashed)", fontsize=10)
        axes[-1].set_xlabel("time since the plan started [s]")
        return fig

    def write(self, out: str | Path) -> Path:
        """The aligned series of each trial (CSV) and the trajectories figure, into folder ``out``."""
        self._series("write it")
        out = output_folder(out, AnalysisError)
        for r in self.trials:
            write_csv(out / f"{Path(r['recording']).name}.csv", r["series"])
        save(self.plot(), out / "trajectories.png")
        return out

    def _repr_html_(self) -> str:
        head = "".join(f"<th>{html.escape(h)}</th>" for _, h in METRICS)
        rows = "".join(f"<tr><td>{html.escape(Path(t['recording']).name)}</td><td>{html.escape(t['strategy'])}</td>"
                       + "".join(f"<td>{t['error'][k]:.2f}</td>" for k, _ in METRICS) + "</tr>" for t in self.trials)
        return f"<table><tr><th>trial</th><th>strategy</th>{head}</tr>{rows}</table>"


def analyze(recordings: Iterable, *, line=None, k_N_m: float | None = None, c_Ns_m: float | None = None,
            mass_kg: float | None = None, forcing: str = "newton") -> Analysis:
    """Rebuild the end position of trajectory trials and compare it with the desired path and the model.

    Parameters
    ----------
    recordings : iterable of path
        Trajectory Recording folders (from ``olident record --experiment trajectory``).
    line : Line, FitResult, FitSet, dict or path, optional
        The line for the model's prediction (as for ``simulate``); default the paper's.
    k_N_m, c_Ns_m, mass_kg : float, optional
        Override the line's stiffness [N/m], damping [N·s/m] and mass [kg].
    forcing : {"newton", "paper"}
        The model's force on the line.

    Returns
    -------
    Analysis

    Raises
    ------
    AnalysisError
        A trial cannot be read or aligned (the message names it).
    """

    if forcing not in FORCING_MODELS:
        raise ParameterError(f"forcing must be one of {', '.join(FORCING_MODELS)}, not {forcing!r}")
    recordings = [Path(recordings)] if isinstance(recordings, (str, Path)) else [Path(r) for r in recordings]
    if not recordings:
        raise ParameterError("recordings: give at least one trajectory Recording")
    chosen = {"k": C.PAPER_K_N_M, "c": C.PAPER_C_NS_M, "mass": C.PAPER_MASS_KG, "source": "paper"}
    from_line = line_of(line)
    if from_line:
        chosen = from_line
    for name, key, v in (("k_N_m", "k", k_N_m), ("c_Ns_m", "c", c_Ns_m), ("mass_kg", "mass", mass_kg)):
        if v is not None:
            chosen[key] = float(positive(name, v))
            chosen["source"] = "arguments"
    L = Line(chosen["k"], chosen["c"], chosen["mass"])
    results = [analyze_trial(load_trial(rec), L, forcing) for rec in recordings]
    strategies, improvements = summarize(results)
    return Analysis(L, str(chosen["source"]), forcing, results, strategies, improvements)


def _pm(s):
    return f"{s['mean']:.2f}" + (f" ± {s['sd']:.2f}" if s["n"] > 1 and s["sd"] is not None and np.isfinite(s["sd"]) else "")


def format_tables(doc) -> str:
    """Tables 3 and 4 of an ``olident.analyze/1`` document."""
    lines = ["Table 3 — measured end error against the desired path (Y, over the planned motion)", ""]
    head = f"{'trial':<28}{'strategy':<10}" + "".join(f"{h:>14}" for _, h in METRICS)
    lines.append(head)
    for t in doc["trials"]:
        lines.append(f"{Path(t['recording']).name:<28}{t['strategy']:<10}"
                     + "".join(f"{t['error'][k]:>14.2f}" for k, _ in METRICS))
    lines += ["", f"{'strategy (mean ± sd)':<38}" + "".join(f"{h:>14}" for _, h in METRICS)]
    for s, v in doc["strategies"].items():
        lines.append(f"{s + ' (' + str(v['trials']) + ')':<38}" + "".join(f"{_pm(v['error'][k]):>14}" for k, _ in METRICS))
    driven = [t for t in doc["trials"] if t.get("tracking")]
    if driven:
        lines += ["", "Joint tracking (measured − commanded, over the planned motion) beside the end error", "",
                  f"{'trial':<28}{'end mean |e| mm':>16}{'θ2 max °':>10}{'θ2 rms °':>10}{'θ3 max °':>10}"
                  f"{'θ3 rms °':>10}{'servo at end mm':>17}"]
        for t in driven:
            tr = t["tracking"]
            lines.append(f"{Path(t['recording']).name:<28}{t['error']['mean_mm']:>16.2f}"
                         f"{tr['theta2']['max_abs_deg']:>10.3f}{tr['theta2']['rms_deg']:>10.3f}"
                         f"{tr['theta3']['max_abs_deg']:>10.3f}{tr['theta3']['rms_deg']:>10.3f}"
                         f"{tr['end_mm']['mean_abs']:>17.2f}")
    lines += ["", f"Table 4 — model ({doc['forcing']} forcing, k = {doc['line']['k']:.0f} N/m) vs experiment, mean |e| "
              "and RMSE in mm", "", f"{'strategy':<12}{'model mean':>12}{'exp. mean':>12}{'model RMSE':>12}{'exp. RMSE':>12}"]
    for s, v in doc["strategies"].items():
        lines.append(f"{s:<12}{v['model_error']['mean_mm']['mean']:>12.2f}{v['error']['mean_mm']['mean']:>12.2f}"
                     f"{v['model_error']['rmse_mm']['mean']:>12.2f}{v['error']['rmse_mm']['mean']:>12.2f}")
    if doc["improvement"]:
        lines.append("")
        for s, v in doc["improvement"].items():
            e, m = v["error"], v["model_error"]
            lines.append(f"{s}: mean error {e['ratio']:.2f}× smaller than the original ({e['reduction_pct']:.2f} % "
                         f"reduction); the model predicts {m['ratio']:.2f}× ({m['reduction_pct']:.2f} %)")
    lines.append("\nbudget (mean |part|, mm): " + "; ".join(
        f"{Path(t['recording']).name}: " + ", ".join(f"{k} {v:.2f}" for k, v in t["budget_mean_abs_mm"].items()
                                                    if k != "closure_mm") for t in doc["trials"]))
    return "\n".join(lines)
