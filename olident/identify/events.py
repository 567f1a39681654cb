"""Free decays in a long log (hours to days): find each one, then fit it like a record.

A monitoring log holds long stretches of noise, excitations (a pluck, a gust) and the free decays
after them. ``find_events`` works on the log's envelope, block by block:

- the noise floor is a low quantile (10 %) of the block RMS, robust to the events themselves;
- an excitation is a run of blocks above ``on_ratio`` × the floor; its free decay starts after the
  envelope's peak (the forcing has stopped) and is followed while the envelope falls;
- a decay ends where the envelope is back within ``off_ratio`` × the floor (complete), where it
  rises again by ``rise_ratio`` over its running minimum (the next excitation: *truncated*, and
  never fitted past it), or at a gap in the time stamps (a sensor restart: *truncated*).

``scan`` reads a log a chunk at a time (memory bounded by the chunk, plus the longest decay it
must hold back), so a 24 h log at 200 Hz is never in memory whole. Each event is then fitted by
``fitting.fit`` on its own samples.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from olident.common.figures import new_figure
from olident.errors import InputError, ParameterError
from olident.identify.many import fit_many
from olident.io.formats import format_of
from olident.io.delimited import open_table, pandas_args
from olident.io.recording import read_signal, signal_column
from olident.io.signal import choose_columns as _choose, rate_agrees, time_unit_alias, time_unit_of, to_seconds

CHUNK_ROWS = 1_000_000      # rows read at a time from a text log
MAX_EVENT_S = 600.0         # a decay longer than this is cut (and said to be)


@dataclass(frozen=True)
class Event:
    """One free decay found in a log: its samples' span, its initial envelope and how it ended."""
    start_s: float
    end_s: float
    amplitude: float        # the envelope (RMS · √2) at the start, in the signal's unit
    ended: str              # "noise" (complete), "excitation", "gap", "log end", "too long" (truncated)

    @property
    def truncated(self) -> bool:
        return self.ended != "noise"


