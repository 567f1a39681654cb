"""Free-vibration identification: ``fit.fit`` (one record, ``fit.py``; ``olident.fit``), ``fit_many`` (``many.py``), records
in worker processes or on a cluster (``batch.py``), decays in long logs (``events.py``); below them
the array-level ``identify`` (``pipeline.py``) with its window, estimators, Cramér–Rao bound and the
``FitResult`` (``result.py``).

Everything below ``fit.py`` works on numpy arrays and opens no file; ``fit``, ``batch`` and
``events`` read records through ``olident.io``.
"""
from olident.identify.aggregation import aggregate
from olident.identify.many import FitSet, fit_many
from olident.identify.pipeline import IdentificationError, IdentifyOptions, identify
from olident.identify.result import Band, Covariance, DecayModel, FitResult, Param, Window

__all__ = ["fit_many", "identify", "IdentifyOptions", "aggregate", "IdentificationError", "FitResult",
           "FitSet", "Param", "Window", "Covariance", "DecayModel", "Band"]
