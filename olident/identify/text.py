"""Plain-text views of identification results: what ``olident fit`` prints."""
from __future__ import annotations

import html
import math
from pathlib import Path

SYMBOLS = {"omega_n": "ωn", "omega_d": "ωd", "f_n": "fn", "zeta": "ζ", "alpha": "α", "k": "k", "c": "c",
           "omega_n_2": "ωn₂", "f_n_2": "fn₂", "zeta_2": "ζ₂", "friction_d": "d = F/k", "friction_N": "F"}


def _sig(x, n=2):
    return "—" if x is None or not math.isfinite(x) else f"{x:.{n}g}"


def format_single(res) -> str:
    """One run: window, SNR, the parameters with their bounds, the checks and the warnings."""
    w = res.window
    unit = res.unit or "signal units"     # a file without a unit: said, never "[?]" or nothing
    lines = [f"olident fit — {res.input or 'arrays'}",
             f"  signal {res.signal or 'y'} [{res.unit or 'no unit given'}] against {res.time_column or 't'}, method {res.method}",
             f"  window {w.start_s:.3f} … {w.end_s:.3f} s ({'automatic' if w.automatic else 'as given'}; "
             f"release at {w.release_s:.3f} s), {res.n_samples} samples",
             *([f"  start {w.start_s - w.release_s:.3g} s after the release: {w.start_reason}"]
               if w.automatic and w.start_reason else []),
             f"  SNR {res.snr_db:.1f} dB at the window start, noise sd {_sig(res.noise_sd, 3)} {unit}",
             "",
             f"  {'quantity':<10}{'value ± stderr':>26}{'CRLB':>12}  unit"]
    for name, p in res.params.items():
        bound = res.crlb.get(name)
        shown = format_pm(p.value, p.stderr) if p.determined else "not determined"
        lines.append(f"  {SYMBOLS.get(name, name):<10}{shown:>26}{_sig(bound):>12}  {p.unit}")
    if res.stiffness:
        s = res.stiffness
        lines.append(f"\n  static stiffness m·g/sag = {s.static_N_m:.0f} N/m (sag {s.sag_m:g} m); "
                     f"dynamic/static = {s.ratio:.2f}")
    if res.amplitude_dependence:
        a = res.amplitude_dependence
        rng = a["amplitude_range"]
        if len(a["windows"]) >= 3:
            lines.append(f"\n  amplitude check: {len(a['windows'])} windows of {a['window_cycles']:.3g} cycles, "
                         f"trend {'significant' if a['significant'] else 'not significant'}; "
                         f"(k, c) stand for {rng[0]:.3g}–{rng[1]:.3g} {unit}")
        else:
            lines.append(f"\n  amplitude check: too few cycles above 3× the noise for sliding windows "
                         f"({len(a['windows'])} of 3 needed); (k, c) stand for {rng[0]:.3g}–{rng[1]:.3g} {unit}")
    if res.start_sweep and len(res.start_sweep["shifts"]) == 1:
        lines.append("  start sweep: no later start keeps enough of the decay above the noise to refit")
    elif res.start_sweep and res.start_sweep["shifts"]:
        s = res.start_sweep
        span = s["shifts"][-1]["start_s"] - s["shifts"][0]["start_s"]
        lines.append(f"  start sweep: {len(s['shifts'])} starts over {span:.3g} s, "
                     f"ωn spread {_sig(s['spread']['omega_n'])} rad/s, ζ spread {_sig(s['spread']['zeta'])}, "
                     f"{'stable' if s['stable'] else 'NOT stable'} (max {s['max_z']:.1f} sd)")
    with_sys = [(n, p) for n, p in res.params.items() if p.stderr_systematic is not None]
    if with_sys:
        lines.append("\n  stderr = statistical ⊕ systematic (the spread between window starts, see the start sweep):")
        lines += [f"    {SYMBOLS.get(n, n)}: ± {_sig(p.stderr_statistical)} statistical, ± {_sig(p.stderr_systematic)} "
                  f"systematic {p.unit}" for n, p in with_sys]
    if res.friction:
        f = res.friction
        if f.detected or f.fitted:
            lines.append(f"  dry friction: {'detected' if f.detected else 'not detected'} (z = {f.z:.1f}, {f.kind} "
                         f"model), d = F/k = {format_pm(f.d, f.d_stderr)} {f.d_unit}"
                         + (f", stopped at {f.stopped_s:.3f} s" if f.stopped_s is not None else ""))
        else:
            lines.append(f"  dry friction: not detected (z = {f.z:.1f}; viscous + Coulomb against viscous)")
    warns = res.warnings
    if warns:
        lines.append("\n  warnings:")
        lines += [f"  - {w_}" for w_ in warns]
    return "\n".join(lines)


