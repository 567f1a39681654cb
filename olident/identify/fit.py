"""Fitting records: from a file, a Recording folder or arrays to a ``FitResult``.

This is where a record's own knowledge (run.json's load and sag, the reader's warnings) meets the
identification: ``fit`` reads, fits and tags the result with where it came from; ``fit_many``
does that for several records of one test and aggregates them.
"""
from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from olident.choices import DAMPING_MODELS
from olident.common.checks import is_number as _number, within
from olident.errors import InputError, OlidentError, ParameterError
from olident.identify.methods import METHODS
from olident.identify.pipeline import identify
from olident.identify.result import FitResult
from olident.io.recording import Signal, read_signal

log = logging.getLogger(__name__)
OFFSETS = ("auto", "constant")

Source = "str | Path | Signal | tuple[np.ndarray, np.ndarray]"


MASS_RANGE_KG = (1e-6, 1e6)   # a milligram to a thousand tonnes: anything a bench can weigh
SAG_RANGE_M = (1e-9, 1e3)
CHECKED = {"mass_kg": None, "mass_sd_kg": 0.0, "sag_m": None, "method": "nls", "modes": 1, "start_s": None,
           "end_s": None, "offset": "auto", "skip_rows": None, "model": "viscous"}   # the options check_options knows, defaults


