"""Free-vibration identification: window, estimators, Cramér–Rao bound, result type.

Pure functions on numpy arrays; no file or device I/O lives here.
"""
from .aggregate import aggregate
from .pipeline import IdentificationError, identify
from .result import FitResult, Param, Window

__all__ = ["identify", "aggregate", "IdentificationError", "FitResult", "Param", "Window"]
