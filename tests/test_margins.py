"""Clearance in units of the prediction error (issue 24, docs/margins.md).

Scene (written here, world frame m): the robot at the origin growing along +z, its 30 mm
reference loop at depth 1.00-1.03 m, and a panel whose face lies 1 mm inside the loop at -x
(tests/test_contact_clearance.py's brush scene without the bar). Robot: the built-in robot
with a stated prediction error of 5 mm RMS at the tip (largest axis). One loop on 60 knots,
planned with k = 0 (the panel kept 8 mm, accepted at 4 mm) and with k = 3 (the tip capsules
need 15 mm): the two plans differ, each passes the acceptance check and the independent check
on its own recorded rule, and the k = 0 plan fails the k = 3 rule. Reference for the rule:
this file's own sum, d - k sigma_tip s / L per capsule pair from a world query.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from planner.cli.main import main as tendril
from planner.core.acceptance import accept_schedule, fine_configurations
from planner.core.evaluation import AllowedContacts, ClearanceRule, sigma_fractions
from planner.core.plan_identity import plan_identity
from planner.core.plan_types import Context, PlanRequest
from planner.core.schedule import parse_schedule_csv
from planner.core.verify import verify_folder
from planner.independent.check import check_folder
from planner.independent.clearance import clearances
from planner.independent.shapes_fcl import scene_entries
from scenes.loaders import load_scene
from tendril_model import parse_robot
from tendril_model.description import default_robot_text

SCENE = """format = "tendril-scene/1"
units = "m"
frame = "world"

[base_pose]
position = [0.0, 0.0, 0.0]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]

