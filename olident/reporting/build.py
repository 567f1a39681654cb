"""Assemble the report: gather the stages (``inputs.gather``) and lay them out as a document
(``document.Writer``) with the answer first. ``report`` is ``olident.report``.

Sections: a title page and contents; 1 Summary (the identified line, the strategy table for the
experiment and the model side by side, a verdict per strategy, the warnings that change the
reading); 2 Identification; 3 The coupled model; 4 The experiment; appendix A inputs and the
provenance of every input number; appendix B configuration. A section whose inputs are absent
says what is missing and how to supply it.
"""
from __future__ import annotations

import html
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from olident._version import __version__
from olident.common.deprecation import RenamedReport
from olident.common.jsonsafe import json_text, plain
from olident.errors import ParameterError, ReportError, shown
from olident.identify.plots import fit_figure
from olident.io.schemas import REPORT, loaded, result_document
from olident.model import coupled
from olident.model.simulate import Simulation
from olident.reporting.document import PAPERS, Writer, decimals_for, drawable, kind_of_warning, number, source_date
from olident.reporting.inputs import Gathered, gather

METRIC_COLUMNS = (("max_mm", "max |e|"), ("mean_mm", "mean |e|"), ("rmse_mm", "RMSE"))
PARAMS = (("omega_n", "ωn", "rad/s", 3), ("f_n", "fn", "Hz", 4), ("zeta", "ζ", "1", 5), ("k", "k", "N/m", 1),
          ("c", "c", "N·s/m", 3))


LEGEND_MAX = 10   # more runs than this: coloured by order, no legend


def _name(path) -> str:
    return Path(str(path)).name


