"""The one deprecation olident has: the text method of its results, once ``report()``, easily read as
``olident.report()`` (which writes the PDF), is now ``text_report()`` (``fit_report()`` for fits, as
lmfit names it). ``report()`` stays for one release and says so when called."""
from __future__ import annotations

import warnings


def renamed_report(cls: str, new: str) -> None:
    """Warn, from the caller's line, that ``cls.report()`` is now ``cls.new()``."""
    warnings.warn(f"{cls}.report() is now {cls}.{new}() and goes in the next release "
                  "(olident.report() is the PDF)", DeprecationWarning, stacklevel=3)


class RenamedReport:
    """What gives a result the old ``report()``, kept for one release: it warns and calls the new
    name, ``text_report`` (a result sets ``_TEXT_METHOD = "fit_report"`` to name its own)."""
    _TEXT_METHOD = "text_report"

    def report(self, *args, **kwargs) -> str:
        """The old name of ``text_report()`` (``fit_report()`` on fits): kept for one release, with a
        DeprecationWarning (``olident.report()`` is the PDF)."""
        renamed_report(type(self).__name__, self._TEXT_METHOD)
        return getattr(self, self._TEXT_METHOD)(*args, **kwargs)
