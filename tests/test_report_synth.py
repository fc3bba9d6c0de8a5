"""Synthetic but realistic plans for the report / plot tests, made with the real robot model.

The other ``test_report_*`` modules get this file through the ``report_synth`` fixture of
conftest.py, which loads it by path, so they do
not depend on how pytest puts the tests folder on ``sys.path``.
"""

from __future__ import annotations

import importlib.util
import sys
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from scenes.geometry import quat_to_matrix as quat_xyzw_to_matrix

ROBOT_RADIUS_M = 0.012
BASE_POSITION_M = [0.40, -0.25, 0.10]
# base z axis = world +y (rotation of -90 deg about world x): the robot grows sideways into the rack.
BASE_QUAT_XYZW = [-float(np.sin(np.pi / 4)), 0.0, 0.0, float(np.cos(np.pi / 4))]


def load_synth() -> ModuleType:
    """This module, imported by path under a private name (for the sibling test modules)."""
    name = "_tendril_report_synth"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__))
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


@cache
def _model():  # noqa: ANN202 - TendrilModel
    from tendril_model import TendrilModel, load_default_robot

    return TendrilModel(load_default_robot())


def scene_meshes_world() -> list[tuple[str, str, trimesh.Trimesh]]:
    """A small rack-like scene (world frame, m): a back panel, a side box, a handrail cylinder."""
    R = quat_xyzw_to_matrix(BASE_QUAT_XYZW)
    base = np.asarray(BASE_POSITION_M)

    def at_base(local: list[float]) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = base + R @ np.asarray(local)
        return T

    panel = trimesh.creation.box(extents=[0.9, 0.9, 0.03], transform=at_base([0.0, 0.0, 1.55]))
    side = trimesh.creation.box(extents=[0.12, 0.4, 0.4], transform=at_base([0.40, 0.0, 1.05]))
    ends = [base + R @ np.array([-0.3, 0.28, 1.2]), base + R @ np.array([0.3, 0.28, 1.2])]
    rail = trimesh.creation.cylinder(radius=0.012, segment=ends, sections=24)
    return [("panel", "box", panel), ("side-box", "box", side), ("handrail-1", "cylinder", rail)]


def features_world() -> list[dict]:
    """The attachable handrail of :func:`scene_meshes_world` as a feature dict (world, m)."""
    R = quat_xyzw_to_matrix(BASE_QUAT_XYZW)
    base = np.asarray(BASE_POSITION_M)
    return [{"id": "handrail-1", "p0": (base + R @ np.array([-0.3, 0.28, 1.2])).tolist(),
             "p1": (base + R @ np.array([0.3, 0.28, 1.2])).tolist(), "diameter_m": 0.024}]