[[objects]]
id = "panel"
kind = "panel"
shape = "box"
size = [0.02, 0.2, 0.2]
position = [-0.039, 0.0, 1.02]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]
"""
SIGMA_MM = 5.0
CALIBRATION = f"""
[calibration]
model = "kinematic"
prediction_rms_mm = [{SIGMA_MM}, 3.0, 2.0]
prediction_error_kind = "held-out"
"""


def _plan(tmp: Path, k: float) -> Path:
    out = tmp / f"k{k:g}"
    code = tendril(["plan", "--scene", str(tmp / "panel.toml"), "--robot", str(tmp / "robot.toml"),
                    "--task", "circumnutate", "--method", "optimal", "--knots", "60", "--loop-cycles", "1",
                    "--period-s", "20", "--amplitude-mm", "30", "--amplitude-growth-mm", "0",
                    "--growth-per-cycle-mm", "30", "--uncertainty-k", f"{k:g}", "--plots", "none", "--out", str(out)])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    tmp = Path(tmp_path_factory.mktemp("margins"))
    (tmp / "panel.toml").write_text(SCENE)
    (tmp / "robot.toml").write_text(default_robot_text() + CALIBRATION)
    return tmp, {k: _plan(tmp, k) for k in (0.0, 3.0)}


def _load(folder: Path):
    plan = json.loads((folder / "plan.json").read_text())
    robot = parse_robot(plan["robot"])  # the mm document plan.json carries
    scene = load_scene(plan["scene"]["source"])
    ctx = Context(PlanRequest(scene=scene, robot=robot, task="circumnutate", method="optimal"))
    sched = parse_schedule_csv((folder / "schedule.csv").read_text(), folder / "schedule.csv")
    return plan, ctx, sched


def _reference_margin(ctx: Context, Q: np.ndarray, k: float) -> float:
    """min over capsule-panel pairs of d - max(4 mm, k sigma_tip s/L): this test's own sum of
    the arc length (sections' lengths, equal pieces per section, distal ends)."""
    A, B, r = ctx.rw.capsules(Q)
    batch = ctx.world.query(A, B, r, margin=0.05)
    counts = [s.capsules for s in ctx.model.robot.sections]
    worst = np.inf
    for row in range(len(batch)):
        f, c = int(batch.knot[row]), int(batch.capsule[row])
        j = int(np.searchsorted(np.cumsum(counts), c, side="right"))
        i = c - sum(counts[:j])
        s = Q[f, 0::3]
        arc = s[:j].sum() + (i + 1) / counts[j] * s[j]
        need = max(0.004, k * SIGMA_MM * 1e-3 * arc / s.sum())
        worst = min(worst, float(batch.distance[row]) - need)
    return worst


def test_k0_and_k3_plan_differently_and_each_meets_its_rule(plans):
    _, folders = plans
    Q = {}
    for k, folder in folders.items():
        plan, ctx, sched = _load(folder)
        assert plan["status"] == "ok", plan["message"]
        rec = plan["clearance_rule"]
        assert rec["uncertainty_k"] == k and rec["prediction_rms_mm"] == SIGMA_MM
        rule = ClearanceRule.from_json(rec)
        verdict = accept_schedule(ctx, sched, AllowedContacts(), rule=rule)
        assert verdict.ok, verdict.problems
        # this test's own arithmetic agrees that the checked configurations keep the rule
        _, fine = fine_configurations(ctx, sched.t_s, ctx.act.lengths_from_counts(sched.counts))
        assert _reference_margin(ctx, fine.Q, k) >= -1e-9
        ind = check_folder(folder)
        assert ind.ok, ind.text()
        Q[k] = np.asarray(plan["section_q"]).reshape(len(plan["t_s"]), -1)
        sig = plan["metrics"]["min_clearance_sigma"]
        assert sig is not None and sig >= (k if k else 0.0) - 0.05
    # the plans differ: k = 3 keeps the panel farther
    assert not np.allclose(Q[0.0], Q[3.0], atol=1e-4)
    p0 = json.loads((folders[0.0] / "plan.json").read_text())["details"]["acceptance"]
    p3 = json.loads((folders[3.0] / "plan.json").read_text())["details"]["acceptance"]
    assert p3["min_sigma_clearance_mm"] > p0["min_sigma_clearance_mm"] + 3.0
    # the k = 0 schedule is refused by the k = 3 rule (acceptance and the independent check)
    _, ctx, sched = _load(folders[0.0])
    strict = ClearanceRule.from_json({**json.loads((folders[0.0] / "plan.json").read_text())["clearance_rule"],
                                      "uncertainty_k": 3.0})
    refused = accept_schedule(ctx, sched, AllowedContacts(), rule=strict)
    assert not refused.ok and any("prediction error" in str(p) for p in refused.problems), refused.problems


def _edit_rule(folder: Path, dest: Path, reseal: bool, **changes) -> Path:
    """A copy of the folder with clearance_rule edited; ``reseal``: schedule.json's plan_sha256
    rewritten to match (a forger who knows the identity rule)."""
    dest.mkdir()
    for f in folder.iterdir():
        if f.is_file():
            (dest / f.name).write_bytes(f.read_bytes())
    plan = json.loads((dest / "plan.json").read_text())
    plan["clearance_rule"].update(changes)
    (dest / "plan.json").write_text(json.dumps(plan, indent=1))
    if reseal:
        meta = json.loads((dest / "schedule.json").read_text())
        meta["plan_sha256"] = hashlib.sha256(plan_identity(plan)).hexdigest()
        (dest / "schedule.json").write_text(json.dumps(meta, indent=1))
    return dest


def test_verify_on_an_edited_k(plans):
    tmp, folders = plans
    # edited down, not resealed: refused on the plan's identity
    bare = verify_folder(_edit_rule(folders[3.0], tmp / "down_bare", False, uncertainty_k=0.0))
    assert not bare.ok and any("plan_sha256" in p for p in bare.problems)
    # edited down and resealed: enforced as recorded; the schedule is still safe (it met k = 3),
    # so it passes, and the verdict shows the k the check held it to
    down = verify_folder(_edit_rule(folders[3.0], tmp / "down", True, uncertainty_k=0.0))
    assert down.ok, down.problems
    assert "k = 0" in down.facts["clearance_rule"]
    # the k = 0 plan with its k edited up (resealed) is refused: it is not safe by that rule
    up = verify_folder(_edit_rule(folders[0.0], tmp / "up", True, uncertainty_k=3.0))
    assert not up.ok and any("prediction error" in p for p in up.problems), up.problems
    assert not check_folder(tmp / "up").ok
    # the prediction error edited down is refused whatever the hash: it is the robot's
    low = verify_folder(_edit_rule(folders[3.0], tmp / "low", True, prediction_rms_mm=1.0))
    assert not low.ok and any("not the robot file's prediction error" in p for p in low.problems)
    assert not check_folder(tmp / "low").ok


def test_nan_never_passes():
    rule = ClearanceRule(0.004, 0.0, ("bar",), 2.0, 0.005)
    assert np.isnan(rule.required_at("panel", np.nan))
    assert rule.required_at("panel", 0.004) == pytest.approx(0.008)   # k sigma above d_safe
    assert rule.required_at("panel", 0.001) == pytest.approx(0.004)   # d_safe above k sigma
    assert rule.required_at("bar", 0.004) == 0.0                      # attachable: no k sigma
    for bad in (float("nan"), float("inf"), -1.0, True):
        with pytest.raises(ValueError):
            ClearanceRule.from_json({"d_safe_m": 0.004, "d_safe_attachable_m": 0.0, "uncertainty_k": bad})
        with pytest.raises(ValueError):
            ClearanceRule.from_json({"d_safe_m": 0.004, "d_safe_attachable_m": 0.0, "prediction_rms_mm": bad})
    # a NaN shape has NaN fractions, so a NaN requirement
    robot = parse_robot(tomllib.loads(default_robot_text() + CALIBRATION))
    ctx_model = Context(PlanRequest(scene=load_scene("builtin:iss-rack"), robot=robot, task="attach",
                                    method="optimal")).model
    Qn = np.full((1, 9), np.nan)
    assert np.isnan(sigma_fractions(ctx_model, Qn)).all()
    # the independent search: a NaN k-sigma requirement is too close whatever the distance
    scene = load_scene("builtin:iss-rack")
    entries = scene_entries(scene)[:1]
    A = np.array([[[0.0, 0.0, 5.0]]])
    B = np.array([[[0.0, 0.0, 5.1]]])
    r = np.array([[0.01]])
    res = clearances(A, B, r, entries, np.array([0.004]), extra=np.array([[np.nan]]), uncertain=np.array([True]))
    assert res.too_close, "a NaN requirement must not pass"
    fine = clearances(A, B, r, entries, np.array([0.004]), extra=np.array([[0.01]]), uncertain=np.array([True]))
    assert not fine.too_close


def test_a_plan_without_a_checked_schedule_does_not_claim_a_margin():
    """A failed plan has no acceptance facts: its margin is "not measured", not "of the model
    only (the robot file states no prediction error)", which would be false for a robot file
    that states one."""
    from planner.core.acceptance import sigma_words
    from tendril_model import TendrilModel, load_default_robot

    model = TendrilModel(load_default_robot())
    assert sigma_words({}, model) == "not measured (no schedule was checked)"
    assert sigma_words({"margin_of": "model only"}, model).startswith("of the model only")
