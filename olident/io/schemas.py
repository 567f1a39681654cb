"""The JSON documents olident writes and reads: their names, and the one reader of each kind.

``olident.fit/1``       ``olident.FitResult.summary`` (one run), ``olident.FitSet.summary``
                        (the aggregate), the CLI's ``fit --json``
``olident.simulate/1``  ``olident.Simulation.summary``
``olident.analyze/1``   ``olident.Analysis.summary``
``olident.recording/1`` a Recording's ``run.json`` (written by the recorder)

docs/formats.md lists their fields.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

from olident.errors import InputError

FIT = "olident.fit/1"
SIMULATE = "olident.simulate/1"
ANALYZE = "olident.analyze/1"
RECORDING = "olident.recording/1"
REPORT = "olident.report/1"   # Report.to_json
RECORDED_RUN = "olident.recorded-run/1"   # RecordedRun.to_json (run.json itself is olident.recording/1)
MAX_JSON_BYTES = 64 << 20   # the documents are kB to MB; refuse to parse a device file or a huge log


def load_json(path: str | Path, what: str = "JSON document", max_bytes: int = MAX_JSON_BYTES):
    """Parse a JSON file olident wrote, with a clear error for a missing, huge or malformed one."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    if p.stat().st_size > max_bytes:
        raise InputError(f"{p}: {p.stat().st_size} bytes is too large for a {what}")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid JSON ({exc})") from None
    except (ValueError, RecursionError) as exc:   # a 5000-digit number, nesting 100000 deep
        raise InputError(f"{p}: not a {what} olident can read ({type(exc).__name__})") from None


def line_from_fit(doc_or_path) -> dict:
    """k, c and the mass from an ``olident.fit/1`` document (its aggregate when there are several runs).

    Parameters
    ----------
    doc_or_path : dict, list or path
        The parsed document, or the path of the JSON file ``olident fit --json`` wrote.

    Returns
    -------
    dict
        ``{"k": N/m, "c": N·s/m, "mass": kg, "source": str}``.
    """
    source = "fit document"
    doc = doc_or_path
    if isinstance(doc_or_path, (str, Path)):
        source = str(doc_or_path)
        doc = load_json(doc_or_path, "fit document")
    if isinstance(doc, list):
        aggs = [d for d in doc if isinstance(d, dict) and d.get("kind") == "aggregate"]
        runs = [d for d in doc if isinstance(d, dict) and d.get("kind") == "run"]
        doc = aggs[0] if aggs else (runs[0] if runs else None)
    if not isinstance(doc, dict) or doc.get("schema") != FIT:
        raise InputError(f"{source}: not the output of `olident fit --json` (schema {FIT})")
    params = doc.get("params") or {}
    try:
        k, c = float(params["k"]["value"]), float(params["c"]["value"])
        mass = doc.get("mass_kg")
        # k = m·ωn² gives the mass back when the document does not carry it
        mass = float(mass) if mass is not None else k / float(params["omega_n"]["value"]) ** 2
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        raise InputError(f"{source}: holds no k and c (fit with a mass, mass_kg)") from None
    for name, v in (("k", k), ("c", c), ("mass", mass)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{source}: {name} = {v!r} is not a positive number")
    return {"k": k, "c": c, "mass": mass, "source": source}


# -- validation of what olident reads back: rig profiles and run.json --------------------------------
# JSON Schema (draft 2020-12) checked with the maintained ``jsonschema`` validator; the one thing
# JSON Schema cannot say, that numbers are finite (NaN passes every comparison), is checked after.

_POS = {"type": "number", "exclusiveMinimum": 0}
_NONNEG = {"type": "number", "minimum": 0}
_NUM = {"type": "number"}
_INT_POS = {"type": "integer", "minimum": 1}
_PORT = {"type": "integer", "minimum": 0, "maximum": 65535}
_RATE = {"type": "number", "exclusiveMinimum": 0, "maximum": 100000}


def _table(props: dict, required: tuple = ()) -> dict:
    return {"type": "object", "properties": props, "required": list(required), "additionalProperties": False}


GEOMETRY = _table({**{k: _POS for k in ("l1_m", "l2_m", "l3_m", "l4_m", "L1_m", "L2_m")},
                   "theta4_deg": _NUM, "theta4p_deg": _NUM})
MASSES = _table({k: _POS for k in ("m0_kg", "m2_kg", "m3_kg")})
# driving the joints (olident/acquisition/joints/drive.py): every bound is a physical sanity limit, the
# profile's own values are the safety limits
_DEG = {"type": "number", "minimum": -36000, "maximum": 36000}
JOINT_LIMIT = _table({"min_deg": _DEG, "max_deg": _DEG,
                      "max_speed_dps": {"type": "number", "exclusiveMinimum": 0, "maximum": 3600},
                      "max_accel_dps2": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e6}},
                     ("min_deg", "max_deg", "max_speed_dps", "max_accel_dps2"))
