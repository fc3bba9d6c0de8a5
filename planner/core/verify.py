"""``tendril verify``: re-derive a plan folder's safety from its schedule.csv alone.

The schedule goes through the very acceptance check ``plan`` ran before writing it
(:func:`planner.core.acceptance.accept_schedule`: the start state, counts -> tendon lengths
-> shapes -> limits and collision at 4x the rows' resolution), plus the metadata hashes.
Nothing from plan.json's predicted shapes is trusted; plan.json supplies only the robot
description, the scene load record (scenes/record.py: the scene is reloaded exactly as it
was planned, every file it was built from checked by sha256), the base pose, the start
state, the allowed contacts and the clearance rule (each object's safety distance).

plan.json and schedule.csv are read once; the verdict keeps the bytes it checked (and
their sha256), so ``schedule export`` writes its header from exactly those bytes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.core.acceptance import accept_schedule, sigma_words
from planner.core.errors import PlanInputError
from planner.core.evaluation import AllowedContacts, ClearanceRule, prediction_sigma_m, prickle_capsules
from planner.core.plan_identity import plan_identity
from planner.core.plan_types import Context, PlanRequest
from planner.core.schedule import (
    SCHEDULE_FORMAT,
    HeaderCheck,
    Schedule,
    StartState,
    motor_tensions,
    parse_schedule_csv,
    scene_files_sha256,
)
from scenes.meshes import MESH_EXTENSIONS
from scenes.record import SceneRecordMismatch, load_recorded_scene
from tendril_model import RobotDescription, parse_robot


@dataclass
class Verdict:
    """The verdict on a plan folder: ``ok``, the problems, the figures (``facts``); for a
    folder whose schedule was checked also the schedule, the robot and ``check`` (the hashes
    of the bytes verified and what they were checked against, for the C header)."""

    ok: bool
    problems: list[str] = field(default_factory=list)
    facts: dict = field(default_factory=dict)
    schedule: Schedule | None = None
    robot: RobotDescription | None = None
    check: HeaderCheck | None = None

    def text(self) -> str:
        head = "PASS" if self.ok else "FAIL"
        lines = [f"verify: {head}"]
        lines += [f"  {k}: {v}" for k, v in self.facts.items()]
        lines += [f"  violation: {p}" for p in self.problems]
        return "\n".join(lines)


def _read_bytes(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise PlanInputError(f"{path}: file not found (expected {what})") from None
    except OSError as exc:
        raise PlanInputError(f"{path}: cannot read ({exc.strerror or exc})") from None


def _json(data: bytes, path: Path) -> dict:
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanInputError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise PlanInputError(f"{path}: expected a JSON object")
    return doc


def _load_json(path: Path) -> dict:
    return _json(_read_bytes(path, "a plan folder"), path)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass
class _Scene:
    """The scene verify checks against and how it got it."""

    scene: object
    planned: bool
    words: str
    files: list[dict]


def _scene(plan: dict, plan_path: Path, scene_spec: str | None, base_pose) -> _Scene:
    """The planned scene reloaded from plan.json's record (SceneRecordMismatch when a file
    changed), or the ``scene_spec``/``base_pose`` given on the command line, said so."""
    from scenes.loaders import load_scene  # lazy: trimesh for mesh scenes
    from scenes.record import recorded_pose

    rec = plan.get("scene") or {}
    if scene_spec is None:
        scene = load_recorded_scene(plan, str(plan_path))
        words = f"the planned scene {rec.get('source')}"
    else:
        # the recorded units apply to a bare mesh given instead (a newer scan of the same rack);
        # any other scene file says its own units
        bare = Path(scene_spec).suffix.lower() in MESH_EXTENSIONS
        scene = load_scene(scene_spec, units=rec.get("units", "m") if bare else "m")
        ids = rec.get("attachable_from_command_line") or []
        if ids:
            from scenes.features import mark_attachable

            mark_attachable(scene, ids, f"{plan_path}", "scene.attachable_from_command_line")
        words = f"the scene {scene_spec} given with --scene (planned: {rec.get('source')})"
        try:
            scene.base_pose = recorded_pose(plan)
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanInputError(f"{plan_path}: base_pose: {exc}") from None
    if base_pose is not None:
        scene.base_pose = base_pose
        p, q = base_pose.position_m, base_pose.quaternion_xyzw
        words += (f", base pose {','.join(f'{v:g}' for v in p)},{','.join(f'{v:g}' for v in q)} given with "
                  "--base-pose (not the planned one)")
    files = scene.metadata.get("files", []) if scene.metadata else []
    return _Scene(scene, scene_spec is None and base_pose is None, words, list(files))


def _metadata_problems(meta: dict, plan: dict, robot: RobotDescription, csv_sha: str) -> tuple[list[str], str]:
    """schedule.json against plan.json, the robot and schedule.csv's bytes: the problems and
    whether the schedule is the one planned ("yes", "no: ...", "unknown: ...")."""
    problems: list[str] = []
    if meta.get("format") != SCHEDULE_FORMAT:
        problems.append(f"schedule.json format {meta.get('format')!r}, expected {SCHEDULE_FORMAT!r}")
    if meta.get("robot_sha256") != robot.sha256():
        problems.append("schedule.json robot_sha256 does not match plan.json's robot")
    if meta.get("plan_sha256") != _sha(plan_identity(plan)):
        problems.append("schedule.json plan_sha256 does not match plan.json")
    if list(meta.get("counts_per_mm", [])) != list(robot.motors.counts_per_mm):
        problems.append("schedule.json counts_per_mm differ from the robot description")
    planned = meta.get("schedule_sha256")
    if planned is None:
        as_planned = "unknown: schedule.json records no schedule_sha256 (written before it did)"
    elif planned == csv_sha:
        as_planned = "yes"
    else:
        as_planned = ("no: schedule.csv differs from the schedule planned (sha256 differs from schedule.json's "
                      "schedule_sha256); checked on its merits")
    return problems, as_planned


def _inputs(plan: dict, plan_path: Path, n_rows: int) -> tuple[AllowedContacts, ClearanceRule, StartState]:
    """plan.json's allowed contacts, clearance rule and start state (PlanInputError if bad)."""
    try:
        ac = plan.get("allowed_contacts") or {}
        allowed = AllowedContacts([(int(c), str(o)) for c, o in ac.get("pairs", [])], int(ac.get("start_knot", 0)))
    except (TypeError, ValueError, AttributeError):
        raise PlanInputError(f"{plan_path}: allowed_contacts: expected pairs [[capsule, object id], ...] and "
                             "start_knot (a knot index)") from None
    if allowed.pairs and not 0 <= allowed.start < n_rows:
        raise PlanInputError(f"{plan_path}: allowed_contacts.start_knot: expected a knot index below {n_rows}")
    try:
        rule = ClearanceRule.from_json(plan.get("clearance_rule"))
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanInputError(f"{plan_path}: clearance_rule: expected d_safe_m > 0, d_safe_attachable_m >= 0 (m) and "
                             f"attachable_ids ({exc})") from None
    try:
        start = StartState.from_json(plan.get("start_state"))
    except (KeyError, TypeError, ValueError) as exc:
        raise PlanInputError(f"{plan_path}: start_state: expected t_s (s) and 9 integer counts ({exc})") from None
    return allowed, rule, start


