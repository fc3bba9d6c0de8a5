"""The format-2 schedule.h of a plan folder (the contract of /work/briefs/header_v2.md, written
by planner.core.schedule.c_header_text) with the tension bands the supervisor checks: per-row
bands around a statics plan's predicted tensions, else the fixed band [slack threshold,
the robot's tension_max_n]. Tensions in N, counts relative to the zero reference.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from planner.core.schedule import HeaderV2, Schedule, c_header_text
from planner.simulate import assumed
from tendril_model import Actuation, RobotDescription


def scene_sha256(plan: dict) -> str:
    """SHA-256 over the scene's (source, sha256) list, one ``source sha256`` line each."""
    sc = plan["scene"]
    return hashlib.sha256(f"{sc['source']} {sc['sha256']}\n".encode()).hexdigest()


def bands(robot: RobotDescription, statics_tension_n: np.ndarray | None) -> dict:
    """HeaderV2's band fields (N, motor order)."""
    top = float(robot.statics.tension_max_n)
    fixed = {"tension_min_n": (assumed.SLACK_THRESHOLD_N,) * 9, "tension_max_n": (top,) * 9}
    if statics_tension_n is None:
        return fixed
    T = np.asarray(statics_tension_n, dtype=float)
    w = np.maximum(assumed.BAND_ABS_N, assumed.BAND_REL * T)
    return {**fixed, "row_tension_min_n": np.clip(T - w, 0.0, top), "row_tension_max_n": np.clip(T + w, 0.0, top)}


def header_text(folder: Path, plan: dict, sched: Schedule, robot: RobotDescription, act: Actuation,
                statics_tension_n: np.ndarray | None) -> str:
    """schedule.h (format 2, name prefix tendril_schedule) for the plan in ``folder``."""
    plan_sha = hashlib.sha256((folder / "plan.json").read_bytes()).hexdigest()   # the bytes verify read
    csv_sha = hashlib.sha256((folder / "schedule.csv").read_bytes()).hexdigest()
    lo, hi = act.position_limits()
    rule = plan.get("clearance_rule") or {}
    v2 = HeaderV2(
        plan_sha256=plan_sha, schedule_sha256=csv_sha, robot_sha256=robot.sha256(), scene_sha256=scene_sha256(plan),
        checked_against_planned_scene=True,
        files=(("plan.json", plan_sha), ("schedule.csv", csv_sha), ("robot", robot.sha256()),
               (f"scene {plan['scene']['source']}", plan["scene"]["sha256"])),
        clearance_rule=(f"every capsule at least {1e3 * float(rule.get('d_safe_m', 0.0)):g} mm from every object, "
                        f"{1e3 * float(rule.get('d_safe_attachable_m', 0.0)):g} mm from attachable bars "
                        f"({', '.join(rule.get('attachable_ids', [])) or 'none'})"),
        count_min=tuple(int(x) for x in lo), count_max=tuple(int(x) for x in hi),
        **bands(robot, statics_tension_n))
    return c_header_text(sched, robot, "tendril_schedule", v2)


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())

