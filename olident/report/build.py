"""Assemble the report: gather the stages (from JSON files, or computed from Recordings on the fly)
and write one PDF with matplotlib. ``report`` is ``olident.report``.

Why matplotlib alone: the figures are matplotlib's already, its PDF backend embeds TrueType
(Type 42) fonts so the text and the monospaced tables are real, extractable text, DejaVu renders
the Greek letters and units, and with a fixed creation date the output is byte-identical for
identical inputs. A layout engine (ReportLab, fpdf2) would add a dependency for prettier tables only.
"""
from __future__ import annotations

import hashlib
import html
import json
import os
import platform
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .. import __version__
from .. import constants as C
from ..errors import OlidentError, ReportError

LINES_PER_PAGE = 62




def _sha(path: Path) -> str:
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def gather(inputs: list[Path], forcing_models=("paper", "newton")) -> dict:
    """Classify the inputs and compute the missing stages."""
    from ..fitting import fit
    from ..identify import aggregate
    from ..analysis.analyze import analyze_trial, summarize
    from ..analysis.trial import AnalysisError, load_trial
    from ..model import coupled
    from ..model.params import Line
    from ..recording import InputError, read_run_json

    fits, fit_results, trials, sims, sim_runs, analyses, listing = [], [], [], {}, {}, None, []
    for p in inputs:
        if not p.exists():
            raise ReportError(f"{p}: no such file or folder")
        entry = {"input": str(p), "sha256_16": _sha(p)}
        listing.append(entry)
        if p.is_dir() or p.suffix.lower() in (".csv", ".txt", ".tsv"):
            kind = None
            if p.is_dir():
                try:
                    run = read_run_json(p)
                except InputError as exc:
                    raise ReportError(str(exc)) from None
                kind = (run.get("experiment") or {}).get("kind")
                entry.update({"rig": (run.get("rig") or {}).get("name"), "start_utc": run.get("start_utc"),
                              "status": run.get("status"), "kind": kind})
            if kind == "trajectory":
                trials.append(p)
                continue
            try:
                res = fit(str(p), mass_kg=C.PAPER_MASS_KG if not p.is_dir() else None)
            except OlidentError as exc:
                raise ReportError(str(exc) if str(exc).startswith(str(p)) else f"{p}: {exc}") from None
            fits.append(res.summary())
            fit_results.append(res)
        else:
            try:
                doc = json.loads(p.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise ReportError(f"{p}: not JSON ({exc})") from None
            docs = doc if isinstance(doc, list) else [doc]
            schema = docs[0].get("schema") if docs and isinstance(docs[0], dict) else None
            if schema == "olident.fit/1":
                fits += [d for d in docs if d.get("kind") != "aggregate"]
            elif schema == "olident.simulate/1":
                sims[doc["forcing"]] = doc
            elif schema == "olident.analyze/1":
                analyses = doc
            else:
                raise ReportError(f"{p}: not the JSON of olident fit, simulate or analyze (schema {schema!r})")
    runs = [d for d in fits if d.get("kind") == "run"]
    agg = None
    if fit_results and len(fit_results) > 1:
        agg = aggregate(fit_results, runs[0].get("mass_kg"))
    elif len(runs) > 1:  # from JSON: aggregate the documented values
        agg = {}
        for name in runs[0]["params"]:
            v = np.array([r["params"][name]["value"] for r in runs if name in r["params"]])
            from scipy import stats
            half = stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size)
            agg[name] = {"value": float(v.mean()), "sd": float(v.std(ddof=1)), "ci95": [v.mean() - half, v.mean() + half],
                         "unit": runs[0]["params"][name]["unit"], "n": int(v.size)}
    line = Line()
    if agg and "k" in agg:
        line = Line(agg["k"]["value"], agg["c"]["value"], runs[0].get("mass_kg") or C.PAPER_MASS_KG)
    elif runs and "k" in runs[0]["params"]:
        line = Line(runs[0]["params"]["k"]["value"], runs[0]["params"]["c"]["value"],
                    runs[0].get("mass_kg") or C.PAPER_MASS_KG)
    for model in forcing_models:
        if model not in sims:
            setup = coupled.Setup(line=line, forcing=model)
            sim_runs[model] = {n: coupled.run_strategy(setup, n) for n in coupled.STRATEGIES}
            sims[model] = {"schema": "olident.simulate/1", "forcing": model,
                           "line": {"k": line.k, "c": line.c, "mass": line.mass, "omega_n": line.omega_n, "zeta": line.zeta},
                           "strategies": {n: r.metrics for n, r in sim_runs[model].items()}}
    if trials and analyses is None:
        try:
            results = [analyze_trial(load_trial(t), line) for t in trials]
        except AnalysisError as exc:
            raise ReportError(str(exc)) from None
        strategies, imp = summarize(results)
        analyses = {"schema": "olident.analyze/1", "trials": [{k: v for k, v in r.items() if k != "series"} for r in results],
                    "strategies": strategies, "improvement": imp, "_series": results}
    return {"inputs": listing, "fits": runs, "aggregate": agg, "fit_results": fit_results, "line": line,
            "simulations": sims, "simulation_runs": sim_runs, "analysis": analyses}