def verify_folder(folder: Path, scene_spec: str | None = None, base_pose=None, factor: int = 4) -> Verdict:
    """Check a plan folder; returns a Verdict (bad input raises PlanInputError/SceneInputError).
    ``scene_spec``/``base_pose``: check against another scene or base pose than the planned
    ones (allowed; said in the verdict and in the header's check)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise PlanInputError(f"{folder}: expected a plan folder")
    plan_path = folder / "plan.json"
    plan_data = _read_bytes(plan_path, "a plan folder")
    plan = _json(plan_data, plan_path)
    if plan.get("format") != "tendril-plan/1":
        raise PlanInputError(f"{plan_path}: format: expected \"tendril-plan/1\", got {plan.get('format')!r}")
    csv_path = folder / "schedule.csv"
    if not csv_path.exists():
        return Verdict(False, [f"no schedule.csv (plan status {plan.get('status')!r}: {plan.get('message', '')})"])
    csv_data = _read_bytes(csv_path, "the plan's schedule")
    try:
        sched = parse_schedule_csv(csv_data.decode(), csv_path)
    except UnicodeDecodeError:
        raise PlanInputError(f"{csv_path}: expected UTF-8 text") from None
    robot = parse_robot(plan["robot"], source=f"{plan_path}:robot")
    meta = _load_json(folder / "schedule.json")
    problems, as_planned = _metadata_problems(meta, plan, robot, _sha(csv_data))
    allowed, rule, start = _inputs(plan, plan_path, len(sched.t_s))
    try:
        got = _scene(plan, plan_path, scene_spec, base_pose)
    except SceneRecordMismatch as exc:
        facts = {"rows": len(sched.t_s), "schedule_as_planned": as_planned, "scene": "not checked"}
        return Verdict(False, [*problems, *exc.problems], facts)
    ctx = Context(PlanRequest(scene=got.scene, robot=robot, task=plan.get("task", "circumnutate"),
                              method=plan.get("method", "optimal")))
    problems += allowed_problems(ctx, allowed)
    problems += sigma_record_problems(robot, rule)
    if got.planned:
        problems += rule_record_problems(ctx, rule)
    verdict = accept_schedule(ctx, sched, allowed, factor=factor, rule=rule, start=start)
    problems += verdict.problems
    problems += tension_record_problems(robot, meta, verdict.row_tension_n)
    facts = {"rows": len(sched.t_s), "duration_s": float(sched.t_s[-1] - sched.t_s[0]), **verdict.facts(),
             "schedule_as_planned": as_planned, "checked_against": got.words,
             "start_state": f"{start.words()}: t = {start.t_s:g} s, counts {list(start.counts)}",
             "clearance_rule": rule.words(), "margin": sigma_words(verdict.facts(), ctx.model),
             "robot_sha256": robot.sha256(),
             "base_pose": ",".join(f"{v:g}" for v in (*got.scene.base_pose.position_m,
                                                      *got.scene.base_pose.quaternion_xyzw))}
    files = (("plan.json", str(plan_path), _sha(plan_data)), ("schedule.csv", str(csv_path), _sha(csv_data)),
             ("robot", f"{plan_path}:robot", robot.sha256()),
             *((f"scene {f['role']}", f["path"], f["sha256"]) for f in got.files))
    lo, hi = ctx.act.position_limits()
    check = HeaderCheck(_sha(plan_data), _sha(csv_data), robot.sha256(),
                        scene_files_sha256(got.files, getattr(got.scene, "source", "")), files, rule.words(),
                        got.words, got.planned, tuple(int(v) for v in lo), tuple(int(v) for v in hi),
                        "PASS" if not problems else "FAIL")
    return Verdict(not problems, problems, facts, sched, robot, check)


def allowed_problems(ctx: Context, allowed: AllowedContacts) -> list[str]:
    """plan.json's allowed contacts may excuse only capsules that carry prickles (the robot
    model's, planner.core.evaluation.prickle_capsules) touching an attachable feature of the
    scene checked against: anything else would hide a collision."""
    caps = set(prickle_capsules(ctx.rw))
    feats = {f.id for f in ctx.features}
    bad = [(c, o) for c, o in allowed.pairs if c not in caps or o not in feats]
    if not bad:
        return []
    c, o = bad[0]
    return [f"allowed_contacts: pair [{c}, {o!r}] is not a prickle capsule ({sorted(caps)}) on an attachable "
            f"feature ({', '.join(sorted(feats)) or 'none'}): it would excuse a collision ({len(bad)} such pairs)"]


def sigma_record_problems(robot: RobotDescription, rule: ClearanceRule) -> list[str]:
    """The recorded prediction error must be the robot file's (docs/margins.md): a figure
    edited down would hold the plan to a smaller k-sigma margin than the robot's error. The
    recorded k is the plan's claim, enforced as recorded and shown in the verdict."""
    own = prediction_sigma_m(robot)
    if abs(own - rule.prediction_rms_m) <= 1e-9:
        return []
    pe = robot.prediction_error
    key = "prediction_rms_mm" if pe is None else pe.planning_key
    return [f"clearance_rule.prediction_rms_mm {rule.prediction_rms_m * 1e3:g} mm is not the robot file's prediction "
            f"error ({own * 1e3:g} mm, the largest axis of [calibration] {key})"]


def rule_record_problems(ctx: Context, rule: ClearanceRule) -> list[str]:
    """The clearance rule's attachable ids must be the planned scene's attachable features
    (an object wrongly listed would be held only to no penetration)."""
    feats = tuple(sorted(f.id for f in ctx.features))
    if tuple(sorted(rule.attachable_ids)) == feats:
        return []
    return [f"clearance_rule.attachable_ids {list(rule.attachable_ids)} are not the scene's attachable features "
            f"{list(feats)}"]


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
