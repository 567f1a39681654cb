"""olident: identify overhead-line stiffness and damping from free-vibration tests and check line-robot
trajectories against a rigid–flexible coupled model.

The Python API, one call per stage::

    import olident
    sig = olident.read("data/free-vibration/run1.csv")          # a Signal
    r = olident.fit("data/free-vibration/run1.csv", mass_kg=6.6)  # a FitResult: r.report(), r.plot()
    runs = olident.fit_many(paths, mass_kg=6.6)                  # a FitSet with the aggregate
    sim = olident.simulate(line=runs, forcing="newton")          # a Simulation
    an = olident.analyze(trial_folders, line=runs)               # an Analysis (Tables 3 and 4)
    olident.report(folders, "report.pdf")                        # a Report
    olident.record("runs/fv1", rig="sim", duration_s=10)         # a RecordedRun

Every result has ``summary()`` (plain data, the JSON the CLI writes), ``report()`` (the text it
prints), ``plot(ax=None)`` (a matplotlib Figure) and an HTML view for notebooks. Errors about
inputs derive from ``OlidentError``.
"""
__version__ = "0.1.0"

from .errors import OlidentError  # noqa: E402
from .recording import Signal, read_signal as read  # noqa: E402
from .identify.result import FitResult  # noqa: E402
from .fitting import FitSet, fit, fit_many  # noqa: E402
from .model.params import Arm, Line  # noqa: E402
from .simulation import Simulation, simulate  # noqa: E402
from .analysis.result import Analysis, analyze  # noqa: E402
from .report.build import Report, report  # noqa: E402
from .acquisition.session import RecordedRun, record  # noqa: E402
from . import rigs  # noqa: E402

__all__ = ["__version__", "read", "fit", "fit_many", "simulate", "analyze", "report", "record",
           "Signal", "FitResult", "FitSet", "Simulation", "Analysis", "Report", "RecordedRun", "Line", "Arm",
           "OlidentError", "rigs"]
