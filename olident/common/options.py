"""Options grouped in a frozen dataclass, with keyword overrides: ``f(opts, fs_hz=1000)``.

Functions with many settings take one small dataclass of them (``DaqConditions``,
``SetupRequest`` …) and keywords that replace some of its fields, so a call reads as before and a
misspelt keyword is refused by name with the list of the ones there are.
"""
from __future__ import annotations

from dataclasses import fields, replace


def with_overrides(kind: type, given, overrides: dict, where: str):
    """``given`` (``kind()`` when None) with ``overrides`` replacing some of its fields.

    Raises
    ------
    TypeError
        ``given`` is not a ``kind``, or an override names no field of it (the message names
        ``where``, the keyword and every field).
    """
    if given is not None and not isinstance(given, kind):
        raise TypeError(f"{where}() takes its settings as {kind.__name__} or as keywords, not {type(given).__name__}"
                        + (" (pass a dict's items as keywords: **d)" if isinstance(given, dict) else ""))
    names = [f.name for f in fields(kind)]
    unknown = [k for k in overrides if k not in names]
    if unknown:
        raise TypeError(f"{where}() got an unexpected keyword argument {unknown[0]!r} (its settings are "
                        f"{', '.join(names)})")
    base = kind() if given is None else given
    return replace(base, **overrides) if overrides else base