def _creation_date() -> datetime:
    epoch = int(os.environ.get("SOURCE_DATE_EPOCH", "0"))  # fixed: identical inputs, identical bytes
    return datetime.fromtimestamp(epoch, tz=timezone.utc)


def _page(figsize=(8.27, 11.69)):
    from matplotlib.figure import Figure
    return Figure(figsize=figsize)


def _text_page(pdf, title: str, lines: list[str]):
    for start in range(0, max(len(lines), 1), LINES_PER_PAGE):
        fig = _page()
        fig.text(0.06, 0.965, title, fontsize=13, weight="bold", va="top")
        fig.text(0.06, 0.93, "\n".join(lines[start:start + LINES_PER_PAGE]), fontsize=7.2, family="DejaVu Sans Mono",
                 va="top")
        pdf.savefig(fig)


def write_pdf(data: dict, out: Path) -> dict:
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages

    from ..identify.result import format_pm
    from ..plots import fit_figure

    out.parent.mkdir(parents=True, exist_ok=True)
    sections = []
    # TrueType fonts (the text stays text), only for this document: a notebook's settings are left alone
    with matplotlib.rc_context({"pdf.fonttype": 42, "svg.hashsalt": "olident"}), PdfPages(out, metadata={"Title": "olident report", "Creator": f"olident {__version__}",
                                 "CreationDate": _creation_date(), "ModDate": _creation_date()}) as pdf:
        # title page
        import lmfit
        import scipy
        lines = [f"olident {__version__} — Python {platform.python_version()}, numpy {np.__version__}, "
                 f"scipy {scipy.__version__}, lmfit {lmfit.__version__}, matplotlib {matplotlib.__version__}", "",
                 "Inputs (sha256, first 16 hex digits):"]
        lines += [f"  {i['sha256_16']}  {i['input']}" for i in data["inputs"]]
        rigs = sorted({i["rig"] for i in data["inputs"] if i.get("rig")})
        dates = sorted(i["start_utc"] for i in data["inputs"] if i.get("start_utc"))
        lines += ["", "Rig: " + (", ".join(rigs) if rigs else "not stated by the inputs (plain CSV or JSON)"),
                  "Recorded: " + (f"{dates[0]} … {dates[-1]} (UTC)" if dates else "no Recording among the inputs")]
        _text_page(pdf, "olident report: overhead-line robot experiment", lines)
        sections.append("title")

        # identification
        fits, agg = data["fits"], data["aggregate"]
        lines = []
        if not fits:
            lines.append(f"No free-vibration input: the line below is the paper's (k = {C.PAPER_K_N_M:g} N/m, "
                         f"c = {C.PAPER_C_NS_M:g} N·s/m).")
        for d in fits:
            p = d["params"]
            lines.append(f"{Path(d['input']).name}: window {d['window']['start_s']:.3f}–{d['window']['end_s']:.3f} s, "
                         f"SNR {d['snr_db']:.1f} dB")
            for name in ("omega_n", "f_n", "zeta", "k", "c"):
                if name in p:
                    bound = d["crlb"].get(name)
                    lines.append(f"    {name:<8} {format_pm(p[name]['value'], p[name]['stderr']):>24} {p[name]['unit']:<6}"
                                 + (f"  CRLB {bound:.3g}" if bound else ""))
            for w in d["warnings"]:
                lines.append(f"    ! {w}")
        if agg:
            lines += ["", f"Aggregate over {len(fits)} runs (mean, sd, 95 % interval):"]
            for name in ("omega_n", "f_n", "zeta", "k", "c"):
                if name in agg:
                    a = agg[name]
                    lines.append(f"    {name:<8} {a['value']:.6g} sd {a['sd']:.3g}  95 % [{a['ci95'][0]:.6g}, "
                                 f"{a['ci95'][1]:.6g}] {a['unit']}")
            if "k" in agg and fits and fits[0].get("mass_kg"):
                m = fits[0]["mass_kg"]
                lines += ["", f"Consistency (docs/model.md §1): with a {C.PAPER_SAG_M:g} m sag, "
                          f"m·g/sag = {m * C.G / C.PAPER_SAG_M:.0f} N/m "
                          f"against the dynamic k = {agg['k']['value']:.0f} N/m: the line stiffens as it deflects."]
        _text_page(pdf, "1. Identification of the line", lines)
        sections.append("identification")
        for res, d in list(zip(data["fit_results"], fits))[:2]:
            fig = fit_figure(res, Path(d["input"]).name)   # vector graphics, not a picture of one
            fig.set_size_inches(8.27, 9)
            pdf.savefig(fig)

        amp = [(Path(d["input"]).name, d.get("amplitude_dependence") or {}) for d in fits]
        amp = [(n, a) for n, a in amp if len(a.get("windows", [])) >= 2]
        if amp:
            fig = _page((8.27, 8))
            fig.set_layout_engine("constrained")
            ax = fig.subplots(2, 1)
            for i, (name, a) in enumerate(amp):
                w = a["windows"]
                A = [x["amplitude"] for x in w]
                ax[0].errorbar(A, [x["zeta"] for x in w], [x["zeta_stderr"] for x in w], fmt="o-", ms=3, color=f"C{i}",
                               label=name)
                ax[1].errorbar(A, [x["omega_n"] for x in w], [x["omega_n_stderr"] for x in w], fmt="o-", ms=3,
                               color=f"C{i}")
            ax[0].set_ylabel("ζ")
            ax[1].set_ylabel("ωn [rad/s]")
            ax[1].set_xlabel(f"envelope amplitude [{amp[0][1].get('unit', '')}]")
            ax[0].set_title("ζ and ωn against amplitude (sliding windows): a linear line is flat", fontsize=10)
            ax[0].legend(fontsize=7)
            pdf.savefig(fig)
        # model
        lines = []
        for model, doc in data["simulations"].items():
            ln = doc["line"]
            lines += [f"{model} forcing — k = {ln['k']:.1f} N/m, c = {ln['c']:.3g} N·s/m, ωn = {ln['omega_n']:.3f} rad/s, "
                      f"ζ = {ln['zeta']:.4f}", f"  {'strategy':<10}{'peak f0 N':>12}{'min y0 mm':>12}{'p2p y0 mm':>12}"
                      f"{'residual mm':>13}{'e mean mm':>11}{'e RMSE mm':>11}"]
            for name, m in doc["strategies"].items():
                e = m["end_error"]
                lines.append(f"  {name:<10}{m['f0_peak_N']:>12.4g}{m['y0_min_mm']:>12.4g}{m['y0_p2p_mm']:>12.4g}"
                             f"{m['residual_mm']:>13.4g}{e['mean_mm']:>11.4g}{e['rmse_mm']:>11.4g}")
            lines.append("")
        _text_page(pdf, "2. The rigid–flexible coupled model", lines)
        sections.append("model")
        from ..model import coupled
        fig = _page((8.27, 10))
        fig.set_layout_engine("constrained")
        ax = fig.subplots(len(data["simulations"]), 1, squeeze=False)
        for row, model in enumerate(data["simulations"]):
            setup = coupled.Setup(line=data["line"], forcing=model)
            computed = data["simulation_runs"].get(model, {})  # stages given as JSON carry no series
            for i, name in enumerate(("original", "adjust1", "adjust2", "zv")):
                r = computed.get(name) or coupled.simulate(setup, coupled.build(setup, name))
                if i == 0:
                    ax[row, 0].plot(r.t, 1e3 * r.y_rigid, "k:", lw=1.2, label="original, rigid line (desired)")
                ax[row, 0].plot(r.t, 1e3 * r.y_flex, color=f"C{i}", lw=1, label=f"{name}, flexible line")
            ax[row, 0].set_title(f"end effector Y, rigid vs flexible ({model} forcing)", fontsize=10)
            ax[row, 0].set_ylabel("y [mm]")
            ax[row, 0].legend(fontsize=7)
        ax[-1, 0].set_xlabel("time [s]")
        pdf.savefig(fig)

        # experiment
        an = data["analysis"]
        lines = []
        if an is None:
            lines.append("No trajectory trial among the inputs: the experiment section is empty "
                         "(record one with `olident record --experiment trajectory`).")
        else:
            lines += ["Table 3 — end error against the desired path (mm, mm/s)",
                      f"  {'trial':<22}{'strategy':<10}{'max':>9}{'mean':>9}{'RMSE':>9}{'Δv':>9}"]
            for t in an["trials"]:
                e = t["error"]
                lines.append(f"  {Path(t['recording']).name:<22}{t['strategy']:<10}{e['max_mm']:>9.2f}{e['mean_mm']:>9.2f}"
                             f"{e['rmse_mm']:>9.2f}{e['velocity_change_mm_s']:>9.2f}")
            lines += ["", "Table 4 — model vs experiment (mean |e|, RMSE; mm)"]
            for s, v in an["strategies"].items():
                lines.append(f"  {s:<10} model {v['model_error']['mean_mm']['mean']:.2f} / {v['model_error']['rmse_mm']['mean']:.2f}"
                             f"   experiment {v['error']['mean_mm']['mean']:.2f} / {v['error']['rmse_mm']['mean']:.2f}")
            lines.append("")
            for s, v in an["improvement"].items():
                lines.append(f"  {s}: {v['error']['ratio']:.2f}× ({v['error']['reduction_pct']:.2f} %), model "
                             f"{v['model_error']['ratio']:.2f}×")
            lines += ["", "Error budget (mean |part|, mm):"]
            for t in an["trials"]:
                lines.append(f"  {Path(t['recording']).name:<22}" + ", ".join(
                    f"{k} {v:.2f}" for k, v in t["budget_mean_abs_mm"].items() if k != "closure_mm"))
        _text_page(pdf, "3. The experiment", lines)
        sections.append("experiment")
        if an is not None and an.get("_series"):
            fig = _page()
            ax = fig.subplots(2, 1)
            for i, r in enumerate(an["_series"]):
                s = r["series"]
                ax[0].plot(s["tau_s"], s["y_measured_mm"], color=f"C{i}", lw=0.8, label=Path(r["recording"]).name)
                ax[1].plot(s["tau_s"], s["base_measured_mm"], color=f"C{i}", lw=0.8)
                ax[1].plot(s["tau_s"], s["base_model_mm"], color=f"C{i}", lw=0.8, ls="--")
            ax[0].plot(s["tau_s"], s["y_desired_mm"], "k:", label="desired")
            ax[0].set_ylabel("end Y [mm]")
            ax[0].legend(fontsize=6)
            ax[1].set_ylabel("base motion [mm] (dashed: model y0)")
            ax[1].set_xlabel("time since the plan started [s]")
            pdf.savefig(fig)

        # appendix
        cfg = {"line": {"k": data["line"].k, "c": data["line"].c, "mass": data["line"].mass},
               "inputs": data["inputs"], "forcing_models": list(data["simulations"])}
        _text_page(pdf, "Appendix: configuration", json.dumps(cfg, indent=2, ensure_ascii=False).splitlines())
        sections.append("appendix")
    return {"sections": sections, "pdf": str(out)}