DRIVE = _table({"rate_hz": {"type": "number", "minimum": 100, "maximum": 500},
                "ramp_speed_dps": {"type": "number", "exclusiveMinimum": 0, "maximum": 360},
                "settle_s": {"type": "number", "minimum": 0, "maximum": 60},
                "tracking_limit_deg": {"type": "number", "exclusiveMinimum": 0, "maximum": 90},
                "comm_timeout_ms": {"type": "integer", "minimum": 0, "maximum": 60000},
                "comm_timeout_after_ms": {"type": "integer", "minimum": 0, "maximum": 60000},
                "lost_after_periods": {"type": "integer", "minimum": 1, "maximum": 100},
                "end": {"enum": ["hold", "off"]}})

RIG_PROFILE = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "olident rig profile",
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "_source": {"type": "string"},
        "rig": _table({"name": {"type": "string"}, "simulated": {"type": "boolean"},
                       "geometry": GEOMETRY, "masses": MASSES}),
        "imu": _table({"transport": {"enum": ["udp", "tcp", "serial"]},
                       "format": {"enum": ["wt901wifi", "wt901", "bwt901ble"]},
                       "bind": {"type": "string"}, "host": {"type": "string"}, "sensor": {"type": "string"},
                       "device_id": {"anyOf": [{"type": "string", "pattern": "^WT5[35][0-9]{8}$"},
                                               {"type": "array", "minItems": 1, "uniqueItems": True,
                                                "items": {"type": "string", "pattern": "^WT5[35][0-9]{8}$"}}]},
                       "port": _PORT, "rate_hz": _RATE, "device": {"type": "string"}, "baudrate": _INT_POS}),
        **{axis: _table({"port": {"type": "string", "minLength": 1}, "slave": {"type": "integer", "minimum": 1,
                                                                              "maximum": 247},
                         "baudrate": _INT_POS, "function": {"enum": [3, 4]},
                         "register": {"type": "integer", "minimum": 0, "maximum": 65535},
                         "count": {"enum": [1, 2]}, "signed": {"type": "boolean"},
                         "high_word_first": {"type": "boolean"}, "scale_mm": _POS,
                         "sentinel": {"type": ["integer", "null"]}, "timeout_s": _POS, "rate_hz": _RATE},
                        required=("port",))
           for axis in ("laser_x", "laser_y")},
        "joints": _table({"interface": {"type": "string"}, "channel": {"type": ["string", "integer"]},
                          "host": {"type": "string", "minLength": 1}, "port": _PORT,   # socketcand's server
                          "motors": _table({"theta2": _INT_POS, "theta3": _INT_POS}, ("theta2", "theta3")),
                          "rate_hz": _RATE, "protocol": {"enum": ["rmd", "canopen"]},
                          "protocol_version": {"enum": [2, 4]}, "counts_per_rev": _INT_POS,
                          "bitrate": _INT_POS, "feedback": {"enum": ["reply", "multiturn"]},
                          "eds": {"type": "string", "minLength": 1},
                          "mounting": _table({j: _table({"sign": {"enum": [1, -1]},
                                                         "offset_deg": {**_NUM, "minimum": -360, "maximum": 360}})
                                              for j in ("theta2", "theta3")}),
                          "drive": DRIVE, "limits": _table({j: JOINT_LIMIT for j in ("theta2", "theta3")},
                                                           ("theta2", "theta3"))},
                         required=("channel", "motors")),
        "line": _table({"k_N_m": _POS, "c_Ns_m": _NONNEG, "mass_kg": _POS}),
        "free_vibration": _table({"release_s": _NONNEG, "x0_m": _POS}),
        "noise": _table({"acc_g": _NONNEG, "laser_mm": _NONNEG, "udp_drop_every": {"type": "integer", "minimum": 0},
                         "seed": {"type": "integer", "minimum": 0}}),
        "trajectory": _table({"pitch_rad_per_m": _NUM, "start_theta2_deg": _NUM, "start_theta3_deg": _NUM,
                              "servo_bandwidth_hz": _POS, "motor_max_speed_dps": _POS}),
    },
}