def check_options(**options) -> None:
    """Refuse option values outside their range, naming the parameter.

    Parameters
    ----------
    **options
        Any of ``CHECKED`` (``mass_kg``, ``mass_sd_kg``, ``sag_m``, ``method``, ``modes``,
        ``start_s``, ``end_s``, ``offset``, ``skip_rows``, ``model``); those not given take their defaults.

    Raises
    ------
    TypeError
        An option check_options does not know.
    ParameterError
        A value out of range.
    """
    unknown = [k for k in options if k not in CHECKED]
    if unknown:
        raise TypeError(f"check_options() got an unexpected keyword argument {unknown[0]!r}")
    o = {**CHECKED, **options}
    mass_kg, mass_sd_kg, sag_m, method, modes = o["mass_kg"], o["mass_sd_kg"], o["sag_m"], o["method"], o["modes"]
    start_s, end_s, offset, skip_rows = o["start_s"], o["end_s"], o["offset"], o["skip_rows"]
    within("mass_kg", mass_kg, MASS_RANGE_KG[0], MASS_RANGE_KG[1], "kg")
    within("sag_m", sag_m, SAG_RANGE_M[0], SAG_RANGE_M[1], "m")
    if not (_number(mass_sd_kg) and math.isfinite(mass_sd_kg) and mass_sd_kg >= 0):
        raise ParameterError(f"mass_sd_kg must be a finite number, 0 or more, not {mass_sd_kg!r}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if modes not in (1, 2):
        raise ParameterError(f"modes must be 1 or 2, not {modes!r}")
    if o["model"] not in DAMPING_MODELS:
        raise ParameterError(f"model must be one of {', '.join(DAMPING_MODELS)}, not {o['model']!r}")
    if o["model"] == "coulomb" and (method != "nls" or modes != 1):
        raise ParameterError(f"model coulomb is fitted by the nls method with one mode, not method {method!r} "
                             f"with modes={modes!r}")
    if offset not in OFFSETS:
        raise ParameterError(f"offset must be one of {', '.join(OFFSETS)}, not {offset!r}")
    if skip_rows is not None and (not isinstance(skip_rows, int) or skip_rows < 0):
        raise ParameterError(f"skip_rows must be 0 or more, not {skip_rows!r}")
    for name, v in (("start_s", start_s), ("end_s", end_s)):
        if v is not None and not (_number(v) and math.isfinite(v)):
            raise ParameterError(f"{name} must be a finite time in seconds, not {v!r}")
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise ParameterError(f"end_s {end_s:g} must be after start_s {start_s:g}")


_BLAS = []   # threadpoolctl's controller, made at the first fit (numpy's and scipy's BLAS loaded by then)


def one_blas_thread():
    """A fit's matrices are tall and thin (N × a few parameters): BLAS threads only contend, on
    this machine 2–6× slower than one thread (benchmarks/fit_batch.py), worse beside other work.

    One controller serves every fit: ``threadpool_limits`` scans the loaded libraries each time it
    is called (2–3 ms, a tenth of a small fit), the controller's ``limit`` only sets the count."""
    if not _BLAS:
        from threadpoolctl import ThreadpoolController
        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


def _as_signal(source, time, signal, unit, read_kw: dict) -> Signal:
    """``source`` as a Signal; ``read_kw`` is read_signal's layout (skip_rows, time_unit, fmt, sep,
    decimal, header, rate_hz)."""
    if isinstance(source, Signal):
        return source
    for name, v in (("time", time), ("signal", signal)):
        if v is not None and not isinstance(v, (str, int)) or isinstance(v, bool):
            raise ParameterError(f"{name} must be a column name or a 0-based index, not {v!r}")
    if isinstance(source, (str, Path)):
        return read_signal(source, time=None if time is None else str(time),
                           signal=None if signal is None else str(signal), **read_kw)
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
        hum: bool = True, offset: str = "auto", fmt: str | None = None, sep: str | None = None,
        decimal: str | None = None, header: bool | None = None, rate_hz: float | None = None,
        model: str = "viscous") -> FitResult:
    """Identify ωn, ζ and, given a mass, k and c of one free decay.

    Parameters
    ----------
    source : str, Path, Signal or (t, y)
        A delimited text file (comma, semicolon, tab or spaces; a header row or none), a Recording folder, a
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
        extension; see ``olident.io.formats``.
    sep, decimal, header : optional
        A delimited file's separator (``,`` ``;`` ``tab`` ``space``), decimal mark (``.`` ``,``)
        and whether it has a header row; found from the file when None (``olident.read``).
    rate_hz : float, optional
        The sample rate [Hz] of a record without a time column: its time is i / rate_hz.
    model : {"viscous", "coulomb"}
        The damping fitted: viscous (default; a test for dry friction runs beside it with the
        diagnostics), or viscous with dry (Coulomb) friction, giving the friction displacement
        d = F/k (``friction_d``) and with a mass and a length unit the force F (``friction_N``).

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
                  start_s=start_s, end_s=end_s, offset=offset, skip_rows=skip_rows, model=model)
    sig = _as_signal(source, time, signal, unit, dict(skip_rows=skip_rows, time_unit=time_unit, fmt=fmt, sep=sep,
                                                      decimal=decimal, header=header, rate_hz=rate_hz))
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
                       drift=offset == "auto", model=model)
    where = str(source) if isinstance(source, (str, Path)) else (None if sig.source == "arrays" else sig.source)
    return replace(res, input=where, signal=sig.signal_column,
                   time_column=sig.time_column, time_unit=sig.time_unit, mass_kg=mass,
                   mass_sd_kg=mass_sd_kg if mass is not None else None,
                   warnings=tuple(sig.warnings) + tuple(extra_warnings) + tuple(res.warnings))


def fit_one(src, label: str, options: dict) -> tuple[str, object]:
    """One record: ("run", FitResult) or ("error", message). A module-level function, so that a
    worker process (or a Dask worker) can run it."""
    try:
        return "run", fit(src, **options)
    except OlidentError as exc:
        msg = str(exc)
        return "error", msg if msg.startswith(label) else f"{label}: {msg}"
    except MemoryError:   # a record larger than this machine holds: the input, not a bug
        return "error", (f"{label}: not enough memory to read and fit it; fit a stretch of it (start_s, "
                         "end_s) or use a machine with more memory")
    except Exception as exc:  # a bug of ours: say so plainly, keep going with the other records
        log.debug("internal error on %s", label, exc_info=True)
        return "error", (f"{label}: internal error ({type(exc).__name__}: {exc}); please report it "
                         "with this input")


