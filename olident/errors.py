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