def _check(period_s, on_ratio, off_ratio, rise_ratio, min_blocks):
    for name, v, low in (("period_s", period_s, 0.0), ("on_ratio", on_ratio, 1.0), ("off_ratio", off_ratio, 1.0),
                         ("rise_ratio", rise_ratio, 1.0)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= low:
            raise ParameterError(f"{name} must be a number above {low:g}, not {v!r}")
    if not off_ratio < on_ratio:
        raise ParameterError(f"off_ratio ({off_ratio:g}) must be below on_ratio ({on_ratio:g})")
    if isinstance(min_blocks, bool) or not isinstance(min_blocks, int) or min_blocks < 3:
        raise ParameterError(f"min_blocks must be a whole number of 3 or more, not {min_blocks!r}")


def line_period(t: np.ndarray, y: np.ndarray, on_ratio: float = 8.0) -> float | None:
    """The line's period [s] from the strongest burst in these samples, or None when nothing rises
    above the noise (or the burst holds no clear oscillation).

    The burst is the largest half-second envelope block, if it is ``on_ratio`` × the envelope's 10 %
    quantile; the period is the highest peak of the spectrum of the 30 s from it (Hann window,
    drift removed, mains hum and its harmonics excluded), if it stands 30× above the spectrum's
    median. Noise alone has no such burst, so a quiet log gives no period and no events.
    """
    from scipy.signal import detrend
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size < 64:
        return None
    dt = float(np.median(np.diff(t)))
    b = max(8, int(round(0.5 / dt)))
    nb = t.size // b
    if nb < 8:
        return None
    yb = detrend(y[: nb * b], type="linear").reshape(nb, b)
    rms = np.sqrt(np.mean((yb - yb.mean(axis=1, keepdims=True)) ** 2, axis=1))
    floor = float(np.quantile(rms, 0.10))
    tried: list[int] = []
    for peak in np.argsort(rms)[::-1]:   # the strongest bursts first: a noise burst may lead
        if len(tried) == 8 or not rms[peak] > on_ratio * max(floor, 1e-300):
            return None
        if any(abs(int(peak) - p) < 60 for p in tried):   # the same burst again
            continue
        tried.append(int(peak))
        seg = detrend(y[peak * b: peak * b + int(round(30.0 / dt))], type="linear")
        if seg.size < 64:
            continue
        spec = np.abs(np.fft.rfft(seg * np.hanning(seg.size))) ** 2
        f = np.fft.rfftfreq(seg.size, dt)
        ok = f > 3.0 / (seg.size * dt)   # not the drift
        for mains in (50.0, 60.0):       # nor mains hum and its harmonics, which a log can hold all along
            ok &= np.min(np.abs(f[:, None] - mains * np.arange(1, 41)[None, :]), axis=1) > 1.0
        if not np.any(ok):
            continue
        i = int(np.argmax(np.where(ok, spec, 0.0)))
        if spec[i] > 30.0 * float(np.median(spec[ok])):   # a line, not the flat spectrum of noise
            return float(1.0 / f[i])
    return None


@dataclass(frozen=True)
class Thresholds:
    """How an event is told from the noise (see ``find_events``).

    Attributes
    ----------
    on_ratio, off_ratio : float
        An excitation is above ``on_ratio`` × the noise floor; a decay is over at ``off_ratio`` ×.
    rise_ratio : float
        A rise of the envelope by this factor over the decay's running minimum is a new excitation.
    min_blocks : int
        Shorter decays (in periods) are not events.
    """
    on_ratio: float = 8.0
    off_ratio: float = 2.0
    rise_ratio: float = 1.5
    min_blocks: int = 3

    @classmethod
    def of(cls, thresholds: "Thresholds | None" = None, **overrides) -> "Thresholds":
        """``thresholds`` (default all defaults) with some fields replaced; an unknown name is a TypeError."""
        known = [f.name for f in fields(cls)]
        unknown = [k for k in overrides if k not in known]
        if unknown:
            raise TypeError(f"unexpected keyword argument {unknown[0]!r} (the thresholds are {', '.join(known)})")
        return replace(thresholds or cls(), **overrides)


THRESHOLD_NAMES = tuple(f.name for f in fields(Thresholds))


def find_events(t: np.ndarray, y: np.ndarray, *, period_s: float | None = None, floor: float | None = None,
                open_end: bool = False, thresholds: Thresholds | None = None,
                **overrides) -> tuple[list[Event], float]:
    """The free decays in one stretch of samples (no gaps inside), and the noise floor used.

    Parameters
    ----------
    t, y : arrays
        Times [s] (increasing) and the signal.
    period_s : float, optional
        The line's period [s]; the envelope is the RMS over blocks of one period. Default: the
        dominant period of these samples.
    thresholds : Thresholds, optional
        ``on_ratio``, ``off_ratio``, ``rise_ratio``, ``min_blocks``; each may also be given by name
        (``**overrides``).
    floor : float, optional
        The noise floor's RMS, when known (``scan`` carries it from chunk to chunk).
    open_end : bool
        More samples follow (the next chunk): a decay still running at the end is reported
        however short, so that the caller carries it over.
    """
    th = Thresholds.of(thresholds, **overrides)
    on_ratio, off_ratio, rise_ratio, min_blocks = th.on_ratio, th.off_ratio, th.rise_ratio, th.min_blocks
    t, y = np.asarray(t, float), np.asarray(y, float)
    if period_s is None:
        period_s = line_period(t, y, on_ratio)
        if period_s is None:   # nothing rises above the noise: no excitation, no decay
            return [], float("nan") if floor is None else floor
    _check(period_s, on_ratio, off_ratio, rise_ratio, min_blocks)
    if t.size < 4:
        return [], float("nan") if floor is None else floor
    dt = float(np.median(np.diff(t)))
    b = max(2, int(round(period_s / dt)))
    nb = t.size // b
    if nb < min_blocks + 2:
        return [], float("nan") if floor is None else floor
    # the envelope of the line's own band only: hum, drift and other modes would raise the floor
    # and hide the decays (an octave either side of the line's frequency, zero-phase)
    lo, hi = 0.5 / period_s, 2.0 / period_s
    if hi < 0.45 / dt and y.size > 60 * b:
        from scipy.signal import butter, detrend, sosfiltfilt
        # the offset and drift out first, or the filter's start-up would look like an excitation
        y = sosfiltfilt(butter(2, [lo, hi], btype="band", fs=1.0 / dt, output="sos"), detrend(y, type="linear"),
                        padlen=min(y.size - 1, 8 * b))   # padded by reflection over 8 periods: calm edges
    yb = y[: nb * b].reshape(nb, b)
    # each block's RMS about its own mean: an offset or a slow drift does not count as motion
    rms = np.sqrt(np.mean((yb - yb.mean(axis=1, keepdims=True)) ** 2, axis=1))
    if floor is None:
        floor = float(np.quantile(rms, 0.10))
    if not floor > 0:
        floor = float(np.min(rms[rms > 0])) if np.any(rms > 0) else 1.0
    on, off = on_ratio * floor, off_ratio * floor
    events, j = [], 0
    while j < nb:
        # an excitation rises above "on", and by rise_ratio over the lowest of the blocks before it:
        # the tail of a decay wandering about the threshold is not a new one
        before = rms[max(0, j - 3):j].min() if j >= 1 else 0.0
        if rms[j] <= on or (j >= 1 and (rms[j] <= rise_ratio * before or rms[j] - before <= 0.5 * on)):
            j += 1
            continue
        # already moving when the stretch begins: its excitation (and the band filter's start-up)
        # unseen, so it is followed like a decay but not reported
        unseen = j < 2
        peak = j   # the excitation rises to a peak; the free decay starts after it
        while peak + 1 < nb and rms[peak + 1] > rms[peak]:
            peak += 1
        start = peak + 1
        if start >= nb:   # still rising at the stretch's end: its free decay, if any, is in the next one
            if open_end and not unseen:
                i0 = peak * b
                events.append(Event(float(t[i0]), float(t[-1]), float(np.sqrt(2) * rms[peak]), "log end"))
            break
        end, ended, low, m = None, None, rms[start], start
        while m < nb:
            if rms[m] <= off:
                end, ended = m, "noise"
                break
            if rms[m] > rise_ratio * low and rms[m] - low > on:   # new energy, more than noise can add
                end, ended = m - 1, "excitation"
                break
            if (m - start) * b * dt > MAX_EVENT_S:
                end, ended = m, "too long"
                break
            low = min(low, rms[m])
            m += 1
        if end is None:
            end, ended = nb - 1, "log end"
        # a decay cut by the stretch's end after a few periods is no decay to fit (nor is the band
        # filter's settling at that end)
        short = ended == "log end" and end - start + 1 < 2 * min_blocks
        if ended == "log end" and open_end and not unseen:
            short = False   # still running into the next chunk: the caller carries it
        if (end - start + 1 >= min_blocks or (open_end and ended == "log end")) and not unseen and not short:
            i0, i1 = start * b, min((end + 1) * b, t.size) - 1
            events.append(Event(float(t[i0]), float(t[i1]), float(np.sqrt(2) * rms[start]), ended))
        j = end + 1 if ended == "excitation" else max(end + 1, j + 1)
    return events, floor


def _chunks(path: Path, time, signal, time_unit, fmt, layout: dict | None = None):
    """(t, y) a chunk at a time: text logs by CHUNK_ROWS rows; other formats read whole. ``layout``:
    a text file's ``sep``, ``decimal``, ``header`` and a ``rate_hz`` for a log without a time column."""
    layout = dict(layout or {})
    rate = layout.pop("rate_hz", None)
    if path.is_dir() or format_of(path, fmt) != "csv":
        sig = read_signal(path, time=time, signal=signal, time_unit=time_unit, fmt=fmt, rate_hz=rate, **layout)
        yield sig.t, sig.y, sig
        return
    import pandas as pd

    table = open_table(path, **layout)
    if rate is None:
        tcol, ycol = _choose(table.columns, str(path), time, signal)
        wanted = [tcol, ycol]
    else:
        tcol, ycol = signal_column(table, str(path), signal, rate)
        if tcol is None:          # every line a sample, a blank one too (dropped): the times stay right
            wanted, table = [ycol], replace(table, keep_blank=True)
        else:                     # the log has its time: the rate must agree with it (checked below)
            wanted = [tcol, ycol]
    unit = time_unit_alias(time_unit) if time_unit else (time_unit_of(tcol) if tcol else None) or "s"
    idx = [table.columns.index(c) for c in wanted]
    order = sorted(set(idx))
    kw = pandas_args(table)
    kw.update(header=table.pandas_header, usecols=order, chunksize=CHUNK_ROWS, dtype="float64")
    n = 0
    for frame in pd.read_csv(path, **kw):
        cols = [frame.iloc[:, order.index(i)].to_numpy() for i in idx]
        if len(cols) == 2:
            t, y = to_seconds(cols[0], unit), cols[1]
            if rate is not None and n == 0 and t.size > 1:
                step = float(np.nanmedian(np.diff(t)))
                if not rate_agrees(step, rate):
                    raise InputError(f"{path}: its time column {tcol!r} steps by {step:.6g} s, not the rate_hz "
                                     f"given ({rate:g} Hz); the rate is for a log without a time: leave it out")
        else:
            t, y = (n + np.arange(cols[0].size)) / rate, cols[0]
        n += cols[0].size
        keep = np.isfinite(t) & np.isfinite(y)
        yield t[keep], y[keep], None


def scan(path, *, time=None, signal=None, time_unit=None, fmt=None, gap_periods: float = 5.0, layout=None,
         **kw) -> dict:
    """The events of a long log read a chunk at a time: ``{"events": [...], "floor": …, "gaps": n,
    "samples": n, "max_held": rows}``; ``max_held`` is the most rows held at once (chunk + carry)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    return _scan(((t, y) for t, y, _ in _chunks(path, time, signal, time_unit, fmt, layout)), str(path),
                 gap_periods, **kw)


def scan_arrays(t, y, *, gap_periods: float = 5.0, **kw) -> dict:
    """``scan`` on arrays already in memory."""
    return _scan(iter([(np.asarray(t, float), np.asarray(y, float))]), "arrays", gap_periods, **kw)


def _scan(chunks, label: str, gap_periods: float, **kw) -> dict:
    events: list[Event] = []
    carry_t, carry_y = np.zeros(0), np.zeros(0)
    floor, gaps, samples, max_held, last_t = None, 0, 0, 0, None
    period = kw.pop("period_s", None)
    resume = [-np.inf]   # the end of the last event reported: a carried stretch repeats what came before

    def close(t, y, final, by="log end"):
        """Find events in a stretch; return the samples to carry (from the last open event's start).
        ``final``: nothing follows the stretch (``by`` says why: a gap, or the log's end)."""
        nonlocal floor
        found, fl = find_events(t, y, floor=floor, period_s=period, open_end=not final, **kw)
        if floor is None and np.isfinite(fl):
            floor = fl
        found = [e for e in found if e.start_s > resume[0]]   # not again what an earlier stretch gave
        if not final and found and found[-1].ended == "log end":   # still decaying: carry it over
            keep = found.pop()
            # carried over from a few periods before it: its excitation is seen again, and the band
            # filter's start-up at the next stretch's edge falls before it
            i = int(np.searchsorted(t, keep.start_s - 8 * period))
            resume[0] = (found[-1].end_s if found else resume[0])
            events.extend(found)
            return max(i, 0)
        events.extend(Event(e.start_s, e.end_s, e.amplitude, by if e.ended == "log end" else e.ended)
                      for e in found)
        if found:
            resume[0] = found[-1].end_s
        if not final:   # the next chunk starts with a few quiet periods of this one, so that an
            # excitation right at the chunk's edge is seen rising (and the filter starts up before it)
            return int(np.searchsorted(t, t[-1] - 8 * period))
        return len(t)

    for t, y in chunks:
        if t.size == 0:
            continue
        if last_t is not None and t[0] <= last_t:
            raise InputError(f"{label}: time goes backwards between chunks ({t[0]:g} s after {last_t:g} s)")
        samples += t.size
        last_t = float(t[-1])
        if period is None:
            period = line_period(t, y, kw.get("on_ratio", 8.0))
            if period is None:   # nothing but noise so far: no event; the last 10 s go on with the next
                keep = t >= t[-1] - 10.0
                carry_t, carry_y = t[keep], y[keep]
                continue
        t, y = np.concatenate([carry_t, t]), np.concatenate([carry_y, y])
        max_held = max(max_held, t.size)
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            raise InputError(f"{label}: time must increase strictly (t = {t[i + 1]:g} s after {t[i]:g} s)")
        step = float(np.median(dt))
        cuts = np.flatnonzero(dt > gap_periods * step) + 1   # a sensor restart or lost data: a gap
        gaps += cuts.size
        bounds = [0, *cuts.tolist(), t.size]
        for a, b in zip(bounds[:-2], bounds[1:-1]):
            close(t[a:b], y[a:b], final=True, by="gap")     # a stretch before a gap is over
        a = bounds[-2]
        i = close(t[a:], y[a:], final=False)
        carry_t, carry_y = t[a + i:], y[a + i:]
        if carry_t.size and carry_t[-1] - carry_t[0] > MAX_EVENT_S + 60:
            carry_t, carry_y = carry_t[-1:], carry_y[-1:]
    if carry_t.size:
        close(carry_t, carry_y, final=True)
    events.sort(key=lambda e: e.start_s)
    return {"events": events, "floor": floor, "period_s": period, "gaps": gaps, "samples": samples,
            "max_held": max_held}


def event_samples(path, events: list[Event], *, time=None, signal=None, time_unit=None, fmt=None,
                  layout=None) -> list:
    """Each event's (t, y), cut from the log in one more pass a chunk at a time."""
    out: list = [([], []) for _ in events]
    starts = np.array([e.start_s for e in events])
    ends = np.array([e.end_s for e in events])
    for t, y, _ in _chunks(Path(path), time, signal, time_unit, fmt, layout):
        if t.size == 0:
            continue
        for i in np.flatnonzero((ends >= t[0]) & (starts <= t[-1])):
            sel = (t >= starts[i]) & (t <= ends[i])
            out[i][0].append(t[sel])
            out[i][1].append(y[sel])
    return [(np.concatenate(a) if a else np.zeros(0), np.concatenate(b) if b else np.zeros(0)) for a, b in out]


EVENT_COLUMNS = ("input", "event", "start_s", "end_s", "initial_amplitude", "ended", "omega_n", "omega_n_stderr",
                 "zeta", "zeta_stderr", "f_n", "k", "k_stderr", "c", "c_stderr", "snr_db", "error")


def fit_events(path, *, time=None, signal=None, time_unit=None, fmt=None, jobs: int = 1, progress=None,
               **options) -> dict:
    """Find every free decay in a long log and fit each: the event table and ζ, ωn against amplitude.

    ``options`` go to ``fitting.fit`` for every event (``mass_kg``, ``method`` …), except the
    event thresholds (``on_ratio`` 8, ``off_ratio`` 2, ``rise_ratio`` 1.5, ``min_blocks``; see
    ``Thresholds``), which go to the scan; ``layout`` is a text log's ``sep``, ``decimal``, ``header``
    and ``rate_hz`` (as for ``read``). Returns
    ``{"input", "events": [row, …] (EVENT_COLUMNS), "scan": {...}, "trend": {...}}``.
    """
    th = {k: options.pop(k) for k in THRESHOLD_NAMES if k in options}
    layout = options.pop("layout", None)
    found = scan(path, time=time, signal=signal, time_unit=time_unit, fmt=fmt, layout=layout, **th)
    evs = found["events"]
    rows = []
    if evs:
        segs = event_samples(path, evs, time=time, signal=signal, time_unit=time_unit, fmt=fmt, layout=layout)
        fs = fit_many(segs, jobs=jobs, progress=progress, **options)
        runs, errors = iter(fs.runs), iter(fs.errors)
        for i, (e, (kind, _)) in enumerate(zip(evs, fs.order)):
            row = dict.fromkeys(EVENT_COLUMNS)
            row.update(input=str(path), event=i + 1, start_s=e.start_s, end_s=e.end_s, initial_amplitude=e.amplitude,
                       ended=e.ended, error="")
            if kind == "run":
                r = next(runs)
                for q in ("omega_n", "zeta", "k", "c"):
                    p = r.params.get(q)
                    if p is not None:
                        row[q] = p.value
                        if f"{q}_stderr" in row:
                            row[f"{q}_stderr"] = p.stderr
                row["f_n"] = r.params["f_n"].value if "f_n" in r.params else None
                row["snr_db"] = r.snr_db
            else:
                row["error"] = next(errors)[1].replace(f"source {i + 1}: ", "")
                row["ended"] = "not a decay"   # a burst the fit finds no damped oscillation in
            rows.append(row)
    return {"input": str(path), "events": rows, "scan": {k: v for k, v in found.items() if k != "events"},
            "trend": amplitude_trend(rows)}


def amplitude_trend(rows: list[dict]) -> dict:
    """ζ and ωn against the initial amplitude across the complete (not truncated) events: the slope
    per decade of amplitude, by least squares, with its standard error (a linear line: zero)."""
    out = {}
    ok = [r for r in rows if r.get("omega_n") is not None and r["ended"] == "noise" and r["initial_amplitude"] > 0]
    if len(ok) < 3:
        return out
    x = np.log10([r["initial_amplitude"] for r in ok])
    if np.ptp(x) <= 0:
        return out
    for q in ("zeta", "omega_n"):
        y = np.array([r[q] for r in ok], float)
        sxx = float(np.sum((x - x.mean()) ** 2))
        slope = float(np.sum((x - x.mean()) * (y - y.mean())) / sxx)
        s2 = float(np.sum((y - y.mean() - slope * (x - x.mean())) ** 2)) / (len(x) - 2)
        out[q] = {"per_decade": slope, "stderr": float(np.sqrt(s2 / sxx)), "events": len(ok)}
    return out


def events_figure(doc: dict):
    """ζ and ωn of each event against its initial amplitude (complete events filled, truncated open)."""
    fig = new_figure((7, 6))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, q, label in ((axes[0], "zeta", "ζ [1]"), (axes[1], "omega_n", "ωn [rad/s]")):
        for done, style in ((True, "o"), (False, "o")):
            pts = [r for r in doc["events"] if r.get(q) is not None and (r["ended"] == "noise") == done]
            if pts:
                ax.errorbar([r["initial_amplitude"] for r in pts], [r[q] for r in pts],
                            [r.get(f"{q}_stderr") or 0 for r in pts], fmt=style, ms=4, capsize=2,
                            mfc=None if done else "none", label="complete" if done else "truncated")
        ax.set_ylabel(label)
        ax.set_xscale("log")
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("initial amplitude (envelope)")
    axes[0].set_title(f"{Path(doc['input']).name}: {len(doc['events'])} events", fontsize=10)
    return fig


def format_events(doc: dict) -> str:
    lines = [f"{doc['input']}: {len(doc['events'])} free decay(s) in {doc['scan']['samples']} samples "
             f"(period {doc['scan']['period_s']:.4g} s, noise floor {doc['scan']['floor']:.3g} RMS, "
             f"{doc['scan']['gaps']} gap(s))" if doc["scan"].get("period_s") else f"{doc['input']}: no free decay",
             f"  {'#':>4}{'start s':>12}{'end s':>12}{'amplitude':>11}{'ωn rad/s':>11}{'ζ':>10}{'k N/m':>10}  ended"]
    for r in doc["events"]:
        def f(v, spec):
            return format(v, spec) if isinstance(v, (int, float)) else "—".rjust(int(spec[1:].split(".")[0]))
        lines.append(f"  {r['event']:>4}{r['start_s']:>12.2f}{r['end_s']:>12.2f}{f(r['initial_amplitude'], '>11.4g')}"
                     f"{f(r['omega_n'], '>11.4f')}{f(r['zeta'], '>10.5f')}{f(r['k'], '>10.1f')}  "
                     + (r["ended"] if r["ended"] == "noise" else f"{r['ended']} (truncated)")
                     + (f"  error: {r['error']}" if r["error"] else ""))
    for q, t in doc["trend"].items():
        lines.append(f"  {q} per decade of amplitude: {t['per_decade']:+.3g} ± {t['stderr']:.2g} "
                     f"({t['events']} complete events; a linear line gives 0)")
    return "\n".join(lines)


def write_events(rows: list[dict], path) -> None:
    """The event table as .csv or .parquet, columns EVENT_COLUMNS in that order."""
    import pandas as pd
    path = Path(path)
    if path.suffix.lower() not in (".csv", ".parquet"):
        raise ParameterError(f"table: {path} must end in .csv or .parquet")
    frame = pd.DataFrame(rows, columns=list(EVENT_COLUMNS))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.part")
    (frame.to_csv(tmp, index=False, float_format="%.10g") if path.suffix.lower() == ".csv"
     else frame.to_parquet(tmp, index=False))
    tmp.replace(path)
