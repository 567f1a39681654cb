"""Every error olident raises on purpose derives from ``OlidentError``.

A caller can catch ``OlidentError`` for "this input or option cannot be processed" and let
anything else through as a bug. The subclasses say which stage refused. All are also
``ValueError``: the cause is always a value the caller passed or a file it pointed at.
Messages name the library's parameters (``mass_kg``, ``start_s``); the command line translates
those names into its flags when it prints them.
"""
from __future__ import annotations


class OlidentError(ValueError):
    """Base of every error olident raises about its inputs."""


class ParameterError(OlidentError):
    """An argument outside its range (a negative mass, an end before the start, an unknown method)."""


class InputError(OlidentError):
    """A file or array that cannot be read as a signal; the message names the file, row and column."""


class IdentificationError(OlidentError):
    """A record that cannot be identified as a free decay; the message says why."""


class SimulationError(OlidentError):
    """Bad input to the coupled model (a negative stiffness, an unreachable plan, a bad config file)."""


class AnalysisError(OlidentError):
    """A trajectory trial that cannot be analysed."""


class RecordError(OlidentError):
    """A rig profile, plan or option that does not allow a recording."""


class ProfileError(RecordError):
    """A rig profile that cannot be found or read."""


class ReportError(OlidentError):
    """Inputs a report cannot be built from."""


class DecodeError(OlidentError):
    """A raw capture that cannot be decoded."""


# -- what an error says about a value from outside: always short ------------------------------------

SHOWN_CHARS = 60          # a quoted cell, header or name in a message
MESSAGE_CHARS = 2000      # a whole message on stderr


def shown(value, limit: int = SHOWN_CHARS) -> str:
    """``value`` as a message quotes it: text as its repr (control bytes as escapes), cut to ``limit``
    characters with the length said; a number to six significant digits (e-notation when large or
    small), never its 309 digits."""
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, int) and abs(value) >= 10 ** 15:
        digits = str(abs(value))   # beyond a float's range too: the digits' count is the exponent
        return f"{'-' if value < 0 else ''}{digits[0]}.{digits[1:6]}e+{len(digits) - 1:02d}"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, int):
        return str(value)
    text = repr(value if isinstance(value, (str, bytes)) else str(value))
    if len(text) <= limit:
        return text
    return f"{text[:limit - 1]}… ({len(text):,} characters)"


def bounded(message: str, limit: int = MESSAGE_CHARS) -> str:
    """A whole message cut to ``limit`` characters (its head and its tail, what was left out said),
    control characters but the line break shown as escapes: stderr never carries a 40 MB line."""
    text = "".join(c if c == "\n" or c == "\t" or c.isprintable() else repr(c)[1:-1] for c in message[:4 * limit]) \
        if not message.isprintable() else message
    if len(message) > 4 * limit:
        text += message[-limit // 4:]
    if len(text) <= limit:
        return text
    head, tail = text[:limit * 3 // 4], text[-limit // 5:]
    return f"{head} … [{len(message) - len(head) - len(tail):,} characters left out] … {tail}"
