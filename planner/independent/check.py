"""``tendril verify --independent``: a second check of a plan folder that shares no code with
the acceptance path beyond reading the scene's files (docs/independent.md).

From schedule.csv's counts alone, through this package's own robot reading, actuation,
ODE forward kinematics and python-fcl distances: the start state, motor rates and count
ranges on the rows; section lengths, bends and the clearance rule at dense configurations
between the rows (motors linear, as the hardware moves). SI inside (m, rad, s; world frame
for clearance); the figures are in mm and deg for people.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planner.independent.clearance import ClearanceResult, Excused, clearances
from planner.independent.folder import load_planned_scene, read_plan, read_rows
from planner.independent.frames import capsule_chain, chain_points
from planner.independent.limits import margins, outside_count_range, row_problems, shape_problems
from planner.independent.record import from_start, read_allowed, read_rule, units_problems
from planner.independent.robot_file import RobotSpec, read_robot
from planner.independent.sampling import TooManyConfigurations, dense
from planner.independent.shapes_fcl import scene_entries
from planner.independent.tendons import shapes_from_counts
from scenes.record import SceneRecordMismatch

#: No backbone point moves more than this fraction of the thinnest capsule radius between checks.
STEP_FRACTION = 0.25
#: Tolerances of the verdict: the fcl distances err by up to 0.03 mm (shapes_fcl), the two
#: checks sample between rows differently; a section length is computed in closed form.
CLEARANCE_TOL_M = 5e-5
LENGTH_TOL_M = 1e-5
BEND_TOL_RAD = 1e-6
#: The independent minimum clearance must reproduce plan.json's acceptance figure this closely (mm).
AGREEMENT_TOL_MM = 0.5
#: The tip the counts command (in the recorded base pose) must lie this close (mm) to plan.json's
#: planned tip_m: rounding to counts moves it (measured over the campaign: up to 1.9 mm with
#: 9.5 counts/mm, 0.6 mm with 38.2).
TIP_AGREEMENT_MM = 5.0
MAX_LISTED = 3


@dataclass
class IndependentVerdict:
    ok: bool
    problems: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)

    def text(self) -> str:
        lines = [f"verify --independent: {'PASS' if self.ok else 'FAIL'}"]
        lines += [f"  {k}: {v}" for k, v in self.figures.items()]
        lines += [f"  problem: {p}" for p in self.problems]
        return "\n".join(lines)


def _world_capsules(robot: RobotSpec, Q: np.ndarray, ends: np.ndarray | None, scene
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A, B, r = capsule_chain(robot, Q, ends)
    R, p = scene.base_pose.rotation, scene.base_pose.position_m
    return A @ R.T + p, B @ R.T + p, r


def sigma_requirement(robot: RobotSpec, Q: np.ndarray, rule, entries) -> tuple[np.ndarray, np.ndarray]:
    """(F, C) k x the prediction error (m) at each capsule's distal end, the tip's sigma
    scaled by the arc length from the base over the robot's arc length (this check's own sum
    of the section lengths Q[:, 3j] over equal arc pieces), and (N,) which entries it holds
    to it (every object that is not attachable)."""
    pieces = [(j, (i + 1) / sec.capsules) for j, sec in enumerate(robot.sections) for i in range(sec.capsules)]
    k = rule.uncertainty_k if rule else 0.0
    sigma = rule.tip_sigma_m if rule else 0.0
    extra = np.zeros((len(Q), len(pieces)))
    if k > 0.0 and sigma > 0.0:
        total = Q[:, 0] + Q[:, 3] + Q[:, 6]
        for c, (j, frac) in enumerate(pieces):
            arc = sum(Q[:, 3 * i] for i in range(j)) + frac * Q[:, 3 * j]
            extra[:, c] = k * sigma * arc / total
    uncertain = np.array([rule is not None and e.object_id not in rule.attachable_ids for e in entries], bool)
    return extra, uncertain


def _clearance_problems(res: ClearanceResult, tf: np.ndarray) -> list[str]:
    worst: dict[str, tuple] = {}
    for f, c, o, d, need in res.too_close:
        if o not in worst or d - need < worst[o][3] - worst[o][4]:
            worst[o] = (f, c, o, d, need)
    out = []
    for f, c, o, d, need in sorted(worst.values(), key=lambda w: w[3] - w[4])[:MAX_LISTED]:
        what = f"penetrates {o} by {-d * 1e3:.3f} mm" if d < 0 else \
            f"is {d * 1e3:.3f} mm from {o}, closer than the {need * 1e3:g} mm the rule requires"
        out.append(f"clearance at t = {tf[f]:.3f} s: capsule {c} {what}")
    if len(worst) > MAX_LISTED:
        out.append(f"clearance: {len(worst) - MAX_LISTED} more objects too close")
    return out


def _agreement(plan: dict, found_mm: float) -> list[str]:
    rec = ((plan.get("details") or {}).get("acceptance") or {}).get("min_clearance_mm")
    if not isinstance(rec, (int, float)):
        return ["plan.json details.acceptance.min_clearance_mm: missing, nothing to compare the clearance with"]
    if not abs(found_mm - rec) <= AGREEMENT_TOL_MM:
        return [f"clearance: plan.json's acceptance figure is {rec:g} mm, the independent check finds "
                f"{found_mm:.3f} mm (the folder does not describe the plan that was accepted)"]
    return []


def _tip_agreement(plan: dict, robot: RobotSpec, scene, t: np.ndarray, counts: np.ndarray) -> list[str]:
    """The counts, through this check's kinematics and the recorded base pose, must put the tip
    where plan.json says the plan put it (its tip_m at its t_s, interpolated to the rows)."""
    try:
        tp, tip = np.asarray(plan["t_s"], float), np.asarray(plan["tip_m"], float)
        ok = tip.ndim == 2 and tip.shape == (len(tp), 3) and len(tp) > 0
    except (KeyError, TypeError, ValueError):
        ok = False
    if not ok:
        return ["plan.json t_s/tip_m: missing, nothing to compare the robot's position with"]
    _, p, _ = chain_points(shapes_from_counts(robot, counts), [[1.0]] * 3)
    mine = p @ scene.base_pose.rotation.T + scene.base_pose.position_m
    planned = np.column_stack([np.interp(t, tp, tip[:, i]) for i in range(3)])
    dev = np.linalg.norm(mine - planned, axis=1)
    k = int(np.argmax(dev))
    if not dev[k] <= TIP_AGREEMENT_MM * 1e-3:
        return [f"position: at t = {t[k]:.3f} s the counts put the tip {dev[k] * 1e3:.1f} mm from plan.json's tip_m "
                "(the base pose or the schedule is not the one planned)"]
    return []


def check_folder(folder: str | Path, step_fraction: float = STEP_FRACTION) -> IndependentVerdict:
    """The independent verdict on a plan folder (bad input raises IndependentInputError or the
    scene loader's SceneInputError)."""
    start = time.perf_counter()
    folder = Path(folder)
    plan = read_plan(folder)
    robot = read_robot(plan.get("robot"), f"{folder / 'plan.json'}:robot")
    if not (folder / "schedule.csv").exists():
        return IndependentVerdict(False, [f"no schedule.csv (plan status {plan.get('status')!r})"])
    rows = read_rows(folder / "schedule.csv")
    if robot.shape_model != "kinematic":
        return IndependentVerdict(False, [f"robot [statics] model {robot.shape_model!r}: the independent check "
                                          "knows the kinematic model only"])
    if rows.problems:
        return IndependentVerdict(False, rows.problems[:MAX_LISTED + 1])
    t, counts, problems = from_start(plan, rows.t_s, rows.counts)
    problems += units_problems(plan)
    try:
        scene = load_planned_scene(plan)
    except SceneRecordMismatch as exc:
        return IndependentVerdict(False, [*problems, *exc.problems])
    rule, found = read_rule(plan, scene)
    pairs, first_row, more = read_allowed(plan, robot, scene, len(rows.t_s))
    problems += found + more
    jumps = row_problems(robot, t, counts)
    problems += jumps
    if outside_count_range(robot, counts):
        # a wild count (2^40, say) is no shape at all: integrating it would take hours
        return IndependentVerdict(False, problems)
    step = step_fraction * min(s.radius for s in robot.sections)
    try:
        tf, Q, ends, motion = (t, shapes_from_counts(robot, counts), None, np.nan) if jumps else \
            dense(robot, t, counts, step)
    except TooManyConfigurations as exc:
        return IndependentVerdict(False, [*problems, f"unverifiable: {exc}"])
    problems += shape_problems(robot, tf, Q, LENGTH_TOL_M, BEND_TOL_RAD)
    length_m, bend_rad = margins(robot, Q[tf > tf[0]] if len(tf) > 1 else Q)
    entries = scene_entries(scene)
    required = np.array([rule.required(e.object_id) if rule else 0.0 for e in entries])
    index = {e.object_id: [i for i, x in enumerate(entries) if x.object_id == e.object_id] for e in entries}
    excused = Excused(frozenset((c, i) for c, o in pairs for i in index.get(o, [])),
                      int(np.searchsorted(tf, rows.t_s[first_row])) if pairs else 0)
    extra, uncertain = sigma_requirement(robot, Q, rule, entries)
    res = clearances(*_world_capsules(robot, Q, ends, scene), entries, required, excused, CLEARANCE_TOL_M,
                     extra, uncertain)
    problems += _clearance_problems(res, tf)
    overall = res.overall()
    problems += _agreement(plan, overall.distance * 1e3)
    problems += _tip_agreement(plan, robot, scene, rows.t_s, rows.counts)
    figures = {
        "rows": len(t), "checked_configurations": len(tf),
        "max_step_mm": round(motion * 1e3, 3) if np.isfinite(motion) else None,
        "min_clearance_mm": round(overall.distance * 1e3, 3),
        "closest": None if overall.object_id is None else
        f"capsule {overall.capsule} to {overall.object_id} at t = {tf[overall.config]:.3f} s",
        "min_clearance_mm_by_kind": {k: round(v.distance * 1e3, 3) for k, v in sorted(res.by_kind.items())},
        "min_length_margin_mm": round(length_m * 1e3, 4) + 0.0,
        "min_bend_margin_deg": round(float(np.rad2deg(bend_rad)), 4) + 0.0,
        "fcl_pairs": res.pairs_evaluated, "runtime_s": round(time.perf_counter() - start, 2),
    }
    return IndependentVerdict(not problems, problems, figures)