def make_plan(K: int = 240, duration_s: float = 60.0, task: str = "circumnutate", method: str = "optimal",
              attach: bool = False) -> dict:
    """A plan dict as ``plan.json`` holds it: a circumnutation (bend vector rotating in the middle
    and tip sections while they extend), evaluated with the real kinematics model."""
    m = _model()
    t = np.linspace(0.0, duration_s, K)
    u = t / duration_s
    phase = 2 * np.pi * 2.5 * u
    Q = np.zeros((K, 9))
    Q[:, 0], Q[:, 1], Q[:, 2] = 0.616, 0.08, 0.0
    Q[:, 3] = 0.29 + (0.45 - 0.29) * u
    Q[:, 4], Q[:, 5] = 0.35 * u * np.cos(phase), 0.35 * u * np.sin(phase)
    Q[:, 6] = 0.098 + (0.19 - 0.098) * u
    Q[:, 7], Q[:, 8] = 0.9 * u * np.cos(phase + 0.4), 0.9 * u * np.sin(phase + 0.4)
    P, = m.evaluate(m.backbone, Q)                      # (K, 3, 15) base frame, m
    p_tip, _R_tip = m.evaluate(m.tip_pose, Q)
    L, = m.evaluate(m.tendon_lengths, Q)                # (K, 9) m
    bb_base = np.concatenate([np.zeros((K, 1, 3)), P.transpose(0, 2, 1)], axis=1)
    R = quat_xyzw_to_matrix(BASE_QUAT_XYZW)
    base = np.asarray(BASE_POSITION_M)
    bb = bb_base @ R.T + base
    tip = p_tip @ R.T + base
    meshes = scene_meshes_world()
    # unsigned distance to a dense, deterministic sampling of the scene surface (no rtree needed)
    surface = np.concatenate([trimesh.remesh.subdivide_to_size(mm.vertices, mm.faces, max_edge=0.01)[0]
                              for *_, mm in meshes])
    dist, _ = cKDTree(surface).query(bb.reshape(-1, 3))
    clearance = dist.reshape(K, -1).min(axis=1) - ROBOT_RADIUS_M
    section_q = Q.reshape(K, 3, 3).copy()
    section_q[:, :, 0] *= 1e3
    ref = tip + 0.004 * np.stack([np.cos(3 * phase), np.sin(3 * phase), np.zeros(K)], axis=1)
    steps = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    plan = {
        "format": "tendril-plan/1", "method": method, "task": task, "status": "ok", "message": "",
        "t_s": t.tolist(), "tip_m": tip.tolist(), "tendon_length_mm": (L * 1e3).tolist(),
        "section_q": section_q.tolist(), "backbone_m": bb.tolist(), "clearance_m": clearance.tolist(),
        "reference_tip_m": ref.tolist(),
        "base_pose": {"position_m": BASE_POSITION_M, "quaternion_xyzw": BASE_QUAT_XYZW},
        "entry_direction": R[:, 2].tolist(),
        "scene": {"source": "synthetic", "sha256": "0" * 64, "units": "m"},
        "options": {"d_safe_m": 0.01},
        "metrics": {"solve_time_s": 1.234, "min_clearance_m": float(clearance.min()),
                    "collision_free": bool(clearance.min() > 0), "tip_path_length_m": float(steps.sum()),
                    "mean_squared_jerk": 0.0123, "max_strain_rate_per_s": 0.0456, "attached": False,
                    "time_to_contact_s": None, "explored_area_m2": 0.0321},
        "attachment": None, "contact_events": [],
    }
    if attach:
        k = int(0.7 * K)
        plan["metrics"].update(attached=True, time_to_contact_s=float(t[k]))
        plan["attachment"] = {"feature": "handrail-1", "point_m": tip[k].tolist(), "prickle": "tip-prickle-2",
                              "engage_knot": k}
        plan["contact_events"] = [{"t_s": float(t[k]), "feature": "handrail-1", "prickle": "tip-prickle-2",
                                   "distance_m": 0.0004}]
    return plan


def make_failed_plan() -> dict:
    """A failed plan: no trajectory, metrics null."""
    return {
        "format": "tendril-plan/1", "method": "optimal", "task": "attach", "status": "failed",
        "message": "solver did not converge (restoration failed)", "t_s": [], "tip_m": [],
        "tendon_length_mm": [], "section_q": [], "backbone_m": [], "clearance_m": [], "reference_tip_m": None,
        "base_pose": {"position_m": BASE_POSITION_M, "quaternion_xyzw": BASE_QUAT_XYZW},
        "entry_direction": quat_xyzw_to_matrix(BASE_QUAT_XYZW)[:, 2].tolist(),
        "metrics": {"solve_time_s": 3.5, "min_clearance_m": None, "collision_free": False,
                    "tip_path_length_m": None, "mean_squared_jerk": None, "max_strain_rate_per_s": None,
                    "attached": False, "time_to_contact_s": None, "explored_area_m2": None},
        "attachment": None, "contact_events": [],
    }


def test_synthetic_plan_is_consistent() -> None:
    plan = make_plan(K=20)
    bb = np.asarray(plan["backbone_m"])
    assert bb.shape == (20, 16, 3)
    np.testing.assert_allclose(bb[:, -1], np.asarray(plan["tip_m"]), atol=1e-9)
    np.testing.assert_allclose(bb[:, 0], np.tile(BASE_POSITION_M, (20, 1)), atol=1e-12)
    assert np.asarray(plan["tendon_length_mm"]).shape == (20, 9)