_NAME = {"type": "string", "pattern": "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}   # a file inside the folder, no path
RUN_STATUSES = ("recording", "complete", "degraded", "aborted", "interrupted", "failed")
RUN = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "olident Recording run.json (the fields readers use)",
    "type": "object",
    "properties": {
        "schema": {"const": RECORDING},
        # what the recorder writes, and nothing else: a status a reader does not know is no run state
        "status": {"enum": list(RUN_STATUSES)},
        "reason": {"type": ["string", "null"]},
        "pid": {"anyOf": [{"type": "integer", "minimum": 1, "maximum": 2 ** 31}, {"type": "null"}]},
        "experiment": {"type": ["object", "null"], "properties": {
            "kind": {"enum": ["free-vibration", "trajectory", None]},
            "load_kg": {"anyOf": [{**_POS, "maximum": 1e5}, {"type": "null"}]},
            "sag_m": {"anyOf": [{**_POS, "maximum": 1e3}, {"type": "null"}]},
            "plan_start_s": {**_NONNEG, "maximum": 1e7}, "plan": _NAME, "desired": _NAME, "strategy": {"type": "string"}}},
        "rig": {"type": ["object", "null"], "properties": {
            "geometry": {"type": "object", "properties": {
                k: ({**v, "maximum": 1e3} if k.endswith("_m") else {**v, "minimum": -360, "maximum": 360})
                for k, v in GEOMETRY["properties"].items()}},
            "masses": {"type": "object", "properties": {k: {**v, "maximum": 1e5}
                                                        for k, v in MASSES["properties"].items()}}}},
        "streams": {"type": ["object", "null"]},
        "operator": {"type": "string", "maxLength": 200},
        "notes": {"type": "string", "maxLength": 4000},
    },
}


def _nonfinite(doc, path="") -> str | None:
    if isinstance(doc, float) and not math.isfinite(doc):
        return path or "(top)"
    if isinstance(doc, dict):
        for k, v in doc.items():
            bad = _nonfinite(v, f"{path}.{k}" if path else str(k))
            if bad:
                return bad
    if isinstance(doc, list):
        for i, v in enumerate(doc):
            bad = _nonfinite(v, f"{path}[{i}]")
            if bad:
                return bad
    return None


