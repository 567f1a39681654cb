"""The one deprecation olident has: the text method of its results, once ``report()``, easily read as
``olident.report()`` (which writes the PDF), is now ``text_report()`` (``fit_report()`` for fits, as
lmfit names it). ``report()`` stays for one release and says so when called."""
from __future__ import annotations

import warnings


def renamed_report(cls: str, new: str) -> None:
    """Warn, from the caller's line, that ``cls.report()`` is now ``cls.new()``."""
    warnings.warn(f"{cls}.report() is now {cls}.{new}() and goes in the next release "
                  "(olident.report() is the PDF)", DeprecationWarning, stacklevel=3)
