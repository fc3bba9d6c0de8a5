"""``tendril verify``: re-derive a plan folder's safety from its schedule.csv alone.

The schedule goes through the very acceptance check ``plan`` ran before writing it
(:func:`planner.core.acceptance.accept_schedule`: counts -> tendon lengths -> shapes ->
limits and collision at 4x the rows' resolution), plus the metadata hashes. Nothing
from plan.json's predicted shapes is trusted; plan.json supplies only the
robot description, the scene reference, the base pose, the allowed contacts and the
clearance rule (each object's safety distance).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.core.acceptance import accept_schedule
from planner.core.errors import PlanInputError
from planner.core.evaluation import AllowedContacts, ClearanceRule
from planner.core.plan_identity import plan_identity
from planner.core.plan_types import Context, PlanRequest
from planner.core.schedule import SCHEDULE_FORMAT, motor_tensions, read_schedule_csv
from tendril_model import parse_robot


@dataclass
class Verdict:
    ok: bool
    problems: list[str] = field(default_factory=list)
    facts: dict = field(default_factory=dict)

    def text(self) -> str:
        head = "PASS" if self.ok else "FAIL"
        lines = [f"verify: {head}"]
        lines += [f"  {k}: {v}" for k, v in self.facts.items()]
        lines += [f"  violation: {p}" for p in self.problems]
        return "\n".join(lines)


def _load_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise PlanInputError(f"{path}: file not found (expected a plan folder)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise PlanInputError(f"{path}: not readable JSON ({exc})") from None


def verify_folder(folder: Path, scene_spec: str | None = None, base_pose=None, factor: int = 4) -> Verdict:
    """Check a plan folder; returns a Verdict (bad input raises PlanInputError/SceneInputError)."""
    from scenes.loaders import load_scene

    folder = Path(folder)
    if not folder.is_dir():
        raise PlanInputError(f"{folder}: expected a plan folder")
    plan_path = folder / "plan.json"
    plan = _load_json(plan_path)
    if plan.get("format") != "tendril-plan/1":
        raise PlanInputError(f"{plan_path}: format: expected \"tendril-plan/1\", got {plan.get('format')!r}")
    problems: list[str] = []
    csv_path = folder / "schedule.csv"
    if not csv_path.exists():
        return Verdict(False, [f"no schedule.csv (plan status {plan.get('status')!r}: {plan.get('message', '')})"])
    sched = read_schedule_csv(csv_path)
    robot = parse_robot(plan["robot"], source=f"{plan_path}:robot")
    meta_path = folder / "schedule.json"
    meta = _load_json(meta_path)
    if meta.get("format") != SCHEDULE_FORMAT:
        problems.append(f"schedule.json format {meta.get('format')!r}, expected {SCHEDULE_FORMAT!r}")
    if meta.get("robot_sha256") != robot.sha256():
        problems.append("schedule.json robot_sha256 does not match plan.json's robot")

    if meta.get("plan_sha256") != hashlib.sha256(plan_identity(plan)).hexdigest():
        problems.append("schedule.json plan_sha256 does not match plan.json")
    if list(meta.get("counts_per_mm", [])) != list(robot.motors.counts_per_mm):
        problems.append("schedule.json counts_per_mm differ from the robot description")

    spec = scene_spec or plan["scene"]["source"]
    scene = load_scene(spec)
    if scene_spec is None and scene.sha256 != plan["scene"]["sha256"]:
        problems.append(f"scene {spec} changed since planning (sha256 differs)")
    if base_pose is not None:
        scene.base_pose = base_pose
    else:
        from scenes.model import Pose

        bp = plan["base_pose"]
        scene.base_pose = Pose(np.array(bp["position_m"], float), np.array(bp["quaternion_xyzw"], float))
    ctx = Context(PlanRequest(scene=scene, robot=robot, task=plan.get("task", "circumnutate"),
                              method=plan.get("method", "optimal")))
    ac = plan.get("allowed_contacts") or {}
    allowed = AllowedContacts([(int(c), str(o)) for c, o in ac.get("pairs", [])], int(ac.get("start_knot", 0)))
    if allowed.pairs and not 0 <= allowed.start < len(sched.t_s):
        raise PlanInputError(f"{plan_path}: allowed_contacts.start_knot: expected a knot index below {len(sched.t_s)}")
    # the safety distances the plan was accepted on (plans written before the rule: no penetration)
    try:
        rule = ClearanceRule.from_json(plan.get("clearance_rule"))
    except (KeyError, TypeError, ValueError):
        raise PlanInputError(f"{plan_path}: clearance_rule: expected d_safe_m, d_safe_attachable_m (m) and "
                             "attachable_ids") from None
    verdict = accept_schedule(ctx, sched, allowed, factor=factor, rule=rule)
    problems += verdict.problems
    problems += tension_record_problems(robot, meta, verdict.row_tension_n)
    facts = {"rows": len(sched.t_s), "duration_s": float(sched.t_s[-1] - sched.t_s[0]), **verdict.facts()}
    return Verdict(not problems, problems, facts)


#: schedule.json's tensions are written to 4 decimals; this much (N) more is a different prediction.
TENSION_RECORD_TOL_N = 1e-3


def tension_record_problems(robot, meta: dict, row_tension_n: np.ndarray | None) -> list[str]:
    """A statics robot's schedule.json must carry the tensions (N, motor order) the statics
    model predicts from the counts, as recomputed by the acceptance check (``row_tension_n``,
    tendon order); a kinematic robot's has none to check."""
    if row_tension_n is None:
        return []
    recorded = meta.get("tension_n")
    expected = motor_tensions(robot, row_tension_n)
    try:
        rec = np.asarray(recorded, dtype=float)
    except (TypeError, ValueError):
        rec = None
    if rec is None or rec.shape != expected.shape:
        return [f"schedule.json tension_n: expected {expected.shape[0]} rows of 9 tensions (N), the statics "
                "model's prediction from the counts"]
    worst = np.abs(rec - expected)
    if not worst.max() <= TENSION_RECORD_TOL_N:
        k, m = (int(v) for v in np.unravel_index(np.nanargmax(np.nan_to_num(worst, nan=np.inf)), worst.shape))
        return [f"schedule.json tension_n row {k} motor_{m}: {rec[k, m]:g} N recorded, the counts give "
                f"{expected[k, m]:.4f} N"]
    return []
