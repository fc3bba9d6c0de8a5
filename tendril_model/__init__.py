"""Robot model of the tendril continuum robot: description, kinematics, actuation.

Imports nothing else of the project's. All quantities are SI (m, rad, s) unless a name
says otherwise (``_mm``).
"""

import os

# CasADi's bundled OpenBLAS (used by MUMPS inside IPOPT) spins worker threads that only
# burn system time on a small machine: measured 1.4 of 1.8 s per solve at 800 knots on
# 2 cores. One thread unless the user says otherwise; must be set before casadi loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from tendril_model.actuation import Actuation, PlanningLimits, RoundingMargins, round_counts  # noqa: E402
from tendril_model.description import (
    SECTION_INDEX,
    SECTION_NAMES,
    RobotDescription,
    describe_robot,
    load_default_robot,
    load_robot,
    parse_robot,
)
from tendril_model.errors import RobotInputError
from tendril_model.kinematics import NQ, TendrilModel

__all__ = [
    "NQ",
    "PlanningLimits",
    "RoundingMargins",
    "SECTION_INDEX",
    "SECTION_NAMES",
    "Actuation",
    "RobotDescription",
    "RobotInputError",
    "TendrilModel",
    "describe_robot",
    "load_default_robot",
    "load_robot",
    "parse_robot",
    "round_counts",
]
