"""What plan.json says the check must hold the schedule to, read and judged on its own:
the clearance rule, the allowed contacts, the start state and the scene's units.

Distances in m; counts in encoder counts; capsule indices in the order of
planner.independent.frames.capsule_chain (section-major, proximal to distal).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.independent.robot_file import RobotSpec
from scenes.model import Scene


@dataclass(frozen=True)
class Rule:
    """Required clearance (m): ``attachable_m`` to the ``attachable_ids``, ``default_m`` to the rest."""

    default_m: float
    attachable_m: float
    attachable_ids: frozenset[str]
    uncertainty_k: float = 0.0          # objects not attachable: also k x sigma at the capsule
    tip_sigma_m: float = 0.0            # the prediction error at the tip (m)

    def required(self, object_id: str) -> float:
        return self.attachable_m if object_id in self.attachable_ids else self.default_m


def _nonneg(doc: dict, key: str) -> tuple[float, list[str]]:
    v = doc.get(key, 0.0)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
        return 0.0, [f"plan.json clearance_rule.{key}: {v!r}, expected a finite number >= 0"]
    return float(v), []


def read_sigma(doc: dict, robot_doc: dict | None) -> tuple[float, float, list[str]]:
    """(k, tip sigma m) of the record's k-sigma part, and why it cannot be the robot's: the
    recorded prediction error must be the largest axis of the robot file's
    ``[calibration] robot_model_prediction_rms_mm`` (its own kinematics' error) when it has
    one, else of ``prediction_rms_mm`` (0 without either), spread by arc length from the base."""
    k, p1 = _nonneg(doc, "uncertainty_k")
    rms, p2 = _nonneg(doc, "prediction_rms_mm")
    problems = p1 + p2
    spread = doc.get("sigma_along_backbone", "arc-length-from-base")
    if spread != "arc-length-from-base":
        problems.append(f"plan.json clearance_rule.sigma_along_backbone: {spread!r}, expected "
                        "\"arc-length-from-base\"")
    cal = (robot_doc or {}).get("calibration") or {}
    key = "robot_model_prediction_rms_mm" if isinstance(cal, dict) and "robot_model_prediction_rms_mm" in cal \
        else "prediction_rms_mm"
    own = cal.get(key) if isinstance(cal, dict) else None
    try:
        mine = max(float(v) for v in own) if own is not None else 0.0
    except (TypeError, ValueError):
        mine = math.nan
    if not abs(mine - rms) <= 1e-6:
        problems.append(f"plan.json clearance_rule.prediction_rms_mm: {rms:g} mm, but the robot file's largest "
                        f"{key} is {mine:g} mm")
    return k, rms * 1e-3, problems


def attachable_ids(plan: dict, scene: Scene) -> set[str]:
    """The scene's attachable objects and those marked with --attachable at planning time."""
    marked = plan.get("scene", {}).get("attachable_from_command_line") or []
    ids = {o.id for o in scene.objects}
    return {o.id for o in scene.objects if o.attachable} | {str(i) for i in marked if str(i) in ids}


def read_rule(plan: dict, scene: Scene) -> tuple[Rule | None, list[str]]:
    """plan.json's clearance_rule and why it cannot be the rule of a safe plan: missing, a
    safety distance that is not a positive finite number (zero makes it penetration-only),
    a negative or non-finite attachable distance, or ids that are not attachable objects."""
    doc = plan.get("clearance_rule")
    if not isinstance(doc, dict):
        return None, ["plan.json clearance_rule: missing (the independent check needs the rule the plan claims)"]
    problems = []
    d, da = doc.get("d_safe_m"), doc.get("d_safe_attachable_m")
    ok_num = [isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (d, da)]
    if not ok_num[0] or not d > 0.0:
        problems.append(f"plan.json clearance_rule.d_safe_m: {d!r}, expected a positive distance (m)")
    if not ok_num[1] or not da >= 0.0:
        problems.append(f"plan.json clearance_rule.d_safe_attachable_m: {da!r}, expected a distance >= 0 (m)")
    ids = {str(i) for i in doc.get("attachable_ids", []) or []}
    extra = sorted(ids - attachable_ids(plan, scene))
    if extra:
        problems.append(f"plan.json clearance_rule.attachable_ids: {', '.join(extra)} not attachable in the scene")
    k, sigma, more = read_sigma(doc, plan.get("robot"))
    problems += more
    if problems:
        return None, problems
    return Rule(float(d), float(da), frozenset(ids), k, sigma), []


def prickle_capsules(robot: RobotSpec) -> set[int]:
    """Capsules that carry prickle hooks: those whose arc piece holds the hook-carrying spacer
    (ring: the ring's spacer; opposed: the tip's ``opposed_tip_spacer`` and the middle's last
    spacer), and across a section end the neighbouring section's end capsule."""
    pk, secs = robot.prickles, robot.sections
    names = [s.name for s in secs]
    if pk.get("design", "ring") == "ring":
        j = names.index(pk.get("section", "tip"))
        spots = [(j, (int(pk.get("spacer", -1)) % secs[j].spacers) / (secs[j].spacers - 1))]
    else:
        spots = [(2, int(pk.get("opposed_tip_spacer", 1)) / (secs[2].spacers - 1)), (1, 1.0)]
    first = np.cumsum([0] + [s.capsules for s in secs])
    out: set[int] = set()
    for j, frac in spots:
        n = secs[j].capsules
        out |= {int(first[j] + i) for i in range(n) if i / n - 1e-12 <= frac <= (i + 1) / n + 1e-12}
        if frac >= 1.0 and j < 2:
            out.add(int(first[j + 1]))
        if frac <= 0.0 and j > 0:
            out.add(int(first[j] - 1))
    return out


def read_allowed(plan: dict, robot: RobotSpec, scene: Scene, rows: int) -> tuple[list[tuple[int, str]], int,
                                                                                   list[str]]:
    """plan.json's allowed_contacts (pairs, start row) and why they are wider than the robot
    allows: a pair must be a prickle-carrying capsule and an attachable object."""
    ac = plan.get("allowed_contacts") or {}
    try:
        pairs = [(int(c), str(o)) for c, o in ac.get("pairs", [])]
        start = int(ac.get("start_knot", 0))
    except (TypeError, ValueError):
        return [], 0, ["plan.json allowed_contacts: expected pairs [capsule, object id] and a start_knot"]
    hooks, feats = prickle_capsules(robot), attachable_ids(plan, scene)
    problems = [f"plan.json allowed_contacts: capsule {c} with {o} is not a prickle capsule {sorted(hooks)} on an "
                f"attachable object" for c, o in pairs if c not in hooks or o not in feats]
    if pairs and not 0 <= start < rows:
        problems.append(f"plan.json allowed_contacts.start_knot {start}: expected a row index below {rows}")
    return pairs, start, problems


def from_start(plan: dict, t: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The rows from the robot's start: row 0 must be the home counts (all zero) at t = 0; a
    plan.json ``start_state`` (``counts``, ``t_s``, default 0) replaces home, and when it lies
    before row 0 it is put in front of the rows, so the first move is checked like any other."""
    st = plan.get("start_state") or {}
    try:
        home = np.asarray(st.get("counts", [0] * counts.shape[1]), float)
        t0 = float(st.get("t_s", 0.0))
    except (TypeError, ValueError):
        return t, counts, ["plan.json start_state: expected counts (9 whole numbers) and t_s (s)"]
    what = "plan.json start_state" if st else "the home counts (all zero)"
    if home.shape != counts[0].shape or not np.all(np.isfinite(home)) or not np.isfinite(t0):
        return t, counts, [f"{what}: expected {counts.shape[1]} finite counts and a finite t_s"]
    if st and t0 < t[0]:
        return np.concatenate([[t0], t]), np.vstack([home, counts]), []
    if not np.array_equal(counts[0], home) or not t[0] == t0:
        row0 = [int(c) for c in counts[0]]
        return t, counts, [f"start: the schedule starts at t = {t[0]:g} s at counts {row0}, not at {what} at "
                           f"t = {t0:g} s"]
    return t, counts, []


def units_problems(plan: dict) -> list[str]:
    """The record's units must be ones the scene file can take: a builtin, URDF or YAML scene
    is in metres whatever is asked; a TOML scene states its own units; a bare mesh takes m or mm."""
    rec = plan.get("scene", {})
    src, units = str(rec.get("source", "")), rec.get("units", "m")
    if units not in ("m", "mm"):
        return [f"plan.json scene.units: {units!r}, expected \"m\" or \"mm\""]
    suffix = Path(src).suffix.lower()
    if units == "m":
        return []
    if src.startswith("builtin:") or suffix in (".urdf", ".yaml", ".yml"):
        return [f"plan.json scene.units: {units!r} cannot apply to {src} (it is in metres)"]
    if suffix == ".toml":
        try:
            own = tomllib.loads(Path(src).read_text()).get("units")
        except (OSError, tomllib.TOMLDecodeError):
            own = None
        if own != units:
            return [f"plan.json scene.units: {units!r}, but {src} says units = {own!r}"]
    return []
