"""Safety distances per object (planner.core.evaluation.ClearanceRule, docs/collision.md):
a circumnutation may brush an attachable bar within the capture distance (the planner keeps
``d_safe_attachable``, 2 mm, from it) while it keeps ``d_safe`` (8 mm) from a panel, and the
acceptance check refuses the same brush against an object that is not attachable.

Scene (written here): the robot at the origin growing along +z, its 30 mm reference loop at
depth 1.00-1.03 m; an attachable 13 mm bar along y whose surface lies 0.5 mm inside the loop
at +x, and a panel whose face lies 1 mm inside it at -x. One loop on 60 knots.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.acceptance import accept_schedule
from planner.core.contacts import holds, hook_feature_distances
from planner.core.evaluation import RULE_FRACTION, ClearanceRule
from planner.core.plan_types import Context
from planner.methods import plan
from planner.options import plan_request

SCENE = """format = "tendril-scene/1"
units = "m"
frame = "world"

[base_pose]
position = [0.0, 0.0, 0.0]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]

[[objects]]
id = "bar"
kind = "bar"
shape = "capsule"
radius = 0.0065
length = 0.2
position = [0.036, 0.0, 1.02]
quaternion_xyzw = [0.707106781, 0.0, 0.0, 0.707106781]
attachable = true
diameter = 0.013
axis = [0.0, 1.0, 0.0]

[[objects]]
id = "panel"
kind = "panel"
shape = "box"
size = [0.02, 0.2, 0.2]
position = [-0.039, 0.0, 1.02]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]
"""
D_SAFE_M, D_SAFE_ATTACHABLE_M = 0.008, 0.002


@pytest.fixture(scope="module")
def brush(tmp_path_factory):
    path = Path(tmp_path_factory.mktemp("brush")) / "brush.toml"
    path.write_text(SCENE)
    req = plan_request(scene=str(path), task="circumnutate", method="optimal", knots=60, loop_cycles=1,
                       period_s=20, amplitude_mm=30, amplitude_growth_mm=0, growth_per_cycle_mm=30,
                       d_safe_mm=D_SAFE_M * 1e3, d_safe_attachable_mm=D_SAFE_ATTACHABLE_M * 1e3)
    res = plan(req)
    return req, Context(req), res


def _per_object_clearance(ctx: Context, Q: np.ndarray) -> dict[str, float]:
    A, B, r = ctx.rw.capsules(Q)
    batch = ctx.world.query(A, B, r, margin=0.05)
    out: dict[str, float] = {}
    for i in range(len(batch)):
        o = batch.object_ids[batch.object_index[i]]
        out[o] = min(out.get(o, np.inf), float(batch.distance[i]))
    return out


def test_circumnutation_brushes_the_bar_and_keeps_clear_of_the_panel(brush):
    req, ctx, res = brush
    assert res.status == "ok", res.message
    clear = _per_object_clearance(ctx, res.Q)
    # the bar: closer than the panel's safety distance allows, but never penetrated
    assert 0.0 < clear["bar"] < RULE_FRACTION * D_SAFE_M
    assert clear["bar"] >= D_SAFE_ATTACHABLE_M - 1e-3
    # the panel keeps d_safe (the loop gives way there; within 1 mm at 60 knots)
    assert clear["panel"] >= D_SAFE_M - 1e-3
    # a prickle comes within the capture distance of the bar's surface, and the plan records it
    P, D = ctx.rw.prickles(res.Q)
    surface, cos_f = hook_feature_distances(P, D, ctx.features[0])
    capture = ctx.model.robot.prickles.capture_distance_m
    assert float(surface.min()) <= capture
    # the touch (a hook within the capture distance, whichever way it faces) is recorded
    near = np.nonzero((surface <= capture).any(axis=1))[0]
    assert res.metrics["time_to_touch_s"] == pytest.approx(float(res.t[near[0]]))
    # the time to contact is the first knot where a hook within it also faces the bar
    held = np.nonzero(holds(surface, cos_f, capture).any(axis=1))[0]
    expected = float(res.t[held[0]]) if len(held) else None
    assert res.metrics["time_to_contact_s"] == expected
    assert res.extra["acceptance"]["min_safety_margin_mm"] >= 0.0


def test_acceptance_refuses_the_same_brush_against_an_object_not_attachable(brush):
    req, ctx, res = brush
    assert res.schedule is not None
    rule = ctx.clearance_rule  # the acceptance's: d_safe from the panel, no penetration of the bar
    assert rule.attachable_ids == ("bar",) and rule.required_m("bar") == 0.0
    assert rule.required_m("panel") == pytest.approx(RULE_FRACTION * D_SAFE_M)
    assert accept_schedule(ctx, res.schedule, res.allowed, rule=rule).ok
    # the very schedule, with the bar held to the panel's safety distance
    strict = ClearanceRule(RULE_FRACTION * D_SAFE_M, 0.0, attachable_ids=())
    verdict = accept_schedule(ctx, res.schedule, res.allowed, rule=strict)
    assert not verdict.ok
    refusal = "from object bar, closer than the 4 mm the acceptance requires"
    assert any(refusal in p for p in verdict.problems), verdict.problems
    # no penetration anywhere: only the rule refuses it
    assert verdict.min_clearance_m > 0.0


def test_verify_applies_the_rule_plan_json_records(brush, tmp_path):
    import json

    from planner.core.verify import verify_folder
    from planner.output.plan_folder import write_plan_folder

    req, ctx, res = brush
    folder = tmp_path / "plan"
    write_plan_folder(res, folder, report=False)
    recorded = json.loads((folder / "plan.json").read_text())["clearance_rule"]
    assert recorded["attachable_ids"] == ["bar"] and recorded["d_safe_m"] == pytest.approx(RULE_FRACTION * D_SAFE_M)
    assert verify_folder(folder).ok
    # the same folder, its rule holding the bar to d_safe too: refused on the clearance
    plan = json.loads((folder / "plan.json").read_text())
    plan["clearance_rule"]["attachable_ids"] = []
    (folder / "plan.json").write_text(json.dumps(plan))
    verdict = verify_folder(folder)
    assert not verdict.ok
    refusal = "from object bar, closer than the 4 mm the acceptance requires"
    assert any(refusal in p for p in verdict.problems), verdict.problems


def test_the_batch_summary_counts_touches_and_contacts():
    from planner.batch.summary import method_stats

    rows = [{"status": "ok", "time_to_contact_s": 12.0, "metrics_extra": '{"time_to_touch_s": 10.0}'},
            {"status": "ok", "time_to_contact_s": None, "metrics_extra": '{"time_to_touch_s": 30.0}'},
            {"status": "infeasible", "time_to_contact_s": None, "metrics_extra": '{"time_to_touch_s": null}'},
            {"status": "error", "time_to_contact_s": None, "metrics_extra": None}]
    s = method_stats(rows)
    assert s["runs_with_contact"] == 1 and s["median_time_to_contact_s"] == 12.0
    assert s["runs_with_touch"] == 2 and s["median_time_to_touch_s"] == 20.0
    assert s["touch_probability"] == pytest.approx(0.25)  # within CONTACT_WITHIN_S = 20 s
    assert s["contact_probability"] == pytest.approx(0.25)
