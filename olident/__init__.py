"""olident: identify overhead-line stiffness and damping from free-vibration tests and check line-robot
trajectories against a rigid–flexible coupled model.

The Python API, one call per stage::

    import olident
    sig = olident.read("data/free-vibration/run1.csv")          # a Signal
    r = olident.fit("data/free-vibration/run1.csv", mass_kg=6.6)  # a FitResult: r.fit_report(), r.plot(), r.eval(t)
    runs = olident.fit_many(paths, mass_kg=6.6)                  # a FitSet with the aggregate
    sim = olident.simulate(line=runs, forcing="newton")          # a Simulation
    an = olident.analyze(trial_folders, line=runs)               # an Analysis (Tables 3 and 4)
    olident.report(folders, "report.pdf")                        # a Report
    olident.record("runs/fv1", rig="sim", duration_s=10)         # a RecordedRun

Every result has ``summary()`` (plain data, the JSON the CLI writes), ``text_report()`` (the text it
prints; ``fit_report()`` on fits, as lmfit names it; ``report()`` is the old name, kept for one
release), ``to_json()`` and ``from_json()``, ``plot(ax=None)`` (a matplotlib Figure) and an HTML view
for notebooks. Errors about
inputs derive from ``OlidentError``.
"""
from olident import rigs  # noqa: E402
from olident._version import __version__
from olident.acquisition.record import RecordedRun, record  # noqa: E402
from olident.analysis.analyze import Analysis, analyze  # noqa: E402
from olident.errors import OlidentError  # noqa: E402
from olident.identify.fit import fit  # noqa: E402
from olident.identify.many import FitSet, fit_many  # noqa: E402
from olident.identify.result import FitResult, Param  # noqa: E402
from olident.io.recording import Signal, read_signal as read  # noqa: E402
from olident.model.params import Arm, Line  # noqa: E402
from olident.model.simulate import Simulation, simulate  # noqa: E402
from olident.reporting.build import Report, report  # noqa: E402

__all__ = ["__version__", "read", "fit", "fit_many", "simulate", "analyze", "report", "record",
           "Signal", "FitResult", "FitSet", "Param", "Simulation", "Analysis", "Report", "RecordedRun", "Line", "Arm",
           "OlidentError", "rigs"]
