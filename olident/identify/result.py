"""Result types of the identification, with JSON-safe plain-data views (``to_dict``)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from olident.common.jsonsafe import json_number as _num, plain
from olident._version import __version__
from olident.identify.plots import fit_figure
from olident.identify.text import format_single
from olident.identify.text import html_table
from olident.io.schemas import FIT

UNITS = {"omega_n": "rad/s", "omega_d": "rad/s", "f_n": "Hz", "zeta": "1", "alpha": "1/s",
         "k": "N/m", "c": "N*s/m", "omega_n_2": "rad/s", "f_n_2": "Hz", "zeta_2": "1",
         "K1": "1/s", "K2": "1/s^2"}


@dataclass(frozen=True)
class Param:
    value: float
    stderr: float
    unit: str
    determined: bool = True   # False: the record cannot fix this quantity (value and stderr NaN)

    def to_dict(self) -> dict:
        d = {"value": _num(self.value), "stderr": _num(self.stderr), "unit": self.unit}
        if not self.determined:
            d["determined"] = False
        return d


@dataclass(frozen=True)
class Window:
    start_s: float
    end_s: float
    release_s: float
    transient_s: float
    automatic: bool

    def to_dict(self) -> dict:
        return plain(self.__dict__)


@dataclass(frozen=True)
class FitResult:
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
    """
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
    second_mode: dict | None = None
    stiffness: dict | None = None
    extra: dict = field(default_factory=dict)
    offset_model: dict | None = None        # the offset polynomial chosen for drift
    hum: list = field(default_factory=list)  # mains lines found and removed
    undetermined: dict | None = None        # why ζ and c are not given, when they are not
    input: str | None = None                 # where the record came from (None: arrays)
    signal: str | None = None
    time_column: str | None = None
    time_unit: str = "s"
    mass_kg: float | None = None
    mass_sd_kg: float | None = None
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

    def report(self) -> str:
        """The text ``olident fit`` prints for one run."""
        return format_single(self)

    def plot(self, ax=None, title: str | None = None):
        """The decay with its fit, residuals and envelope (only the first panel when ``ax`` is given).

        Returns
        -------
        matplotlib.figure.Figure
        """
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
            "second_mode": plain(self.second_mode),
            "stiffness": plain(self.stiffness),
            "offset_model": plain(self.offset_model),
            "hum": plain(self.hum),
            **({"undetermined": plain(self.undetermined)} if self.undetermined else {}),
            **({"method_details": plain(self.extra)} if self.extra else {}),
            "warnings": list(self.warnings),
        }
