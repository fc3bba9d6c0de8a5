"""Robot model of the tendril continuum robot: description, kinematics, actuation.

Imports nothing else of the project's. All quantities are SI (m, rad, s) unless a name
says otherwise (``_mm``).
"""

from tendril_model.actuation import Actuation, round_counts
from tendril_model.description import (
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
