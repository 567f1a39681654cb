"""What the report is built from, and where every number came from.

``gather`` classifies the inputs (Recordings, CSV records, stage JSON), computes the stages they
leave out, and records the provenance of each input quantity: a Recording's run.json, an explicit
option, or nothing. An absent quantity stays absent: what depends on it is left out and the
report says why, in the place the number would have been. There are no defaults here.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from olident import rigs
from olident.analysis.analyze import analyze
from olident.errors import OlidentError, ParameterError, ReportError
from olident.identify.aggregation import aggregate
from olident.identify.fit import fit
from olident.io.formats import FORMATS
from olident.io.recording import InputError, read_run_json, regular_file
from olident.model import coupled, kinematics
from olident.model.params import Arm, Line
from olident.model.simulate import line_of

FORCING_MODELS = ("newton", "paper")   # the analysis predicts with newton; the paper's model beside it


def _record_suffixes() -> tuple[str, ...]:
    return tuple(e for exts in FORMATS.values() for e in exts)


RECORD_SUFFIXES = _record_suffixes()   # a decay record in any format olident reads; .json is a stage


@dataclass
class Quantity:
    """One input quantity: its value (None when absent), unit and where it came from."""
    name: str
    value: object
    unit: str
    source: str


@dataclass
class Gathered:
    """Everything the document shows, computed once."""
    inputs: list = field(default_factory=list)         # {input, sha256_16, kind, rig, start_utc, status, …}
    recordings: dict = field(default_factory=dict)     # input → its run.json
    fits: list = field(default_factory=list)           # olident.fit/1 run documents
    fit_results: list = field(default_factory=list)    # FitResult for the figures (computed fits only)
    aggregate: dict | None = None
    line: object = None                                # model.params.Line, or None when none can be had
    arm: object = None                                 # model.params.Arm, or None
    geometry: dict | None = None
    simulations: dict = field(default_factory=dict)    # forcing → olident.simulate/1-like document
    simulation_runs: dict = field(default_factory=dict)
    analysis: dict | None = None                       # the olident.analyze/1 document
    analysis_result: object = None                     # the Analysis (series for the figures)
    quantities: list = field(default_factory=list)     # [Quantity]
    absent: dict = field(default_factory=dict)         # what was left out → why
    notes: list = field(default_factory=list)          # what the reader must know (conflicts, skipped parts)

    def quantity(self, name: str) -> Quantity | None:
        return next((q for q in self.quantities if q.name == name), None)


def sha16(path: Path) -> str:
    """sha256 of a file (or of a folder's files, names included), first 16 hex digits."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]


def _sources(sources: list[str]) -> str:
    """"run.json of fv1, fv2" for several run.json sources; the others as they are."""
    runs = [s[len("run.json of "):] for s in sources if s.startswith("run.json of ")]
    rest = sorted({s for s in sources if not s.startswith("run.json of ")})
    return "; ".join(rest + ([f"run.json of {', '.join(dict.fromkeys(runs))}"] if runs else []))


def _check_options(mass_kg, mass_sd_kg, sag_m):
    for name, v, zero_ok in (("mass_kg", mass_kg, False), ("mass_sd_kg", mass_sd_kg, True), ("sag_m", sag_m, False)):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
            raise ParameterError(f"{name} must be a finite number {'≥' if zero_ok else '>'} 0, not {v!r}")
    if mass_sd_kg and mass_kg is None:
        raise ParameterError("mass_sd_kg needs mass_kg: the uncertainty of which mass?")


def gather(inputs: list[Path], *, mass_kg: float | None = None, mass_sd_kg: float | None = None,
           sag_m: float | None = None, line=None, rig=None) -> Gathered:
    """Classify the inputs, compute the missing stages, and say where each input number came from."""

    _check_options(mass_kg, mass_sd_kg, sag_m)
    g = Gathered()
    trials, sim_docs, analysis_doc = [], {}, None
    masses_seen = []   # (mass, source) per fitted record
    fit_aggregates = []   # (first run's index, runs, params) of each fit document's own aggregate
    seen = {}
    for p in inputs:
        if not p.exists():
            raise ReportError(f"{p}: no such file or folder")
        if not p.is_dir():
            try:
                regular_file(p, "input")   # a FIFO or a device would hang or never end
            except InputError as exc:
                raise ReportError(str(exc)) from None
        key = p.resolve()
        if key in seen:
            raise ReportError(f"{p}: given twice (also as {seen[key]}); one record counts once")
        seen[key] = p
        entry = {"input": str(p), "sha256_16": sha16(p), "kind": None}
        g.inputs.append(entry)
        if p.is_dir() or p.suffix.lower() in RECORD_SUFFIXES:
            run = None
            if p.is_dir():
                try:
                    run = read_run_json(p)
                except InputError as exc:
                    raise ReportError(str(exc)) from None
                g.recordings[str(p)] = run
                exp = run.get("experiment") or {}
                entry.update({"kind": exp.get("kind"), "rig": (run.get("rig") or {}).get("name"),
                              "start_utc": run.get("start_utc"), "status": run.get("status"),
                              "operator": run.get("operator"), "notes": run.get("notes")})
            if entry["kind"] == "trajectory":
                trials.append(p)
                continue
            entry["kind"] = entry["kind"] or "free-vibration record"
            try:
                res = fit(str(p), mass_kg=mass_kg, mass_sd_kg=mass_sd_kg or 0.0, sag_m=sag_m)
            except OlidentError as exc:
                raise ReportError(str(exc) if str(exc).startswith(str(p)) else f"{p}: {exc}") from None
            doc = res.summary()
            g.fits.append(doc)
            g.fit_results.append(res)
            if res.mass_kg is not None:
                masses_seen.append((res.mass_kg, "option mass_kg" if mass_kg is not None else f"run.json of {p.name}"))
        else:
            try:
                doc = json.loads(p.read_text(encoding="utf-8"))
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise ReportError(f"{p}: not JSON ({exc})") from None
            docs = doc if isinstance(doc, list) else [doc]
            schema = docs[0].get("schema") if docs and isinstance(docs[0], dict) else None
            entry["kind"] = schema
            _check_stage(p, schema, doc, docs)
            if schema == "olident.fit/1":
                runs = [d for d in docs if isinstance(d, dict) and d.get("kind") == "run"]
                aggs = [d for d in docs if isinstance(d, dict) and d.get("kind") == "aggregate" and d.get("params")]
                if aggs:
                    fit_aggregates.append((len(g.fits), len(runs), aggs[0]["params"]))
                g.fits += runs
                masses_seen += [(d["mass_kg"], f"{p.name} (a fit document)") for d in runs if d.get("mass_kg")]
            elif schema == "olident.simulate/1" and isinstance(doc, dict):
                sim_docs[doc.get("forcing")] = doc
            elif schema == "olident.analyze/1" and isinstance(doc, dict):
                analysis_doc = doc
            else:
                raise ReportError(f"{p}: not the JSON of olident fit, simulate or analyze (schema {schema!r})")
    _identification(g, masses_seen, mass_kg, mass_sd_kg, sag_m, aggregate)
    if len(fit_aggregates) == 1 and fit_aggregates[0][:2] == (0, len(g.fits)):
        g.aggregate = fit_aggregates[0][2]   # the runs are exactly that document's: its own statistics
    _line(g, line)
    _arm(g, rig)
    _model(g, sim_docs)
    _experiment(g, trials, analysis_doc)
    return g


def _check_stage(p, schema, doc, docs) -> None:
    """A stage document whole enough to report, or a ReportError saying what it lacks."""
    def need(d, keys, what):
        missing = [k for k in keys if not isinstance(d, dict) or k not in d]
        if missing:
            raise ReportError(f"{p}: not a complete {what} document (no {', '.join(missing)})")
    if schema == "olident.fit/1":
        runs = [d for d in docs if isinstance(d, dict) and d.get("kind") == "run"]
        if not runs:
            raise ReportError(f"{p}: an olident fit document with no run in it")
        for d in runs:
            need(d, ("input", "params", "window", "warnings"), "olident fit")
    elif schema == "olident.simulate/1":
        need(doc, ("forcing", "line", "strategies"), "olident simulate")
    elif schema == "olident.analyze/1":
        need(doc, ("forcing", "line", "trials", "strategies", "improvement"), "olident analyze")
        if not doc["strategies"]:
            raise ReportError(f"{p}: an olident analyze document with no strategy in it")


def _identification(g, masses_seen, mass_kg, mass_sd_kg, sag_m, aggregate):
    fitted = bool(g.fits)
    distinct = sorted({m for m, _ in masses_seen})
    if mass_kg is not None:
        g.quantities.append(Quantity("test mass m", mass_kg, "kg", "option --mass"))
    elif distinct:
        value = distinct[0] if len(distinct) == 1 else ", ".join(f"{m:g}" for m in distinct)
        g.quantities.append(Quantity("test mass m", value, "kg", _sources([s for _, s in masses_seen])))
    elif fitted:
        g.quantities.append(Quantity("test mass m", None, "kg", "absent: no run.json load and no --mass"))
        g.absent["k and c"] = "no test mass (run.json has no load and --mass was not given): ωn and ζ only"
    missing = [Path(d["input"]).name for d in g.fits if not d.get("mass_kg")]
    if masses_seen and missing:
        g.absent["k and c of some runs"] = f"no mass for {', '.join(missing)}"
    if fitted:
        g.quantities.append(Quantity("mass standard uncertainty σm", mass_sd_kg, "kg", "option --mass-sd") if mass_sd_kg
                            else Quantity("mass standard uncertainty σm", None, "kg",
                                          "absent: the k and c intervals leave out the mass's uncertainty"))
        sags = sorted({d["stiffness"]["sag_m"] for d in g.fits if d.get("stiffness")})
        if sag_m is not None:
            g.quantities.append(Quantity("static sag of the test mass", sag_m, "m", "option --sag"))
        elif sags:
            g.quantities.append(Quantity("static sag of the test mass", sags[0] if len(sags) == 1 else
                                         ", ".join(f"{s:g}" for s in sags), "m", "run.json of the recordings"))
        else:
            g.quantities.append(Quantity("static sag of the test mass", None, "m", "absent: no run.json sag, no --sag"))
            g.absent["static stiffness check"] = "no static sag (run.json has none and --sag was not given)"
    if len(g.fit_results) > 1 and len(g.fit_results) == len(g.fits):
        common = g.fit_results[0].mass_kg if len(distinct) == 1 and not missing else None
        g.aggregate = aggregate(g.fit_results, common, mass_sd_kg or 0.0)
        if common is None:   # k and c of runs at different masses are not one line's: not averaged
            g.aggregate = {k: v for k, v in g.aggregate.items() if k not in ("k", "c")}
    elif len(g.fits) > 1:   # from fit documents alone: the same statistics over their values
        import numpy as np
        from scipy.special import stdtrit
        g.aggregate = {}
        for name in g.fits[0]["params"]:
            v = np.array([r["params"][name]["value"] for r in g.fits if name in r["params"]
                          and r["params"][name]["value"] is not None], float)
            if v.size < 2 or (name in ("k", "c") and len(distinct) != 1):
                continue
            sd = float(v.std(ddof=1))
            half = float(stdtrit(v.size - 1, 0.975) * sd / math.sqrt(v.size))
            g.aggregate[name] = {"value": float(v.mean()), "sd": sd, "ci95": [v.mean() - half, v.mean() + half],
                                 "unit": g.fits[0]["params"][name]["unit"], "n": int(v.size)}


def _line(g, line):
    if line is not None:
        try:
            chosen = line_of(line)
        except OlidentError as exc:
            raise ReportError(f"line: {exc}") from None
        g.line = Line(chosen["k"], chosen["c"], chosen["mass"])
        src = f"option --line {line}" if isinstance(line, (str, Path)) else "the line given"
    else:
        agg = g.aggregate or {}
        one = g.fits[0]["params"] if len(g.fits) == 1 else {}
        pick = agg if agg.get("k", {}).get("value") is not None else one
        mass = next((d.get("mass_kg") for d in g.fits if d.get("mass_kg")), None)
        if pick.get("k", {}).get("value") is None or pick.get("c", {}).get("value") is None or mass is None:
            masses = sorted({d["mass_kg"] for d in g.fits if d.get("mass_kg")})
            why = (f"no single line: the runs were fitted at different masses ({', '.join(f'{m:g}' for m in masses)} "
                   "kg); report each mass on its own, or give --line fit.json") if len(masses) > 1 else \
                "no line: no free-vibration fit with a mass among the inputs, and no --line fit.json"
            g.absent["the model and the experiment's model side"] = why
            g.quantities.append(Quantity("line k, c, mass", None, "", "absent: no fit with a mass, no --line"))
            return
        g.line = Line(pick["k"]["value"], pick["c"]["value"], mass)
        src = f"identified here: mean of {len(g.fits)} runs" if pick is agg else "identified here: the one run"
    g.quantities += [Quantity("line stiffness k", g.line.k, "N/m", src),
                     Quantity("line damping c", g.line.c, "N·s/m", src),
                     Quantity("line mass m", g.line.mass, "kg", src)]


def _arm(g, rig):
    """The arm the model section simulates: from --rig, else from the Recordings' run.json."""
    geo = masses = None
    if rig is not None:
        try:
            cfg = rigs.load(rig)
        except OlidentError as exc:
            raise ReportError(f"rig: {exc}") from None
        r = cfg.get("rig") or {}
        geo, masses, src = r.get("geometry") or {}, r.get("masses") or {}, f"option --rig {rig}"
    else:
        # the trials' arm first (the model section predicts what they did), then the others'
        found = []
        for name, run in sorted(g.recordings.items(), key=lambda kv: (kv[1].get("experiment") or {}).get("kind")
                                != "trajectory"):
            r = run.get("rig") or {}
            if r.get("geometry") and r.get("masses"):
                found.append((Path(name).name, r["geometry"], r["masses"]))
        if found:
            first, geo, masses = found[0]
            src = f"run.json of {first}"
            differ = [n for n, gg, mm in found[1:] if gg != geo or mm != masses]
            if differ:
                g.notes.append(f"The Recordings do not share one arm: {', '.join(differ)} give other geometry or "
                               f"masses than {first}; the model section uses {first}'s, and each trial is analysed "
                               "with its own.")
    need = ("l2_m", "l3_m")
    if not geo or not masses or any(k not in geo for k in need) or any(k not in masses for k in ("m0_kg", "m2_kg", "m3_kg")):
        g.absent["the model section"] = ("no arm geometry and masses: no Recording's run.json gives them and "
                                         "--rig was not given")
        g.quantities.append(Quantity("arm geometry and masses", None, "", "absent: no run.json rig, no --rig"))
        return
    g.geometry = {"geometry": dict(geo), "masses": dict(masses), "source": src}
    g.arm = Arm(m0=masses["m0_kg"], m2=masses["m2_kg"], m3=masses["m3_kg"], l2=geo["l2_m"], l3=geo["l3_m"])
    for k, v in geo.items():
        g.quantities.append(Quantity(f"geometry {k[:-2] if k.endswith('_m') else k[:-4]}", v,
                                     "m" if k.endswith("_m") else "°", src))
    for k, v in masses.items():
        g.quantities.append(Quantity(f"mass {k[:-3]}", v, "kg", src))


def _model(g, sim_docs):
    for forcing, doc in sim_docs.items():
        if forcing not in FORCING_MODELS:
            continue
        g.simulations[forcing] = doc
        _stage_line(g, f"the simulate document ({forcing} forcing)", doc.get("line") or {}, doc.get("info", {}))
        g.notes.append(f"The {forcing}-forcing model table comes from a simulate document: its arm and motion are "
                       "those it was run with, which it does not record.")
    if g.line is None or g.arm is None:
        return
    if abs(g.arm.m0 - g.line.mass) > 1e-9 * max(g.arm.m0, g.line.mass):
        g.notes.append(f"The line's mass ({g.line.mass:g} kg, the test weight) and the robot's m0 "
                       f"({g.arm.m0:g} kg, the arm's weight on the line) differ; the model uses each where it belongs.")
    g.quantities.append(Quantity("model motion", "θ2 0→18°, θ3 90→30° in 5 s", "",
                                 "olident simulate's plan (the paper's Table 2 motion)"))
    for model in FORCING_MODELS:
        if model in g.simulations:
            continue
        setup = coupled.Setup(arm=g.arm, line=g.line, forcing=model)
        runs = {}
        for n in coupled.STRATEGIES:
            try:
                runs[n] = coupled.run_strategy(setup, n)
            except (kinematics.Unreachable, ValueError) as exc:
                g.notes.append(f"Model, {model} forcing: strategy {n} left out — {exc}.")
        if not runs:
            continue
        g.simulation_runs[model] = runs
        g.simulations[model] = {"schema": "olident.simulate/1", "forcing": model,
                                "line": {"k": g.line.k, "c": g.line.c, "mass": g.line.mass,
                                         "omega_n": g.line.omega_n, "zeta": g.line.zeta},
                                "strategies": {n: r.metrics for n, r in runs.items()}}


def _stage_line(g, what: str, ln: dict, info: dict) -> None:
    """Say which line a stage document was computed with, and whether it is the report's."""
    try:
        k, c, m = float(ln["k"]), float(ln["c"]), float(ln["mass"])
    except (KeyError, TypeError, ValueError):
        g.notes.append(f"{what[0].upper() + what[1:]} does not say which line it used.")
        return
    src = ln.get("source") or info.get("source") or "not recorded"
    g.quantities.append(Quantity(f"line of {what}", f"k {k:.6g}, c {c:.6g}, m {m:.6g}", "N/m, N·s/m, kg",
                                 f"that document (its source: {src})"))
    if src == "paper":
        g.notes.append(f"{what[0].upper() + what[1:]} was computed with the paper's line (k = {k:g} N/m), not one "
                       "identified from your records.")
    if g.line is not None and (abs(k - g.line.k) > 1e-6 * g.line.k or abs(c - g.line.c) > 1e-6 * g.line.c):
        g.notes.append(f"{what[0].upper() + what[1:]} used k = {k:.6g} N/m, c = {c:.6g} N·s/m, not the report's "
                       f"line (k = {g.line.k:.6g} N/m, c = {g.line.c:.6g} N·s/m): its numbers are for that line.")


def _experiment(g, trials, analysis_doc):
    if analysis_doc is not None:
        g.analysis = analysis_doc
        _stage_line(g, "the analyze document", analysis_doc.get("line") or {}, {})
        return
    if not trials:
        return
    if g.line is None:
        g.absent["the experiment section"] = ("trajectory trials need a line for the model's prediction: fit a "
                                              "free-vibration record with a mass, or give --line fit.json")
        return
    try:
        res = analyze(trials, line=g.line)
    except OlidentError as exc:
        raise ReportError(str(exc)) from None
    g.analysis_result = res
    g.analysis = res.summary()
