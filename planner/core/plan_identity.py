"""plan.json's bytes and identity: what schedule.json's ``plan_sha256`` hashes.

Kept in the core because both the plan folder writer (planner.output) and ``verify``
(planner.core.verify) need the same bytes. No units: these functions move JSON, whose
quantities carry their units in their key names (interfaces.md).
"""

from __future__ import annotations

import json
import math


def json_safe(x):
    """JSON has no inf/nan: non-finite numbers become null (in nested dicts, lists, tuples)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        # the plan's long per-knot arrays: one pass over a flat list of Python floats
        if x and all(type(v) is float for v in x):
            return list(x) if all(map(math.isfinite, x)) else [v if math.isfinite(v) else None for v in x]
        return [json_safe(v) for v in x]
    return x


def plan_bytes(plan: dict) -> bytes:
    """plan.json as written: indented JSON, non-finite numbers as null. (The indented layout is
    what plan_sha256 hashes, so independent checkers recompute it with ``json.dumps(plan,
    indent=1)``; keep it.)"""
    return (json.dumps(json_safe(plan), indent=1, allow_nan=False) + "\n").encode()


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
