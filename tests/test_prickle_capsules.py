"""The capsules excused near the target bar (allowed contacts) are the ones the hooks sit
on, for both prickle designs (issue 21, point 4): found here geometrically from the hooks'
own positions (the model's ``prickles`` function) and the capsule segments, with no index
arithmetic, and compared with ``planner.core.evaluation.prickle_capsules``. Moving a hook
set (another spacer) must move the excused capsules with it. SI (m)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from planner.core.evaluation import prickle_capsules
from planner.core.robot_world import RobotInWorld
from tendril_model import TendrilModel, parse_robot
from tendril_model.description import default_robot_text


def _model(design: str, **prickles) -> TendrilModel:
    doc = tomllib.loads(default_robot_text())
    doc["prickles"]["design"] = design
    doc["prickles"].update(prickles)
    return TendrilModel(parse_robot(doc, source=f"test:{design}:{prickles}"))


def _rw(model: TendrilModel) -> RobotInWorld:
    return RobotInWorld(model, np.zeros(3), np.eye(3))


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (C,) of point p (3,) to the segments a (C, 3) -> b (C, 3)."""
    ab = b - a
    t = np.clip(np.einsum("ci,ci->c", p - a, ab) / np.einsum("ci,ci->c", ab, ab), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def _hook_capsules(model: TendrilModel, q: np.ndarray) -> set[int]:
    """The capsules whose centre segment is nearest (ties within 1 um kept) to each hook's
    collar point (the hook tip less hook_length along its direction: where it leaves the
    spacer), at shape q: straight from the hooks' positions, no index arithmetic."""
    rw = _rw(model)
    P, D = rw.prickles(q[None])
    A, B, _ = rw.capsules(q[None])
    collar = P[0] - model.robot.prickles.hook_length_m * D[0]
    out: set[int] = set()
    for c in collar:
        d = _segment_distance(c, A[0], B[0])
        out |= {int(i) for i in np.nonzero(d <= d.min() + 1e-6)[0]}
    return out


def _shape(model: TendrilModel) -> np.ndarray:
    """A shape with every moving section extended half-way and slightly bent (robot frame)."""
    q = np.zeros(9)
    for j, sec in enumerate(model.robot.sections):
        q[3 * j] = 0.5 * (sec.length_min_m + sec.length_max_m)
        q[3 * j + 1] = 0.2 * sec.bend_max_rad
    return q


@pytest.mark.parametrize(("design", "prickles"), [
    ("ring", {}), ("ring", {"spacer": 0}), ("ring", {"section": "middle", "spacer": -1}),
    ("opposed", {}), ("opposed", {"opposed_tip_spacer": 3}),
])
def test_excused_capsules_are_the_ones_the_hooks_sit_on(design: str, prickles: dict) -> None:
    model = _model(design, **prickles)
    rw = _rw(model)
    excused = set(prickle_capsules(rw))
    for q in (np.array([model.robot.sections[j].length_min_m if k == 0 else 0.0
                        for j in range(3) for k in range(3)]), _shape(model)):
        assert _hook_capsules(model, q) <= excused, (design, prickles)
    # nothing excused that carries no hook (every excused capsule is nearest some hook)
    assert excused <= _hook_capsules(model, _shape(model)) | _neighbours_at_ends(model, excused)


def _neighbours_at_ends(model: TendrilModel, excused: set[int]) -> set[int]:
    """Capsules excused because a hook set sits on a section end (the spacer between two
    capsules): those within one capsule of a hook-carrying one."""
    hooks = _hook_capsules(model, _shape(model))
    return {c for c in excused if (c - 1) in hooks or (c + 1) in hooks}


def test_moving_the_opposed_tip_set_moves_the_excused_capsules() -> None:
    """Design B: the tip set on the tip's first spacer (1) and on its third (3) sit on
    different capsules of the tip, and the excused list follows (the bug of issue 21: the
    list pointed at the tip's distal end whatever the spacer)."""
    near = _model("opposed", opposed_tip_spacer=1)
    far = _model("opposed", opposed_tip_spacer=3)
    a = set(prickle_capsules(_rw(near)))
    b = set(prickle_capsules(_rw(far)))
    assert a != b
    tip = {int(c) for c in np.nonzero(near.layout.section == 2)[0]}
    last_tip = max(tip)
    assert last_tip not in a and last_tip not in b   # no hook at the tip's distal end