@dataclass(frozen=True)
class Report:
    """A written PDF report: what ``report`` returns.

    Attributes
    ----------
    path : Path
        The PDF.
    sections : list of str
        The sections it holds.
    inputs : list of dict
        Each input with its hash (sha256, first 16 hex digits) and, for a Recording, its rig and date.
    """
    path: Path
    sections: list
    inputs: list = field(default_factory=list)
    data: dict = field(default_factory=dict, repr=False, compare=False)

    def summary(self) -> dict:
        """The PDF's path, its sections and its inputs, as plain data."""
        return {"pdf": str(self.path), "sections": list(self.sections), "inputs": list(self.inputs)}

    def report(self) -> str:
        """A few lines naming the PDF, its sections and inputs."""
        lines = [f"olident report — {self.path}: {', '.join(self.sections)}"]
        lines += [f"  {i['sha256_16']}  {i['input']}" for i in self.inputs]
        return "\n".join(lines)

    def plot(self, ax=None):
        """The model's end trajectories for the report's line (its model section's figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..simulation import simulate
        line = self.data.get("line")
        return simulate(strategies=("original", "adjust1", "adjust2"), line=line, forcing="newton").plot(ax)

    def _repr_html_(self) -> str:
        return "<pre>" + html.escape(self.report()) + "</pre>"


def report(inputs, out: str | Path = "report.pdf") -> Report:
    """Write one PDF from Recordings (free-vibration or trajectory) and stage JSON documents.

    Parameters
    ----------
    inputs : iterable of path
        Recording folders, CSV records, and the JSON of ``olident fit``, ``simulate`` and ``analyze``;
        stages missing among them are computed.
    out : path
        The PDF to write (its folder is created).

    Returns
    -------
    Report

    Raises
    ------
    ReportError
        An input is missing or of no known kind.
    """
    inputs = [Path(p) for p in inputs]
    if not inputs:
        from ..errors import ParameterError
        raise ParameterError("inputs: give at least one Recording, CSV or stage JSON")
    out = Path(out)
    if out.is_dir():
        raise ReportError(f"{out} is a folder; give the PDF's file name (e.g. {out / 'report.pdf'})")
    if out.suffix.lower() != ".pdf":
        raise ReportError(f"{out}: the report is a PDF; give a name ending in .pdf")
    data = gather(inputs)
    try:
        info = write_pdf(data, out)
    except OSError as exc:
        raise ReportError(f"{out}: cannot write the PDF ({exc.strerror or exc})") from None
    return Report(Path(out), info["sections"], data["inputs"], data)
