"""Cache keys of the compiled OCP libraries: cheap, and changed by anything they depend on.

Hashing a library's CasADi functions (their serialisation) costs about 40 ms per problem;
these keys hash what the functions are made from instead: CasADi's version, the robot
description, the problem settings, the moving set and the source of every module that writes
the formulas (planner/optimal and tendril_model), so an edited formula can never pick up a
stale library. No units: bytes in, hex out.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tendril_model.compiled import source_digest

# the code that defines the OCP's formulas: a change to any of it changes every key
_SOURCES = (Path(__file__).parent, Path(__file__).parents[2] / "tendril_model")


def problem_key(ocp: Any, *, knots: bool = True, solver_options: bool = True, tag: str = "") -> str:
    """SHA-256 (hex, 24 digits) of what a compiled library of ``ocp`` (an OCProblem) depends
    on. ``knots`` False: for functions without the knot count in them (the per-knot stage
    functions); ``solver_options`` False: without the IPOPT/FATROP options (a C library does not
    hold them, a serialised solver does); ``tag`` names the library."""
    settings = ocp.settings
    if not solver_options:
        settings = dataclasses.replace(settings, ipopt=None, fatrop=None)
    if not knots:
        settings = dataclasses.replace(settings, knots=0)
    h = hashlib.sha256(ca.__version__.encode() + b"\0" + tag.encode() + b"\0")
    h.update(ocp.model.robot.sha256().encode())
    h.update(repr(settings).encode())
    h.update(np.asarray(ocp.moving, bool).tobytes())
    for folder in _SOURCES:
        h.update(source_digest(folder))
    return h.hexdigest()[:24]
