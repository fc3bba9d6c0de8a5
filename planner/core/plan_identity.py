"""plan.json's bytes and identity: what schedule.json's ``plan_sha256`` hashes.

Kept in the core because both the plan folder writer (planner.output) and ``verify``
(planner.core.verify) need the same bytes. No units: these functions move JSON, whose
quantities carry their units in their key names (interfaces.md).
"""

from __future__ import annotations

import json
import math

#: Types json_safe leaves as they are.
_EXACT = frozenset({int, str, bool, type(None)})


def json_safe(x):
    """JSON has no inf/nan: non-finite numbers become null (in nested dicts, lists, tuples)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        kinds = set(map(type, x))       # the plan's long per-knot arrays: checked at C speed
        if kinds == {float}:
            return list(x) if all(map(math.isfinite, x)) else [v if math.isfinite(v) else None for v in x]
        if kinds <= _EXACT:
            return list(x)
        return [json_safe(v) for v in x]
    return x


def plan_bytes(plan: dict) -> bytes:
    """plan.json as written: indented JSON, non-finite numbers as null (the text of
    ``json.dumps(json_safe(plan), indent=1, allow_nan=False)``, :func:`dumps_indented`)."""
    return (dumps_indented(plan) + "\n").encode()


_float_repr = float.__repr__
_int_repr = int.__repr__
_string = json.encoder.encode_basestring_ascii  # the C function json.dumps uses (ensure_ascii)
_isfinite = math.isfinite


def dumps_indented(obj) -> str:
    """The text of ``json.dumps(json_safe(obj), indent=1, allow_nan=False)``, written without
    the json module's pure-Python indenting encoder (0.2-0.3 s on a heuristic plan's 90,000
    values): lists of plain floats or ints are joined at C speed, everything else follows
    the encoder's rules (the same types, key conversions and errors)."""
    out: list[str] = []
    _write(obj, 0, out)
    return "".join(out)


def _scalar(x) -> str | None:
    """JSON of a scalar as the encoder writes it (non-finite floats: null); None if not one."""
    if isinstance(x, str):
        return _string(x)
    if x is None:
        return "null"
    if x is True:
        return "true"
    if x is False:
        return "false"
    if isinstance(x, int):
        return _int_repr(x)
    if isinstance(x, float):
        return _float_repr(x) if _isfinite(x) else "null"
    return None


def _key(k) -> str:
    """A dict key as the encoder writes it (str, or a converted float, bool, None or int)."""
    if isinstance(k, str):
        return _string(k)
    if isinstance(k, float):
        if not _isfinite(k):
            raise ValueError(f"Out of range float values are not JSON compliant: {k!r}")
        return _string(_float_repr(k))
    if k is True or k is False or k is None:
        return _string({True: "true", False: "false", None: "null"}[k])
    if isinstance(k, int):
        return _string(_int_repr(k))
    raise TypeError(f"keys must be str, int, float, bool or None, not {k.__class__.__name__}")


def _write(x, level: int, out: list[str]) -> None:
    text = _scalar(x)
    if text is not None:
        out.append(text)
        return
    if isinstance(x, (list, tuple)):
        if not x:
            out.append("[]")
            return
        pad = "\n" + " " * (level + 1)
        sep = "," + pad
        kinds = set(map(type, x))
        if kinds == {float}:
            body = sep.join(map(_float_repr, x)) if all(map(_isfinite, x)) else \
                sep.join(_float_repr(v) if _isfinite(v) else "null" for v in x)
            out += ["[", pad, body, "\n", " " * level, "]"]
            return
        if kinds == {int}:
            out += ["[", pad, sep.join(map(_int_repr, x)), "\n", " " * level, "]"]
            return
        out += ["[", pad]
        for i, v in enumerate(x):
            if i:
                out.append(sep)
            _write(v, level + 1, out)
        out += ["\n", " " * level, "]"]
        return
    if isinstance(x, dict):
        if not x:
            out.append("{}")
            return
        pad = "\n" + " " * (level + 1)
        sep = "," + pad
        out += ["{", pad]
        for i, (k, v) in enumerate(x.items()):
            if i:
                out.append(sep)
            out += [_key(k), ": "]
            _write(v, level + 1, out)
        out += ["\n", " " * level, "}"]
        return
    raise TypeError(f"Object of type {x.__class__.__name__} is not JSON serializable")


WALL_CLOCK_KEYS = frozenset({"solve_time_s", "time_build_s", "time_query_s", "time_solve_s", "timing"})


def _without_wall_clock(x):
    if isinstance(x, dict):
        return {k: (None if k in WALL_CLOCK_KEYS else _without_wall_clock(v)) for k, v in x.items()}
    if isinstance(x, list):
        return [_without_wall_clock(v) for v in x]
    return x


#: plan.json keys about how the folder was written, not about the plan (``outputs``: which
#: files, ``--plots``, ``--no-report``): left out of plan_sha256.
OUTPUT_KEYS = ("outputs",)


def plan_identity(plan: dict) -> bytes:
    """The bytes that schedule.json's ``plan_sha256`` hashes: plan.json with its
    non-reproducible wall-clock timings (``WALL_CLOCK_KEYS``, wherever they occur) set to
    null and without ``OUTPUT_KEYS``, so that the same inputs give byte-identical schedule
    files whichever files were written with them."""
    return plan_bytes(_without_wall_clock({k: v for k, v in plan.items() if k not in OUTPUT_KEYS}))