def _name(r, i):
    return Path(r.input).name if r.input else f"run {i + 1}"


def format_runs(results, agg) -> str:
    """Several runs, one row each with its warnings, then the aggregate (``agg``: ``FitSet.aggregate``)."""
    has_k = all("k" in r.params for r in results)
    cols = ["fn [Hz]", "ωn [rad/s]", "ζ"] + (["k [N/m]", "c [N·s/m]"] if has_k else []) + ["SNR [dB]", "window [s]"]
    names = ["f_n", "omega_n", "zeta"] + (["k", "c"] if has_k else [])
    width = max(12, max(len(_name(r, i)) for i, r in enumerate(results)) + 2)
    head = f"{'run':<{width}}" + "".join(f"{c:>22}" for c in cols[:-2]) + f"{cols[-2]:>10}{cols[-1]:>15}"
    lines = [head]
    for i, r in enumerate(results):
        row = f"{_name(r, i):<{width}}"
        row += "".join(f"{format_pm(r.params[n].value, r.params[n].stderr):>22}" for n in names)
        row += f"{r.snr_db:>10.1f}{f'{r.window.start_s:.2f}–{r.window.end_s:.2f}':>15}"
        lines.append(row)
        for w_ in r.warnings:
            lines.append(f"{'':<{width}}  ! {w_}")
    if agg:
        p = agg
        lines.append("-" * len(head))
        lines.append(f"{'mean':<{width}}" + "".join(f"{format_pm(p[n]['value'], p[n]['stderr']):>22}" for n in names))
        lines.append(f"{'sd':<{width}}" + "".join(f"{_sig(p[n]['sd'], 3):>22}" for n in names))
        lines.append(f"{'95 % CI':<{width}}" + "".join(
            f"{_sig(p[n]['ci95'][0], 5) + ' … ' + _sig(p[n]['ci95'][1], 5):>22}" for n in names))
        lines.append(f"\n{len(results)} runs; the 95 % interval is Student's t on the run-to-run spread"
                     + (", with the mass uncertainty added for k and c" if has_k else ""))
    return "\n".join(lines)


def html_table(res) -> str:
    """A compact HTML table of one run, for notebooks."""
    rows = []
    for name, p in res.params.items():
        shown = format_pm(p.value, p.stderr) if p.determined else "not determined"
        rows.append(f"<tr><td>{html.escape(SYMBOLS.get(name, name))}</td><td>{html.escape(shown)}</td>"
                    f"<td>{html.escape(_sig(res.crlb.get(name)))}</td><td>{html.escape(p.unit)}</td></tr>")
    w = res.window
    cap = (f"{html.escape(res.input or 'arrays')}: window {w.start_s:.3f}–{w.end_s:.3f} s, SNR {res.snr_db:.1f} dB, "
           f"{len(res.warnings)} warning(s)")
    return (f"<table><caption>{cap}</caption><tr><th>quantity</th><th>value ± stderr</th><th>CRLB</th>"
            f"<th>unit</th></tr>{''.join(rows)}</table>")


def format_pm(value: float | None, err: float | None = None) -> str:
    """``value ± err`` with two significant digits of the error (— when unknown)."""
    if value is None or not math.isfinite(value):
        return "—"
    if err is None or not math.isfinite(err) or err <= 0:
        return f"{value:.6g}"
    d = max(0, 1 - int(math.floor(math.log10(err))))
    return f"{value:.{d}f} ± {err:.{d}f}"