def short(name: str, most: int = 40) -> str:
    """A name for a figure's title or legend, where text cannot wrap: long ones lose their middle."""
    return name if len(name) <= most else name[: most // 2 - 1] + "…" + name[-(most // 2 - 1):]


# -- 1 summary -------------------------------------------------------------------------------------

def _line_rows(g: Gathered) -> tuple[list, str]:
    """(rows of the identified-line table, what they are)."""
    agg = g.aggregate or {}
    rows = []
    if agg:
        what = f"mean of {len(g.fits)} runs; 95 % interval mean ± t·sd/√n"
        for key, sym, unit, dec in PARAMS:
            a = agg.get(key)
            if a and a.get("value") is not None:
                dec = decimals_for((a["ci95"][1] - a["ci95"][0]) / 2, dec)
                rows.append([sym, unit, number(a["value"], dec), number(a["ci95"][0], dec), number(a["ci95"][1], dec),
                             str(a.get("n", len(g.fits)))])
            elif key in ("k", "c"):
                rows.append([sym, unit, "—", "—", "—", g.absent.get("k and c", "runs at different masses")])
    elif g.fits:
        d = g.fits[0]
        what = f"one run ({_name(d['input'])}); 95 % interval ± 1.96 standard errors"
        for key, sym, unit, dec in PARAMS:
            p = d["params"].get(key)
            if p and p.get("value") is not None and p.get("stderr") is not None:
                dec = decimals_for(1.96 * p["stderr"], dec)
                rows.append([sym, unit, number(p["value"], dec), number(p["value"] - 1.96 * p["stderr"], dec),
                             number(p["value"] + 1.96 * p["stderr"], dec), "1"])
            elif key in ("k", "c"):
                rows.append([sym, unit, "—", "—", "—", g.absent.get("k and c", "not determined")])
    else:
        return [], ""
    return rows, what


def _amplitude_range(g: Gathered) -> str | None:
    ranges = [d["amplitude_dependence"]["amplitude_range"] for d in g.fits
              if (d.get("amplitude_dependence") or {}).get("amplitude_range")]
    if not ranges:
        return None
    unit = g.fits[0].get("unit") or ""
    return f"{min(r[0] for r in ranges):.3g} to {max(r[1] for r in ranges):.3g} {unit}".strip()


def strategy_rows(an: dict) -> list[list[str]]:
    """The summary's strategy table: experiment and model side by side, as printed (2 decimals)."""
    rows = []
    for s, v in an["strategies"].items():
        imp = an["improvement"].get(s)
        row = [s, str(v["trials"])]
        for src in ("error", "model_error"):
            row += [number(v[src][k]["mean"], 2) for k, _ in METRIC_COLUMNS]
            row.append(number(imp[src]["ratio"], 2) if imp else "—")
        rows.append(row)
    return rows


def verdicts(an: dict) -> dict:
    """Per strategy: do experiment and model agree within the error budget?

    The model moves the joints exactly as planned and keeps the arm level; the measured end error
    also holds the joints' tracking error and the pitch β1. So the measured mean |e| may differ
    from the model's by their mean |part| (``model_omits_mm``), plus the trials' own scatter (2
    the 95 % half-width of the mean when repeated, Student t). Agreement: |experiment − model| of
    the mean |e| within that allowance; the rest must be the line's, and the model explains it.
    It is a necessary condition, not a sufficient one: two paths can differ in shape and still
    agree in their mean |e| (the figure shows the shapes), and k's and c's own uncertainty is not
    propagated into the model.
    """
    from scipy.special import stdtrit
    out = {}
    for s, v in an["strategies"].items():
        trials = [t for t in an["trials"] if t["strategy"] == s]
        omits = [t.get("model_omits_mm") for t in trials]
        exp, mod = v["error"]["mean_mm"]["mean"], v["model_error"]["mean_mm"]["mean"]
        if not all(isinstance(o, dict) for o in omits) or not (np.isfinite(exp) and np.isfinite(mod)):
            out[s] = {"experiment_mm": exp, "model_mm": mod, "difference_mm": abs(exp - mod), "allowance_mm": None,
                      "omitted_mm": None, "scatter_mm": None, "agree": None,
                      "why": "undetermined: the analysis does not say what the model omits (an older analyze "
                             "document?), or an error is not a number"}
            continue
        omitted = float(np.mean([sum(o.values()) for o in omits]))
        sd, n = v["error"]["mean_mm"]["sd"], v["error"]["mean_mm"]["n"]
        # the trials' scatter: the 95 % half-width of their mean (Student t, n − 1 degrees of freedom)
        scatter = float(stdtrit(n - 1, 0.975) * sd / np.sqrt(n)) if n > 1 and np.isfinite(sd) else None
        allowance = omitted + (scatter or 0.0)
        out[s] = {"experiment_mm": exp, "model_mm": mod, "difference_mm": abs(exp - mod), "allowance_mm": allowance,
                  "omitted_mm": omitted, "scatter_mm": scatter, "agree": bool(abs(exp - mod) <= allowance)}
    return out


def _reading_warnings(g: Gathered) -> list[str]:
    items = [f"Left out — {what}: {why}." for what, why in g.absent.items()] + list(g.notes)
    for i in g.inputs:
        if i.get("status") and i["status"] != "complete":
            items.append(f"{_name(i['input'])}: run.json says the recording is '{i['status']}'.")
    for kind, (text, runs) in _warning_groups(g).items():
        items.append(f"{text} ({len(runs)} of {len(g.fits)} runs)" if len(runs) > 1 else f"{_name(runs[0])}: {text}")
    return items


def _without_input(text: str, run_input: str) -> str:
    """A warning without the record's own path or name in it (the runs column says which)."""
    for who in (run_input, _name(run_input)):
        if who:
            text = text.replace(f"{who}: ", "").replace(who, "the record")
    return text


def _warning_groups(g: Gathered) -> dict:
    """Warnings of one kind (the same text but for numbers and the record's name) → (text, runs)."""
    groups: dict = {}
    for d in g.fits:
        for w in d.get("warnings", []):
            text = _without_input(w, d["input"])
            kind = kind_of_warning(text)
            groups.setdefault(kind, (text, []))[1].append(d["input"])
    return groups


def _summary(w: Writer, g: Gathered, figs: dict) -> None:
    w.heading("Summary")
    rows, what = _line_rows(g)
    if rows:
        amp = _amplitude_range(g)
        w.para(f"The line identified from {len(g.fits)} free-vibration run{'s' if len(g.fits) != 1 else ''} ({what})"
               + (f"; the decays span envelope amplitudes of {amp}." if amp else "."))
        w.table(["quantity", "unit", "value", "95 % low", "95 % high", "runs"], rows,
                "The identified line.", widths=[1.1, 1, 1.4, 1.4, 1.4, 2.4], numeric=[False, False, True, True, True, False])
    else:
        w.para("No free-vibration record among the inputs: the line was not identified here.")
    an = g.analysis
    if an:
        w.table(["strategy", "trials", "exp. max |e| [mm]", "exp. mean |e| [mm]", "exp. RMSE [mm]", "exp. ratio",
                 "model max |e| [mm]", "model mean |e| [mm]", "model RMSE [mm]", "model ratio"],
                strategy_rows(an), f"The strategies: end error against the desired path, measured and as the model "
                f"({an['forcing']} forcing) predicts it, each the mean over the strategy's trials; ratio: the "
                "original's mean |e| over the strategy's (the paper's improvement).",
                widths=[1.3, 0.8, 1, 1, 1, 0.9, 1, 1, 1, 0.9], numeric=[False] + [True] * 9)
        w.para("Verdicts (experiment against model, mean |e|):")
        fig_ref = f" (Figure {figs['experiment']})" if figs.get("experiment") else ""
        for s, v in verdicts(an).items():
            if v["agree"] is None:
                w.bullets([f"{s}: {v['why']}."])
                continue
            scatter = (f", plus the trials' scatter of {v['scatter_mm']:.2f} mm, the 95 % half-width of their mean"
                       if v["scatter_mm"] is not None else "; one trial, so no scatter allowed for")
            head = (f"{s}: experiment and model agree within the error budget" if v["agree"] else
                    f"{s}: experiment and model disagree, beyond the error budget")
            w.bullets([f"{head} — |{v['experiment_mm']:.2f} − {v['model_mm']:.2f}| = {v['difference_mm']:.2f} mm "
                       f"{'≤' if v['agree'] else '>'} {v['allowance_mm']:.2f} mm (the joints' tracking error and the "
                       f"pitch, which the model leaves out, {v['omitted_mm']:.2f} mm{scatter}){fig_ref}."])
    elif "the experiment section" in g.absent:
        w.para(f"Strategies: not compared — {g.absent['the experiment section']}.")
    else:
        w.para("No trajectory trial among the inputs: no strategy was compared.")
    items = _reading_warnings(g)
    if items:
        w.para("What changes the reading:")
        w.bullets(items, "small")


# -- 2 identification ------------------------------------------------------------------------------


def _start_reasons(w, fits) -> None:
    """One line saying where and why each automatic window starts, the runs grouped by reason."""
    by = {}
    for d in fits:
        wd = d.get("window") or {}
        if wd.get("automatic") and wd.get("start_reason"):
            by.setdefault(wd["start_reason"], []).append(f"{_name(d['input'])} +{wd['start_s'] - wd['release_s']:.3g} s")
    if by:
        w.para("Window starts (after the release found): " + "; ".join(
            f"{reason} — {', '.join(runs)}" for reason, runs in by.items()) + ".", "small")

def _identification(w: Writer, g: Gathered) -> None:
    w.heading("Identification of the line")
    if not g.fits:
        w.para("No free-vibration record or fit document among the inputs.")
        return
    rows = []
    decs = {}
    for key, dec in (("omega_n", 3), ("zeta", 5), ("k", 1), ("c", 3)):   # one per column: the points line up
        errs = [(d["params"].get(key) or {}).get("stderr") for d in g.fits]
        errs = [e for e in errs if isinstance(e, (int, float)) and e > 0]
        decs[key] = decimals_for(min(errs), dec) if errs else dec
    for d in g.fits:
        p = d["params"]

        def cell(key):
            q = p.get(key) or {}
            return number(q.get("value"), decs[key]), number(q.get("stderr"), decs[key])
        row = [_name(d["input"]), f"{d['window']['start_s']:.2f}–{d['window']['end_s']:.2f}", number(d.get("snr_db"), 1)]
        for key in ("omega_n", "zeta", "k", "c"):
            row += list(cell(key))
        rows.append(row)
    w.table(["run", "window [s]", "SNR [dB]", "ωn [rad/s]", "σ ωn", "ζ", "σ ζ", "k [N/m]", "σ k", "c [N·s/m]", "σ c"],
            rows, "Each run's fit: value and standard error (σ, at the Cramér–Rao bound for the model fitted; "
            "k and c only with a mass).", widths=[1.6, 1.3, 0.8, 1.1, 0.8, 1, 0.9, 1, 0.8, 1, 0.8],
            numeric=[False, False] + [True] * 9)
    _start_reasons(w, g.fits)
    agg = g.aggregate
    if agg:
        arows = []
        for k, sym, unit, dec in PARAMS:
            a = agg.get(k)
            if not a or a.get("value") is None:
                continue
            dec = decimals_for((a["ci95"][1] - a["ci95"][0]) / 2, dec)
            arows.append([sym, unit, number(a["value"], dec), number(a.get("sd"), dec), number(a["ci95"][0], dec),
                          number(a["ci95"][1], dec), str(a["n"])])
        w.table(["quantity", "unit", "mean", "sd", "95 % low", "95 % high", "n"], arows,
                "Across the runs: mean, standard deviation, and the 95 % interval of the mean (Student t; the "
                "mass's uncertainty, shared by every run, added to k and c in quadrature).",
                widths=[1.1, 1, 1.3, 1.2, 1.3, 1.3, 0.6], numeric=[False, False, True, True, True, True, True])
    static = [d for d in g.fits if d.get("stiffness")]
    if static:
        w.table(["run", "sag [m]", "static m·g/sag [N/m]", "dynamic k [N/m]", "ratio"],
                [[_name(d["input"]), number(d["stiffness"]["sag_m"], 4), number(d["stiffness"]["static_N_m"], 0),
                  number(d["stiffness"]["dynamic_N_m"], 0), number(d["stiffness"]["ratio"], 2)] for d in static],
                "Static against dynamic stiffness: a ratio above 1 means the line stiffens as it deflects, so k is "
                "the tangent stiffness at the loaded state.", widths=[2, 1, 1.4, 1.4, 0.8],
                numeric=[False, True, True, True, True])
    elif "static stiffness check" in g.absent:
        w.para(f"Static stiffness check: left out — {g.absent['static stiffness check']}.", "small")
    groups = _warning_groups(g)
    if groups:
        w.table(["warning", "runs"], [[text, ", ".join(_name(r) for r in runs)] for text, runs in groups.values()],
                "The fits' warnings, each kind once (the text of its first run; the numbers may differ between runs).",
                widths=[4, 1.6])
    for res in g.fit_results[:2]:
        fig = fit_figure(res, short(_name(res.input)))
        fig.set_size_inches(8.27, 9)
        w.figure(fig, f"The decay of {_name(res.input)}, its fit over the window, the residuals and the envelope "
                 "on a log scale.", 0.62)
    amp = [(_name(d["input"]), d.get("amplitude_dependence") or {}) for d in g.fits]
    amp = [(n, a) for n, a in amp if len(a.get("windows", [])) >= 2]
    if amp:
        from matplotlib import colormaps
        from matplotlib.figure import Figure
        fig = Figure(figsize=(8.27, 6.5), layout="constrained")
        ax = fig.subplots(2, 1)
        many = len(amp) > LEGEND_MAX
        colour = (lambda i: colormaps["viridis"](i / max(len(amp) - 1, 1))) if many else (lambda i: f"C{i}")
        for i, (name, a) in enumerate(amp):
            ws = a["windows"]
            A = [x["amplitude"] for x in ws]
            ax[0].errorbar(A, [x["zeta"] for x in ws], [x["zeta_stderr"] for x in ws], fmt="o-", ms=3, color=colour(i),
                           label=short(name))
            ax[1].errorbar(A, [x["omega_n"] for x in ws], [x["omega_n_stderr"] for x in ws], fmt="o-", ms=3,
                           color=colour(i))
        ax[0].set_ylabel("ζ [1]")
        ax[1].set_ylabel("ωn [rad/s]")
        ax[1].set_xlabel(f"envelope amplitude [{amp[0][1].get('unit', '')}]")
        if not many:
            ax[0].legend(fontsize=7)
        w.figure(fig, "ζ and ωn against the envelope amplitude (sliding windows of four cycles, ± 1 standard "
                 "error): a linear line gives flat curves."
                 + (f" {len(amp)} runs, coloured from the first input (dark) to the last (yellow)." if many else ""),
                 0.5)


# -- 3 model ---------------------------------------------------------------------------------------

def _model(w: Writer, g: Gathered) -> None:
    w.heading("The rigid–flexible coupled model")
    if not g.simulations:
        why = g.absent.get("the model and the experiment's model side") or g.absent.get("the model section")
        w.para(f"Not computed — {why}.")
        return
    if g.simulation_runs and g.line is not None:
        w.para(f"Computed here with the line k = {g.line.k:.6g} N/m, c = {g.line.c:.6g} N·s/m, mass {g.line.mass:g} kg "
               f"(ωn = {g.line.omega_n:.4g} rad/s, ζ = {g.line.zeta:.4g}) and the arm appendix A lists. "
               "The motion is olident simulate's plan (the paper's Table 2).")
    for model, doc in g.simulations.items():
        rows = [[name, number(m["f0_peak_N"], 2), number(m["y0_min_mm"], 3), number(m["y0_p2p_mm"], 3),
                 number(m["residual_mm"], 3), number(m["end_error"]["mean_mm"], 3), number(m["end_error"]["rmse_mm"], 3)]
                for name, m in doc["strategies"].items()]
        w.table(["strategy", "peak f0 [N]", "min y0 [mm]", "p2p y0 [mm]", "residual [mm]", "mean |e| [mm]", "RMSE [mm]"],
                rows, f"The model with {model} forcing (line k = {doc['line'].get('k', float('nan')):.6g} N/m, "
                f"c = {doc['line'].get('c', float('nan')):.6g} N·s/m{'' if model in g.simulation_runs else ', from the simulate document'}): "
                "peak force on the line, base displacement y0 (minimum, peak to peak, residual vibration after the "
                "motion) and the end error against the rigid path.",
                widths=[1.3, 1, 1, 1, 1, 1, 1], numeric=[False] + [True] * 6)
    if g.simulation_runs:
        from matplotlib.figure import Figure
        models = list(g.simulation_runs)
        fig = Figure(figsize=(8.27, 3.4 * len(models)), layout="constrained")
        ax = fig.subplots(len(models), 1, squeeze=False)
        for row, model in enumerate(models):
            runs = g.simulation_runs[model]
            shown = [n for n in ("original", "adjust1", "adjust2", "zv") if n in coupled.STRATEGIES and n in runs]
            for i, name in enumerate(shown):   # a strategy out of the arm's reach is not there
                r = runs[name]
                if i == 0:
                    ax[row, 0].plot(r.t, 1e3 * r.y_rigid, "k:", lw=1.2, label=f"{name}, rigid line")
                ax[row, 0].plot(r.t, 1e3 * r.y_flex, color=f"C{i}", lw=1, label=f"{name}, flexible line")
            ax[row, 0].set_title(f"{model} forcing", fontsize=9)
            ax[row, 0].set_ylabel("end Y [mm]")
            ax[row, 0].legend(fontsize=7)
        ax[-1, 0].set_xlabel("time [s]")
        w.figure(fig, "The end effector's Y on the rigid line (the desired path) and on the flexible line, per "
                 "strategy and forcing model.", 0.6)


# -- 4 experiment ----------------------------------------------------------------------------------

def _experiment(w: Writer, g: Gathered, figs: dict) -> None:
    w.heading("The experiment")
    an = g.analysis
    if an is None:
        w.para("Not computed — " + g.absent["the experiment section"] + "." if "the experiment section" in g.absent
               else "No trajectory trial among the inputs (record one with olident record --experiment trajectory).")
        return
    w.table(["trial", "strategy", "max |e| [mm]", "mean |e| [mm]", "RMSE [mm]", "Δv [mm/s]"],
            [[_name(t["recording"]), t["strategy"]] + [number(t["error"][k], 2) for k in
                                                      ("max_mm", "mean_mm", "rmse_mm", "velocity_change_mm_s")]
             for t in an["trials"]],
            "Measured end error against the desired path, per trial (the paper's Table 3).",
            widths=[1.8, 1.2, 1, 1, 1, 1], numeric=[False, False, True, True, True, True])
    rows = []
    for s, v in an["strategies"].items():
        e, m = v["error"], v["model_error"]
        rows.append([s, str(v["trials"]), number(e["mean_mm"]["mean"], 2), number(e["mean_mm"]["sd"], 2),
                     number(m["mean_mm"]["mean"], 2), number(e["rmse_mm"]["mean"], 2), number(e["rmse_mm"]["sd"], 2),
                     number(m["rmse_mm"]["mean"], 2)])
    w.table(["strategy", "trials", "exp. mean |e| [mm]", "sd of mean [mm]", "model mean |e| [mm]",
             "exp. RMSE [mm]", "sd of RMSE [mm]", "model RMSE [mm]"], rows,
            f"Model ({an['forcing']} forcing, k = {an['line']['k']:.0f} N/m) against experiment (the paper's Table 4); "
            "sd over the strategy's trials.", widths=[1.3, 0.7, 1.1, 0.8, 1.1, 1.1, 0.8, 1.1],
            numeric=[False] + [True] * 7)
    if an["improvement"]:
        w.table(["strategy", "exp. ratio", "exp. reduction [%]", "model ratio", "model reduction [%]"],
                [[s, number(v["error"]["ratio"], 2), number(v["error"]["reduction_pct"], 2),
                  number(v["model_error"]["ratio"], 2), number(v["model_error"]["reduction_pct"], 2)]
                 for s, v in an["improvement"].items()],
                "Improvement over the original: ratio of mean |e| and its reduction, measured and modelled.",
                widths=[1.3, 1, 1.2, 1, 1.2], numeric=[False, True, True, True, True])
    parts = ("joints", "pitch", "static_sag", "vibration", "closure_mm")
    w.table(["trial", "joints [mm]", "pitch β1 [mm]", "static sag [mm]", "vibration [mm]", "closure [mm]"],
            [[_name(t["recording"])] + [number(t["budget_mean_abs_mm"][k], 3) for k in parts] for t in an["trials"]],
            "Error budget: the mean |part| of the end error due to the joints, the arm's pitch, the line's static "
            "sag and its vibration; closure: the largest amount by which the four parts fail to add up to e.",
            widths=[1.8, 1, 1, 1, 1, 1], numeric=[False] + [True] * 5)
    driven = [t for t in an["trials"] if t.get("tracking")]
    if driven:
        w.table(["trial", "mean |e| [mm]", "θ2 max [°]", "θ2 rms [°]", "θ3 max [°]", "θ3 rms [°]", "servo at end [mm]"],
                [[_name(t["recording"]), number(t["error"]["mean_mm"], 2)]
                 + [number(t["tracking"][j][k], 3) for j in ("theta2", "theta3") for k in ("max_abs_deg", "rms_deg")]
                 + [number(t["tracking"]["end_mm"]["mean_abs"], 3)] for t in driven],
                "Joint tracking of the trials olident drove: measured minus commanded angle over the planned motion, "
                "and the mean |shift| of the end it causes, beside the end error: the servos' share of the error, "
                "apart from the line's.", widths=[1.8, 1, 0.9, 0.9, 0.9, 0.9, 1.1], numeric=[False] + [True] * 6)
    if g.analysis_result is not None:
        fig = g.analysis_result.plot()
        fig.set_size_inches(8.27, 7.5)
        figs["experiment"] = w.figure(fig, "Measured (solid) and modelled (dashed) end trajectories against the "
                                      "desired path (dotted), and the base motion: measured (rebuilt from the "
                                      "lasers) and the model's y0.", 0.6)


# -- appendices ------------------------------------------------------------------------------------

def _value(q) -> str:
    if q.value is None:
        return "—"
    if isinstance(q.value, float):
        return f"{q.value:.6g}"
    return str(q.value)


def _appendices(w: Writer, g: Gathered) -> None:
    w.heading("Where each number came from", number="A")
    w.table(["quantity", "value", "unit", "source"], [[q.name, _value(q), q.unit, q.source] for q in g.quantities],
            "Every input quantity of the report, its value, and where it came from (absent: not used, and what "
            "depends on it left out).", widths=[1.8, 1.4, 0.6, 2.8], numeric=[False, True, False, False])
    w.heading("Configuration", number="B")
    import lmfit
    import matplotlib
    import reportlab
    import scipy
    w.table(["software", "version"],
            [["olident", __version__], ["Python", platform.python_version()], ["numpy", np.__version__],
             ["scipy", scipy.__version__], ["lmfit", lmfit.__version__], ["matplotlib", matplotlib.__version__],
             ["ReportLab", reportlab.Version]], "The software that made this report.", widths=[1, 1])
    groups: dict = {}   # recordings with the same devices share one table
    for name, run in g.recordings.items():
        devices = ((run.get("rig") or {}).get("devices") or {})
        if devices:
            import json
            groups.setdefault(json.dumps(devices, sort_keys=True), (devices, []))[1].append(_name(name))
    for devices, names in groups.values():
        w.table(["device", "settings"],
                [[dev, ", ".join(f"{k} = {v}" for k, v in sorted(cfg.items()) if not isinstance(v, (dict, list)))]
                 for dev, cfg in devices.items() if isinstance(cfg, dict)],
                f"The devices of {', '.join(names)}, as run.json records them.", widths=[1, 4.5])


# -- the document ----------------------------------------------------------------------------------

def _title(w: Writer, g: Gathered, title: str) -> None:
    w.para(title, "title")
    w.para("Overhead-line robot: identification of the line, the rigid–flexible coupled model, and the "
           "trajectory experiment", "subtitle")
    rigs = sorted({i["rig"] for i in g.inputs if i.get("rig")})
    dates = sorted(i["start_utc"] for i in g.inputs if i.get("start_utc"))
    operators = sorted({i["operator"] for i in g.inputs if i.get("operator")})
    notes = [(i["input"], i["notes"]) for i in g.inputs if i.get("notes")]
    rows = [["rig", ", ".join(rigs) if rigs else "not stated by the inputs (plain CSV or JSON)"],
            ["recorded (UTC)", f"{dates[0]} to {dates[-1]}" if dates else "no Recording among the inputs"],
            ["operator", ", ".join(operators) if operators else "not recorded (olident record --operator)"],
            ["inputs", f"{len(g.inputs)}: {sum(1 for i in g.inputs if i.get('kind') == 'trajectory')} trajectory trials, "
                       f"{len(g.fits)} free-vibration runs (Table 2)"],
            ["made by", f"olident {__version__}" + (f", {source_date()}" if source_date() else "")]]
    rows += [[f"notes ({_name(n)})", text] for n, text in notes]
    w.table(None, rows, "About this report.", widths=[1, 3.6])
    w.table(["input", "kind", "sha256 (16 hex)", "status"],
            [[i["input"], i.get("kind") or "", i["sha256_16"], i.get("status") or ""] for i in g.inputs],
            "The inputs, each with the first 16 hex digits of its sha256 (a folder: its files and their names).",
            widths=[2.6, 1.4, 1.5, 0.9])
    w.contents()
    w.page_break()


def write_pdf(g: Gathered, out: Path, paper: str = "a4", title: str = "olident report") -> dict:
    out.parent.mkdir(parents=True, exist_ok=True)
    w = Writer(PAPERS[paper], f"{title} — olident {__version__}")
    _title(w, g, title)
    # the summary cites the experiment's figure, which comes after the identification's and the model's
    amp = any(len((d.get("amplitude_dependence") or {}).get("windows", [])) >= 2 for d in g.fits)
    figs = {"experiment": min(2, len(g.fit_results)) + amp + bool(g.simulation_runs) + 1} \
        if g.analysis_result is not None else {}
    _summary(w, g, figs)
    _identification(w, g)
    _model(w, g)
    placed: dict = {}
    _experiment(w, g, placed)
    assert placed.get("experiment") == figs.get("experiment"), "the summary cites the wrong figure"
    _appendices(w, g)
    pages = w.build(out, title)
    return {"sections": w.outline, "pages": pages, "pdf": str(out)}


@dataclass(frozen=True)
class Report(RenamedReport):
    """A written PDF report: what ``report`` returns.

    Attributes
    ----------
    path : Path
        The PDF.
    sections : list of str
        Its numbered section headings, as the contents and the PDF outline list them.
    inputs : list of dict
        Each input with its hash (sha256, first 16 hex digits) and, for a Recording, its rig and date.
    pages : int
        The number of pages.
    provenance : list of dict
        Each input quantity, its value, unit and source (``None`` values were absent).
    """
    path: Path
    sections: list
    inputs: list = field(default_factory=list)
    pages: int = 0
    provenance: list = field(default_factory=list)
    data: Gathered | None = field(default=None, repr=False, compare=False)
    saved_verdicts: dict | None = field(default=None, repr=False, compare=False)

    def summary(self) -> dict:
        """The PDF's path, sections, pages, inputs and the provenance table, as plain data."""
        out = {"pdf": str(self.path), "sections": list(self.sections), "pages": self.pages,
               "inputs": list(self.inputs), "provenance": list(self.provenance)}
        if self.data is not None and self.data.analysis:
            out["verdicts"] = verdicts(self.data.analysis)
        elif self.saved_verdicts is not None:
            out["verdicts"] = self.saved_verdicts
        return plain(out)

    def to_json(self, indent: int | None = None) -> str:
        """The result as JSON text, for a notebook to keep and ``from_json`` to load.

        Returns
        -------
        str
            ``summary`` under the schema ``olident.report/1`` and the olident version (the gathered
            inputs, the figures' data, are left out: the PDF holds them).
        """
        return json_text({"schema": REPORT, "olident_version": __version__, **self.summary()}, indent)

    @classmethod
    def from_json(cls, doc) -> Report:
        """A Report from what ``to_json`` returned (parsed, or its JSON text).

        Parameters
        ----------
        doc : dict or str
            An ``olident.report/1`` document.

        Returns
        -------
        Report
            Its ``summary`` and ``text_report`` are those of the saved result; it holds no gathered
            data, so ``plot`` raises ``ReportError``.

        Raises
        ------
        ReportError
            The document is not a complete ``olident.report/1`` one.
        """
        doc = result_document(doc, REPORT, ReportError, "Report")
        return loaded(lambda: cls(Path(doc["pdf"]), list(doc["sections"]), [dict(i) for i in doc["inputs"]],
                                  int(doc["pages"]), [dict(q) for q in doc["provenance"]], None,
                                  dict(doc["verdicts"]) if doc.get("verdicts") is not None else None),
                      ReportError, "Report", REPORT)

    def text_report(self) -> str:
        """A few lines naming the PDF, its sections and inputs.

        Returns
        -------
        str
        """
        lines = [f"olident report — {self.path} ({self.pages} pages): {'; '.join(self.sections)}"]
        lines += [f"  {i['sha256_16']}  {i['input']}" for i in self.inputs]
        lines += [f"  absent: {q['name']} ({q['source']})" for q in self.provenance if q["value"] is None]
        return "\n".join(lines)

    def plot(self, ax=None):
        """The model's end trajectories for the report's line and arm (its model section's figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        if self.data is None:
            raise ReportError("this Report was loaded from JSON (Report.from_json), which keeps no model series: "
                              "build it again with olident.report to plot it")
        runs = self.data.simulation_runs.get("newton")
        if not runs:
            raise ReportError("the report has no model section (its line or arm was absent: see the provenance table)")
        setup = coupled.Setup(arm=self.data.arm, line=self.data.line, forcing="newton")
        keep = {n: runs[n] for n in ("original", "adjust1", "adjust2") if n in runs}
        return Simulation(setup, keep, {"source": "report"}).plot(ax)

    def _repr_html_(self) -> str:
        return "<pre>" + html.escape(self.text_report()) + "</pre>"


def pdf_path(out) -> Path:
    """The report's file name, checked before any work: a .pdf, not a folder, a file that can be
    created there, its folder made (a name too long for the file system, a read-only place are refused
    now, not after the minute of a demo)."""
    out = Path(out)
    try:
        folder = out.is_dir()
    except OSError:     # a name too long to even look up: said below
        folder = False
    if folder:
        raise ReportError(f"{shown(str(out))} is a folder; give the PDF's file name (e.g. report.pdf in it)")
    if out.suffix.lower() != ".pdf":
        raise ReportError(f"{shown(str(out))}: the report is a PDF; give a name ending in .pdf")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)   # made now (the PDF goes there anyway): it can be
        existed = out.exists()
        with open(out, "ab"):                          # what writing will need; nothing written
            pass
        if not existed:
            out.unlink()
    except OSError as exc:
        raise ReportError(f"{shown(str(out))}: cannot write the PDF ({exc.strerror or exc})") from None
    return out


def report(inputs, out: str | Path = "report.pdf", *, mass_kg: float | None = None, mass_sd_kg: float | None = None,
           sag_m: float | None = None, line=None, rig=None, paper: str = "a4", title: str = "olident report") -> Report:
    """Write one PDF from Recordings (free-vibration or trajectory), CSV records and stage JSON.

    Every input number comes from a Recording's run.json or from these arguments; what is absent
    stays absent, and the report says so where the number would be and leaves out what depends on it.

    Parameters
    ----------
    inputs : iterable of path
        Recording folders, CSV records, and the JSON of ``olident fit``, ``simulate`` and ``analyze``;
        stages missing among them are computed.
    out : path
        The PDF to write (its folder is created).
    mass_kg, mass_sd_kg : float, optional
        The test mass [kg] and its standard uncertainty [kg] for every free-vibration input (default:
        each Recording's run.json load; a CSV has none, and without a mass there is no k or c).
    sag_m : float, optional
        The static mid-span sag of the test mass [m] (default: run.json's), for the static check.
    line : path, FitResult, FitSet, Line or dict, optional
        The line for the model and the experiment (default: the one identified from the inputs).
    rig : str or path, optional
        A rig profile whose geometry and masses the model uses (default: the Recordings' run.json).
    paper : {"a4", "letter"}
    title : str
        The document's title.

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
        raise ParameterError("inputs: give at least one Recording, CSV or stage JSON")
    if paper not in PAPERS:
        raise ParameterError(f"paper must be one of {', '.join(PAPERS)}, not {paper!r}")
    if not isinstance(title, str) or not title.strip() or len(title) > 120 or not title.isprintable():
        raise ParameterError("title must be one line of printable text, at most 120 characters")
    bad = drawable(title)
    if bad is not None:
        raise ParameterError(f"title: the report's font (DejaVu Sans) has no glyph for {bad!r} (U+{ord(bad):04X}); "
                             "use Latin, Greek or Cyrillic letters")
    source_date()   # a malformed SOURCE_DATE_EPOCH is refused before any work
    out = pdf_path(out)
    g = gather(inputs, mass_kg=mass_kg, mass_sd_kg=mass_sd_kg, sag_m=sag_m, line=line, rig=rig)
    try:
        info = write_pdf(g, out, paper, title.strip())
    except OSError as exc:
        raise ReportError(f"{out}: cannot write the PDF ({exc.strerror or exc})") from None
    prov = [{"name": q.name, "value": q.value, "unit": q.unit, "source": q.source} for q in g.quantities]
    return Report(out, info["sections"], g.inputs, info["pages"], prov, g)
