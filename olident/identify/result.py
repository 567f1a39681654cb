"""Result types of the identification, with JSON-safe plain-data views (``to_dict``) and back
(``FitResult.from_json``)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from statistics import NormalDist
from typing import NamedTuple

import numpy as np

from olident._version import __version__
from olident.common.checks import is_number
from olident.common.deprecation import RenamedReport
from olident.common.jsonsafe import json_number as _num, json_text, plain
from olident.errors import InputError, OlidentError, ParameterError
from olident.identify import decay, friction
from olident.identify.plots import fit_figure
from olident.identify.text import format_single, html_table
from olident.io.schemas import FIT, loaded, result_document

UNITS = {"friction_N": "N", "omega_n": "rad/s", "omega_d": "rad/s", "f_n": "Hz", "zeta": "1", "alpha": "1/s",
         "k": "N/m", "c": "N*s/m", "omega_n_2": "rad/s", "f_n_2": "Hz", "zeta_2": "1",
         "K1": "1/s", "K2": "1/s^2"}


def _nan(x) -> float:
    """A number read back from JSON: null is NaN."""
    return float("nan") if x is None else float(x)


def _matrix(rows) -> np.ndarray:
    return np.array([[_nan(v) for v in row] for row in rows], float).reshape(len(rows), -1)


@dataclass(frozen=True)
class Param:
    """A fitted quantity: its value and standard error in ``unit``.

    Attributes
    ----------
    value, stderr : float
        NaN when not determined.
    unit : str
    determined : bool
        False: the record cannot fix this quantity.
    stderr_statistical, stderr_systematic : float or None
        When the estimate moves with the window start beyond its noise (``FitResult.start_sweep``):
        the statistical part and the systematic term, ``stderr`` being their root sum of squares.
        None otherwise (``stderr`` is then statistical only).
    """
    value: float
    stderr: float
    unit: str
    determined: bool = True   # False: the record cannot fix this quantity (value and stderr NaN)
    stderr_statistical: float | None = None
    stderr_systematic: float | None = None

    def __post_init__(self):   # plain floats, whatever numpy type the estimate came as
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(self, "stderr", float(self.stderr))
        for name in ("stderr_statistical", "stderr_systematic"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, float(getattr(self, name)))

    def to_dict(self) -> dict:
        d = {"value": _num(self.value), "stderr": _num(self.stderr), "unit": self.unit}
        if not self.determined:
            d["determined"] = False
        if self.stderr_systematic is not None:
            d["stderr_statistical"] = _num(self.stderr_statistical)
            d["stderr_systematic"] = _num(self.stderr_systematic)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Param":
        """The inverse of ``to_dict``."""
        sys_sd = d.get("stderr_systematic")
        return cls(_nan(d["value"]), _nan(d["stderr"]), d["unit"], bool(d.get("determined", True)),
                   None if sys_sd is None else _nan(d.get("stderr_statistical")),
                   None if sys_sd is None else _nan(sys_sd))


class _Record:
    """A small frozen record that also reads as the dict it was (``r.stiffness["ratio"]``)."""

    def to_dict(self) -> dict:
        """Plain, JSON-safe data."""
        return plain({f.name: getattr(self, f.name) for f in fields(self)})

    def __getitem__(self, key: str):
        if key not in self.to_dict():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default=None):
        """The field ``key``, or ``default`` when there is none (as ``dict.get``)."""
        return getattr(self, key) if key in self.to_dict() else default

    def keys(self):
        """The field names (as ``dict.keys``)."""
        return self.to_dict().keys()

    @classmethod
    def from_dict(cls, d: dict | None):
        """The inverse of ``to_dict`` (None for None)."""
        if d is None:
            return None
        names = [f.name for f in fields(cls)]
        return cls(**{k: (_nan(v) if v is None and k in cls._numbers else v) for k, v in d.items() if k in names})

    _numbers: tuple = ()


@dataclass(frozen=True)
class Stiffness(_Record):
    """The static-stiffness check: dynamic k against m·g/sag.

    Attributes
    ----------
    dynamic_N_m, static_N_m : float
        k = m·ωn² and m·g/sag [N/m].
    ratio : float
        dynamic / static.
    sag_m : float
        The static sag given [m].
    """
    dynamic_N_m: float
    static_N_m: float
    ratio: float
    sag_m: float
    _numbers = ("dynamic_N_m", "static_N_m", "ratio", "sag_m")


@dataclass(frozen=True)
class Undetermined(_Record):
    """Why ζ and c are not given: the decay rate, its sd and what the window holds.

    Attributes
    ----------
    alpha_estimate, alpha_stderr : float
        The fitted decay rate and its sd [1/s].
    time_constants_in_window : float
        α times the window's length.
    zeta_upper_95 : float
        The 95 % upper limit on ζ.
    zeta_crlb, alpha_crlb : float
        The Cramér–Rao bounds of ζ and α.
    """
    alpha_estimate: float
    alpha_stderr: float
    time_constants_in_window: float
    zeta_upper_95: float
    zeta_crlb: float
    alpha_crlb: float
    _numbers = ("alpha_estimate", "alpha_stderr", "time_constants_in_window", "zeta_upper_95", "zeta_crlb",
                "alpha_crlb")


@dataclass(frozen=True)
class SecondMode(_Record):
    """A second line: fitted with ``modes=2`` (``fitted``), or seen in the residuals (a warning).

    Attributes
    ----------
    f_hz, amplitude : float
        Its frequency [Hz] and amplitude [the signal's unit].
    false_alarm, below_main_db : float or None
        Seen in the residuals: the periodogram peak's false-alarm probability and how far below
        the main mode it stands [dB].
    unit : str or None
        Fitted: the amplitude's unit.
    fitted : bool
        Fitted jointly with the main mode (its ωn, ζ are then the ``*_2`` parameters).
    """
    f_hz: float
    amplitude: float
    false_alarm: float | None = None
    below_main_db: float | None = None
    unit: str | None = None
    fitted: bool = False
    _numbers = ("f_hz", "amplitude")

    def to_dict(self) -> dict:
        """Plain data, the keys each kind had: fitted ``f_hz, amplitude, unit, fitted``; seen
        ``f_hz, amplitude, false_alarm, below_main_db``."""
        keys = ("f_hz", "amplitude", "unit", "fitted") if self.fitted else \
            ("f_hz", "amplitude", "false_alarm", "below_main_db")
        return plain({k: getattr(self, k) for k in keys})

    @classmethod
    def of(cls, d: dict) -> "SecondMode":
        """From the pipeline's dict (its ``quantities`` are the ``*_2`` parameters, not kept here)."""
        return cls.from_dict({k: v for k, v in d.items() if k != "quantities"})


@dataclass(frozen=True)
class Friction(_Record):
    """Dry (Coulomb) friction beside the viscous damping: the test, and the fit with both.

    Attributes
    ----------
    kind : str
        The signal's kind the model was written for: ``displacement``, ``velocity`` or
        ``acceleration`` (from its unit; an unknown unit is taken for a displacement).
    d, d_stderr : float
        The friction displacement d = F/k (the shift of the equilibrium while moving) in ``d_unit``.
    d_unit : str
        The displacement's unit: the signal's for a displacement, ``m`` for a velocity or
        acceleration in a known unit (else the signal's unit·s or ·s²).
    force_N, force_stderr_N : float or None
        F = k·d [N], with a mass and a known length unit.
    z, p_value : float
        The likelihood-ratio test of the viscous decay against viscous + Coulomb: z = sign(d)·√Δχ²,
        normal under a purely viscous line; p one-sided.
    detected : bool
        z above ``DETECT_Z`` (3.29).
    share : float
        Friction's share of the amplitude lost over the first half cycle.
    zeta, zeta_stderr : float
        ζ of the viscous part fitted beside the friction.
    stopped_s : float or None
        Where the motion stopped in the window (the spring no longer beats the friction) [s].
    fitted : bool
        The reported parameters are this model's (``model="coulomb"``), not the viscous fit's.
    """
    kind: str
    d: float
    d_stderr: float
    d_unit: str
    force_N: float | None
    force_stderr_N: float | None
    z: float
    p_value: float
    detected: bool
    share: float
    zeta: float
    zeta_stderr: float
    stopped_s: float | None = None
    fitted: bool = False
    _numbers = ("d", "d_stderr", "z", "p_value", "share", "zeta", "zeta_stderr")


@dataclass(frozen=True)
class Covariance:
    """A covariance (or correlation) matrix of named quantities.

    Attributes
    ----------
    names : tuple of str
        The quantities, in the matrix's order.
    matrix : ndarray
        Symmetric, positive semi-definite, in the quantities' units (NaN rows and columns for a
        quantity the record does not determine).
    """
    names: tuple[str, ...]
    matrix: np.ndarray = field(compare=False)

    def __getitem__(self, pair: tuple[str, str]) -> float:
        """The entry of two quantities, ``cov["k", "c"]``; a KeyError names what it holds."""
        missing = [n for n in pair if n not in self.names]
        if missing:
            why = " (k and c need a mass)" if set(missing) & {"k", "c"} else ""
            raise KeyError(f"no {missing[0]!r} in this covariance{why}; it holds {', '.join(self.names)}")
        i, j = (self.names.index(n) for n in pair)
        return float(self.matrix[i, j])

    def without(self, names) -> "Covariance":
        """The same matrix with the rows and columns of ``names`` NaN (not determined)."""
        m = np.array(self.matrix, float)
        for n in names:
            if n in self.names:
                i = self.names.index(n)
                m[i, :] = m[:, i] = np.nan
        return Covariance(self.names, m)

    def correlation(self) -> "Covariance":
        """The correlation matrix: covariance / (sd_i·sd_j), its diagonal 1 (NaN where an sd is 0 or NaN)."""
        sd = np.sqrt(np.diag(self.matrix))
        with np.errstate(invalid="ignore", divide="ignore"):
            r = self.matrix / np.outer(sd, sd)
        r = np.clip(r, -1.0, 1.0)
        for i, v in enumerate(sd):
            if v > 0:
                r[i, i] = 1.0
        return Covariance(self.names, r)

    def to_dict(self) -> dict:
        """``{"names": [...], "matrix": [[...], ...]}`` (NaN as null)."""
        return {"names": list(self.names), "matrix": plain(self.matrix)}

    @classmethod
    def from_dict(cls, d: dict | None) -> "Covariance | None":
        """The inverse of ``to_dict`` (None for None)."""
        return None if d is None else cls(tuple(d["names"]), _matrix(d["matrix"]))


class Band(NamedTuple):
    """The fitted curve and its pointwise confidence band (see ``FitResult.eval``)."""
    value: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    level: float


@dataclass(frozen=True)
class DecayModel:
    """The fitted decay as a function of time: what ``FitResult.eval`` evaluates.

    y(t) = decay.model(t − t_ref_s, theta) + Σ poly_k·column_k(t − t_ref_s), the columns the drift
    polynomial's and the steady lines' (``decay.poly_columns``).

    Attributes
    ----------
    t_ref_s : float
        The window's start on the input's time axis [s].
    theta : ndarray
        ``decay.model`` parameters of the raw samples.
    poly : ndarray
        Drift (Legendre) and steady-line (cos, sin) coefficients.
    span_s : float
        The drift polynomial's span [s].
    lines_hz : tuple of float
        Steady lines fitted with the decay.
    theta_cov : ndarray or None
        The covariance of ``theta`` (the nls method only; None for the others).
    friction : dict or None
        With ``model="coulomb"``: ``{"kind", "p", "rest"}`` of ``friction.response``, whose
        parameters p then replace θ (``theta_cov`` is p's covariance).
    """
    t_ref_s: float
    theta: np.ndarray = field(compare=False)
    poly: np.ndarray = field(compare=False)
    span_s: float = 1.0
    lines_hz: tuple = ()
    theta_cov: np.ndarray | None = field(default=None, compare=False)
    friction: dict | None = field(default=None, compare=False)

    def _curve(self, tau: np.ndarray) -> np.ndarray:
        if self.friction is None:
            return decay.model(tau, self.theta)
        f = self.friction
        return friction.response(tau, np.asarray(f["p"], float), f["kind"], rest=f.get("rest"))

    def __call__(self, t) -> np.ndarray:
        tau = np.asarray(t, float) - self.t_ref_s
        y = self._curve(np.atleast_1d(tau)).reshape(np.shape(tau))
        if self.poly.size:
            deg = int(self.poly.size - 2 * len(self.lines_hz))
            y = y + decay.poly_columns(tau, deg, self.span_s, self.lines_hz) @ self.poly
        return y

    def sd(self, t) -> np.ndarray:
        """The standard deviation of the fitted curve at ``t`` from θ's covariance (delta method)."""
        if self.theta_cov is None:
            raise OlidentError("no covariance of the full parameter vector: a confidence band needs the nls "
                               "method (the other methods give the pole's covariance only)")
        tau = np.atleast_1d(np.asarray(t, float)) - self.t_ref_s
        if self.friction is None:
            J = decay.jacobian(tau, self.theta)
        else:
            f = self.friction
            J = friction.jacobian(tau, np.asarray(f["p"], float), f["kind"], rest=f.get("rest"))
        var = np.einsum("ij,jk,ik->i", J, self.theta_cov, J)
        return np.sqrt(np.maximum(var, 0.0)).reshape(np.shape(t))

    def to_dict(self) -> dict:
        """Plain data: ``t_ref_s, theta, poly, span_s, lines_hz, theta_cov``."""
        return {"t_ref_s": _num(self.t_ref_s), "theta": plain(self.theta), "poly": plain(self.poly),
                "span_s": _num(self.span_s), "lines_hz": plain(self.lines_hz),
                "theta_cov": None if self.theta_cov is None else plain(self.theta_cov),
                **({"friction": plain(self.friction)} if self.friction is not None else {})}

    @classmethod
    def from_dict(cls, d: dict | None) -> "DecayModel | None":
        """The inverse of ``to_dict`` (None for None)."""
        if d is None:
            return None
        cov = d.get("theta_cov")
        return cls(_nan(d["t_ref_s"]), np.array([_nan(v) for v in d["theta"]]),
                   np.array([_nan(v) for v in d["poly"]], float), _nan(d["span_s"]),
                   tuple(float(f) for f in d["lines_hz"]), None if cov is None else _matrix(cov),
                   _friction_model(d.get("friction")))


@dataclass(frozen=True)
class Window:
    """The fitted window [s, the input's clock], the release found, and whether it was chosen automatically."""
    start_s: float
    end_s: float
    release_s: float
    transient_s: float
    automatic: bool
    start_reason: str = ""     # why the automatic start is where it is (empty when given)

    def to_dict(self) -> dict:
        """Plain data."""
        return plain(self.__dict__)

    @classmethod
    def from_dict(cls, d: dict) -> "Window":
        """The inverse of ``to_dict`` (a file written before ``start_reason`` existed reads with none)."""
        return cls(_nan(d["start_s"]), _nan(d["end_s"]), _nan(d["release_s"]), _nan(d["transient_s"]),
                   bool(d["automatic"]), str(d.get("start_reason", "")))


@dataclass(frozen=True)
class FitResult(RenamedReport):
    """One identified free decay: what ``olident.fit`` returns.

    Times are on the input's own time axis, in seconds.

    Attributes
    ----------
    params : dict of str to Param
        ``omega_n`` [rad/s], ``omega_d`` [rad/s], ``f_n`` [Hz], ``zeta`` [1], ``alpha`` [1/s], and
        with a mass ``k`` [N/m] and ``c`` [N·s/m]; each a value with its standard error.
    crlb : dict of str to float
        The Cramér–Rao bound (the smallest standard error any unbiased estimator can reach on this
        record) of each parameter, in its unit.
    window : Window
        The fitted window, the release found and whether the window was chosen automatically.
    snr_db, noise_sd : float
        Signal-to-noise ratio at the window's start [dB] and the noise standard deviation [unit].
    warnings : tuple of str
        Everything that changes how the numbers should be read.
    input, signal, time_column, time_unit : str or None
        Where the record came from (None for arrays).
    mass_kg, mass_sd_kg : float or None
        The vibrating mass k and c were computed with, and its standard uncertainty.
    stiffness, second_mode, undetermined : Stiffness, SecondMode, Undetermined or None
        The static-stiffness check, a second line, why ζ and c are not given (each also reads as
        a dict: ``r.stiffness["ratio"]``).
    covariance : Covariance or None
        The joint covariance of ωn, ωd, fn, ζ, α (and k, c with a mass, its uncertainty included)
        by the delta method from the main pole's; ``correlation`` is its correlation matrix.
    model : DecayModel or None
        The fitted curve's parameters (and θ's covariance for nls): what ``eval`` needs.
    friction : Friction or None
        The test for dry friction and the viscous + Coulomb fit (None when not run: no
        diagnostics, two modes).
    t, y, fitted : ndarray or None
        The samples kept for the fit and the fitted curve on the window's samples; for plots, not
        in the JSON (None on a result loaded with ``from_json``).
    """
    _TEXT_METHOD = "fit_report"   # report(), the old name, calls it
    method: str
    params: dict[str, Param]
    crlb: dict[str, float]
    window: Window
    snr_db: float
    noise_sd: float
    unit: str
    n_samples: int
    warnings: tuple[str, ...]
    amplitude_dependence: dict | None = None
    start_sweep: dict | None = None
    second_mode: SecondMode | None = None
    stiffness: Stiffness | None = None
    extra: dict = field(default_factory=dict)
    offset_model: dict | None = None        # the offset polynomial chosen for drift
    hum: list = field(default_factory=list)  # mains lines found and removed
    undetermined: Undetermined | None = None  # why ζ and c are not given, when they are not
    input: str | None = None                 # where the record came from (None: arrays)
    signal: str | None = None
    time_column: str | None = None
    time_unit: str = "s"
    mass_kg: float | None = None
    mass_sd_kg: float | None = None
    covariance: Covariance | None = None
    model: DecayModel | None = None
    friction: Friction | None = None
    # for plots; not serialised
    t: np.ndarray = field(default=None, repr=False, compare=False)
    y: np.ndarray = field(default=None, repr=False, compare=False)
    fitted: np.ndarray = field(default=None, repr=False, compare=False)
    theta: np.ndarray = field(default=None, repr=False, compare=False)

    def value(self, name: str) -> float:
        """The value of parameter ``name`` (``"k"``, ``"zeta"`` …) in its unit."""
        return self.params[name].value

    def summary(self) -> dict:
        """The result as plain data: the ``olident.fit/1`` document ``olident fit --json`` prints."""
        doc = {"schema": FIT, "kind": "run", "olident_version": __version__, "input": self.input,
               "signal": self.signal, "time_column": self.time_column, "time_unit": self.time_unit,
               "mass_kg": _num(self.mass_kg), "mass_sd_kg": _num(self.mass_sd_kg) if self.mass_kg is not None else None}
        doc.update(self.to_dict())
        return doc

    def fit_report(self) -> str:
        """The text ``olident fit`` prints for one run (named as lmfit names it).

        Returns
        -------
        str
        """
        return format_single(self)

    def text_report(self) -> str:
        """The same as ``fit_report()``: every result's text is ``text_report()``."""
        return self.fit_report()

    @property
    def correlation(self) -> Covariance | None:
        """The correlation matrix of the reported parameters (``covariance`` normalised; diagonal 1)."""
        return None if self.covariance is None else self.covariance.correlation()

    def eval(self, t, band: float | None = None):
        """The fitted decay model (with its drift and steady lines) at times ``t``.

        Parameters
        ----------
        t : float or array_like
            Times on the input's time axis [s] (the same clock as the record's, as the window's).
        band : float, optional
            A confidence level (0.95): return the pointwise band as well.

        Returns
        -------
        ndarray or Band
            The curve; with ``band``, ``Band(value, lower, upper, level)``: value ∓ z·sd, sd from
            the covariance of θ (amplitudes, pole, offset) by the delta method with the model's
            Jacobian. The band covers θ's uncertainty only: the drift polynomial's and steady
            lines' coefficients count as known, and only the nls method gives θ's covariance.

        Raises
        ------
        OlidentError
            No model (a result built by hand), or a band asked of a method without θ's covariance.
        """
        if self.model is None:
            raise OlidentError("this result holds no fitted model to evaluate")
        try:
            t = np.asarray(t, float)
        except (TypeError, ValueError):
            raise ParameterError(f"t must be times in seconds (a number or an array of them), not {t!r}") from None
        if band is not None and not (is_number(band) and 0 < band < 1):
            raise ParameterError(f"band must be a confidence level between 0 and 1 (0.95), not {band!r}")
        value = self.model(t)
        if band is None:
            return value
        half = NormalDist().inv_cdf(0.5 + 0.5 * band) * self.model.sd(t)
        value, half = np.asarray(value, float), np.asarray(half, float)
        return Band(value, np.asarray(value - half), np.asarray(value + half), float(band))

    def to_json(self, indent: int | None = None) -> str:
        """The ``summary()`` document as a JSON string (the samples t, y and the fitted curve are not in it).

        Returns
        -------
        str
        """
        return json_text(self.summary(), indent)

    @classmethod
    def from_json(cls, doc: "str | bytes | dict") -> "FitResult":
        """A result from its ``olident.fit/1`` run document (``to_json()`` or ``summary()``).

        ``summary()``, ``fit_report()``, ``eval()`` and the covariance work on it as on the
        original; ``plot()`` does not (the samples are not in the JSON).

        Raises
        ------
        InputError
            Not a run document of ``olident.fit/1``.
        """
        d = result_document(doc, FIT, InputError, "FitResult")
        if d.get("kind") != "run":
            raise InputError(f"FitResult.from_json: not an {FIT} run document (kind {d.get('kind')!r}; "
                             "FitSet.from_json reads several)")
        return loaded(lambda: cls(
                method=d["method"], params={k: Param.from_dict(p) for k, p in d["params"].items()},
                crlb={k: _nan(v) for k, v in d["crlb"].items()}, window=Window.from_dict(d["window"]),
                snr_db=_nan(d["snr_db"]), noise_sd=_nan(d["noise_sd"]), unit=d["unit"], n_samples=int(d["n_samples"]),
                warnings=tuple(d["warnings"]), amplitude_dependence=d.get("amplitude_dependence"),
                start_sweep=d.get("start_sweep"), second_mode=SecondMode.from_dict(d.get("second_mode")),
                stiffness=Stiffness.from_dict(d.get("stiffness")), extra=d.get("method_details") or {},
                offset_model=d.get("offset_model"), hum=d.get("hum") or [],
                undetermined=Undetermined.from_dict(d.get("undetermined")), input=d.get("input"),
                signal=d.get("signal"), time_column=d.get("time_column"), time_unit=d.get("time_unit", "s"),
                mass_kg=d.get("mass_kg"), mass_sd_kg=d.get("mass_sd_kg"),
                covariance=Covariance.from_dict(d.get("covariance")), model=DecayModel.from_dict(d.get("model")),
                friction=Friction.from_dict(d.get("friction"))),
            InputError, "FitResult", FIT)

    def plot(self, ax=None, title: str | None = None):
        """The decay with its fit, residuals and envelope (only the first panel when ``ax`` is given).

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        OlidentError
            A result loaded from JSON: the samples are not in it.
        """
        if self.t is None or self.y is None or self.fitted is None:
            raise OlidentError("this result was loaded from JSON, which does not hold the samples (t, y) or the "
                               "fitted curve on them: fit the record again to plot it (eval(t) still works)")
        return fit_figure(self, title, ax)

    def _repr_html_(self) -> str:
        return html_table(self)

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "window": self.window.to_dict(),
            "n_samples": self.n_samples,
            "snr_db": _num(self.snr_db),
            "noise_sd": _num(self.noise_sd),
            "unit": self.unit,
            "params": {k: p.to_dict() for k, p in self.params.items()},
            "crlb": plain(self.crlb),
            "amplitude_dependence": plain(self.amplitude_dependence),
            "start_sweep": plain(self.start_sweep),
            "second_mode": _plain_record(self.second_mode),
            "stiffness": _plain_record(self.stiffness),
            "offset_model": plain(self.offset_model),
            "hum": plain(self.hum),
            **({"undetermined": _plain_record(self.undetermined)} if self.undetermined else {}),
            **({"friction": _plain_record(self.friction)} if self.friction else {}),
            **({"method_details": plain(self.extra)} if self.extra else {}),
            **({"covariance": self.covariance.to_dict(),
                "correlation": self.correlation.to_dict()} if self.covariance is not None else {}),
            **({"model": self.model.to_dict()} if self.model is not None else {}),
            "warnings": list(self.warnings),
        }


def _friction_model(f) -> dict | None:
    """The friction curve's parameters read back, checked in shape."""
    if f is None:
        return None
    if not isinstance(f, dict) or f.get("kind") not in friction.KINDS or len(f.get("p") or ()) != len(friction.NAMES):
        raise TypeError("model.friction must hold kind and the six parameters p")
    rest = f.get("rest")
    return {"kind": f["kind"], "p": [_nan(v) for v in f["p"]], "rest": None if rest is None else float(rest)}


def _plain_record(r):
    """A typed record's plain data (a dict from older code passes as it is)."""
    return r.to_dict() if hasattr(r, "to_dict") else plain(r)


def _document(doc):
    """A JSON document from a string, bytes or the parsed data itself."""
    if isinstance(doc, (str, bytes, bytearray)):
        try:
            return json.loads(doc)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"not valid JSON ({exc})") from None
    return doc
