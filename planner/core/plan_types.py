"""What a plan request and a plan result hold, and the per-request context (model, actuation,
robot-in-world, collision world). SI inside (m, rad, s); world frame for outputs.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core.contacts import ContactEvent
from planner.core.errors import PlanInputError
from planner.core.evaluation import AllowedContacts, Clearance, ClearanceRule, SafetyDistances
from planner.core.robot_world import RobotInWorld
from planner.core.schedule import Schedule
from scenes.collision import CollisionWorld
from tendril_model import Actuation, RobotDescription, TendrilModel
from tendril_model.statics import StaticsModel

TASKS = ("circumnutate", "attach")


@dataclass
class PlanRequest:
    """What to plan. ``options`` holds method options (see the method's options class).
    ``safety``: the safety distances (m) the acceptance check holds every method's plan to
    (planner.core.evaluation.ClearanceRule); the optimal planner's SolverSettings carry the
    same values (planner.options builds both from --d-safe-mm and --d-safe-attachable-mm)."""

    scene: Any
    robot: RobotDescription
    task: str
    method: str
    seed: int = 0
    dt: float = 0.1
    feature: str | None = None
    heuristic: Any = None
    optimal: Any = None
    engage_mm: float = 10.0
    release: bool = False
    safety: SafetyDistances = field(default_factory=SafetyDistances)
    progress: Callable[[str], None] | None = None


@dataclass
class PlanResult:
    """A planned trajectory and its evaluation. Q is (K, 9) SI; lengths (K, 9) m: the commanded
    tendon lengths (planner/core/shape_map.py)."""

    request: PlanRequest
    t: np.ndarray
    Q: np.ndarray
    status: str
    message: str
    rw: RobotInWorld
    lengths: np.ndarray
    tip: np.ndarray
    backbone: np.ndarray
    clearance: Clearance
    metrics: dict
    attachment: dict | None
    contacts: list[ContactEvent]
    schedule: Schedule | None
    allowed: AllowedContacts
    reference_tip: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    # statics robots only (else None), N, tendon order: the tensions holding the planned
    # shapes (K, 9) and those the statics model predicts from the schedule's counts (rows, 9)
    tension_n: np.ndarray | None = None
    schedule_tension_n: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


_MODELS: OrderedDict[str, TendrilModel] = OrderedDict()
_MODELS_KEPT = 4


def robot_model(robot: RobotDescription) -> TendrilModel:
    """The :class:`TendrilModel` of ``robot``, built once per description (by content,
    ``robot.sha256()``; the last few kept): building one takes ~0.3 s, and the request checks
    and the plan of one command need the same model (it is not changed after it is built)."""
    key = robot.sha256()
    model = _MODELS.get(key)
    if model is None:
        model = _MODELS[key] = TendrilModel(robot)
        while len(_MODELS) > _MODELS_KEPT:
            _MODELS.popitem(last=False)
    _MODELS.move_to_end(key)
    return model


class Context:
    """Model, actuation, robot-in-world and collision world for one request."""

    def __init__(self, request: PlanRequest) -> None:
        self.model = robot_model(request.robot)
        self.act = Actuation(self.model)
        # the statics layer (planner/core/shape_map.py), None unless the robot file says model = "statics"
        self.statics = StaticsModel(self.model) if request.robot.statics.enabled else None
        pose = request.scene.base_pose
        self.rw = RobotInWorld.from_pose(self.model, pose.position_m, pose.quaternion_xyzw)
        self.world = CollisionWorld(request.scene)
        self.features = request.scene.attachable_features()
        # the clearance each scene object gets in the acceptance check (attachable features apart)
        self.clearance_rule = ClearanceRule.for_acceptance(request.safety, self.features, request.robot)


def validate_request(req: PlanRequest) -> None:
    if req.task not in TASKS:
        raise PlanInputError(f"--task: expected one of {', '.join(TASKS)}, got {req.task!r}")
    if req.dt <= 0:
        raise PlanInputError(f"--dt: expected a positive time step in s, got {req.dt}")
    if req.feature is not None and req.task != "attach":
        raise PlanInputError("--feature: only meaningful with --task attach")


class NoFeature(RuntimeError):
    """The attach task has no attachable feature to go for (exit 1: job ran, no result)."""