def _describe(schema: dict) -> str:
    """What a (sub)schema asks for, in words."""
    if "anyOf" in schema:
        return " or ".join(_describe(x) for x in schema["anyOf"])
    if "enum" in schema:
        return "one of " + ", ".join(map(repr, schema["enum"]))
    if "const" in schema:
        return repr(schema["const"])
    if "pattern" in schema:
        return "a plain name (letters, digits, _ . -; no folder)" if schema is _NAME or schema == _NAME \
            else f"text matching {schema['pattern']}"
    kind = schema.get("type", "a value")
    kind = " or ".join(kind) if isinstance(kind, list) else kind
    kind = {"number": "a number", "integer": "a whole number", "string": "text", "boolean": "true or false",
            "object": "a table", "null": "null"}.get(kind, kind)
    bounds = []
    if "exclusiveMinimum" in schema:
        bounds.append(f"> {schema['exclusiveMinimum']:g}")
    if "minimum" in schema:
        bounds.append(f"≥ {schema['minimum']:g}")
    if "maximum" in schema:
        bounds.append(f"≤ {schema['maximum']:g}")
    if "minLength" in schema:
        bounds.append("not empty")
    return kind + (" " + " and ".join(bounds) if bounds else "")


def validate(doc, schema: dict, where: str, error=InputError) -> None:
    """Check ``doc`` against ``schema``; the first problem raises ``error`` naming the field."""
    import jsonschema
    v = jsonschema.Draft202012Validator(schema)
    errs = sorted(v.iter_errors(doc), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errs:
        e = errs[0]
        field = ".".join(str(p) for p in e.absolute_path) or "(top)"
        if e.validator == "additionalProperties":
            msg = e.message.replace("Additional properties are not allowed", "unknown key(s)")
        elif e.validator == "required":
            msg = e.message
        else:
            msg = f"{e.instance!r} is not allowed: it must be {_describe(e.schema)}"
        raise error(f"{where}: {field}: {msg}")
    bad = _nonfinite(doc)
    if bad:
        raise error(f"{where}: {bad}: not a finite number")


def json_data(doc, error: type, what: str):
    """``doc`` parsed when it is JSON text (str or bytes), as it is otherwise; a path or an open
    file is refused (``from_json`` takes the document, not where it is)."""
    if isinstance(doc, os.PathLike) or hasattr(doc, "read"):
        raise error(f"{what}.from_json takes the document or its JSON text, not {type(doc).__name__}: "
                    f"{what}.from_json(Path(p).read_text()) reads a file")
    if isinstance(doc, (str, bytes, bytearray)):
        try:
            return json.loads(doc)
        except (ValueError, RecursionError) as exc:
            raise error(f"{what}.from_json: not valid JSON ({exc})") from None
    return doc


def result_document(doc, schema: str, error: type, what: str) -> dict:
    """A result's JSON document (a dict, or its JSON text) checked to name ``schema``.

    Parameters
    ----------
    doc : dict or str
        The parsed document, or its JSON text.
    schema : str
        The schema name it must carry (``olident.simulate/1``).
    error : type
        The stage's ``OlidentError`` subclass raised when it does not.
    what : str
        The result type's name, for the message.

    Returns
    -------
    dict
    """
    doc = json_data(doc, error, what)
    if not isinstance(doc, dict):
        raise error(f"{what}.from_json: expected an {schema} document (a JSON object), got {type(doc).__name__}")
    if doc.get("schema") != schema:
        raise error(f"{what}.from_json: expected an {schema} document, got schema {doc.get('schema')!r}")
    return doc


# What a loaded result is asked first; a document whose fields have the wrong types would load
# and then fail in one of these, far from the cause.
LOADED_ERRORS = (KeyError, TypeError, ValueError, AttributeError, IndexError, ZeroDivisionError, RecursionError)


def loaded(build, error: type, what: str, schema: str):
    """The result ``build()`` makes from a parsed document, after its ``summary()`` and
    ``text_report()`` have run; anything failing on the way is the stage's ``error``.

    Every ``from_json`` ends here: its fields are checked only in shape as they are built, and
    running the two views every caller uses refuses a field of the wrong type (a string where a
    number was written, a list where a table was) when loading, with the document's schema named.
    The stage's own error raised inside already says what is wrong and passes unchanged.
    """
    try:
        result = build()
        result.summary()
        result.text_report()
    except error:
        raise
    except LOADED_ERRORS as exc:
        raise error(f"{what}.from_json: not a complete {schema} document ({type(exc).__name__}: {exc})") from None
    return result
