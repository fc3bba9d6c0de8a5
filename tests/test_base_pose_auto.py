"""``--base-pose auto`` (scenes/placement.py) on the shipped MotionBenchMaker scenes, the
base-pose warnings and advice, and the summary of a plan that never meets the scene.
Metres; the independent check of "outside every object" is written here: the analytic signed
distance of points on the robot's axis to boxes, cylinders and spheres, and for meshes the
distance to points sampled densely on their surface (not the planner's collision world)."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from planner.cli.main import main
from planner.methods import plan
from planner.options import load_plan_scene, plan_request
from scenes import load_scene
from scenes.placement import auto_base_pose, directions
from tendril_model import load_robot

DATA = Path(__file__).resolve().parent / "data"
MBM = DATA / "shared" / "external" / "motion_bench_maker"
BOX = MBM / "box" / "scene_box.yaml"
RAIL = DATA / "scenes" / "table_bars_rail.toml"
ROBOT = load_robot(None)
REACH = sum(s.length_min_m for s in ROBOT.sections)
RADIUS = max(s.outer_radius_m for s in ROBOT.sections)


def _signed_distance(o, pts):
    """Signed distance (m, negative inside) of points to a primitive, or for a mesh the
    distance to 2 mm-spaced surface samples (an upper bound within about 1.5 mm)."""
    local = (pts - o.pose.position_m) @ o.pose.rotation
    if o.shape == "box":
        q = np.abs(local) - 0.5 * o.size
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    if o.shape == "sphere":
        return np.linalg.norm(local, axis=1) - o.radius
    if o.shape == "cylinder":
        q = np.column_stack([np.linalg.norm(local[:, :2], axis=1) - o.radius, np.abs(local[:, 2]) - 0.5 * o.length])
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    m = trimesh.Trimesh(np.asarray(o.mesh.vertices), np.asarray(o.mesh.faces))
    samples, _ = trimesh.sample.sample_surface(m, int(m.area / 2e-3**2) + 100, seed=0)
    return cKDTree(samples).query(pts)[0]


def _axis_clearance(scene, base, entry, length):
    """Smallest signed distance (m) from points on the robot's axis to the scene."""
    pts = base + np.linspace(0.0, length, 800)[:, None] * entry
    return min(float(_signed_distance(o, pts).min()) for o in scene.objects)


def test_directions_cover_the_sphere():
    d = directions(160)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    # every direction of a finer lattice has a candidate within 15 degrees
    fine = directions(4000)
    assert np.degrees(np.arccos(np.clip((fine @ d.T).max(axis=1), -1, 1))).max() < 15.0


@pytest.mark.parametrize("name", ["box/scene_box.yaml", "cage/scene_cage.yaml", "bookshelf/scene_tall.yaml"])
def test_auto_pose_is_outside_and_aims_at_the_centre(name):
    scene = load_scene(str(MBM / name))
    placed = auto_base_pose(scene, REACH, RADIUS)
    base, ez = placed.pose.position_m, placed.pose.rotation[:, 2]
    np.testing.assert_allclose(ez, placed.entry, atol=1e-9)  # the quaternion turns +z onto the entry axis
    lo, hi = scene.bounds()
    c = 0.5 * (lo + hi)
    along = float((c - base) @ ez)
    assert along > REACH and np.linalg.norm(c - base - along * ez) < 1e-9  # the axis runs through the centre
    assert _axis_clearance(scene, base, ez, REACH + 0.06) >= RADIUS + 0.02 - 1e-6  # 20 mm clear


def test_auto_pose_faces_the_bar_from_outside():
    scene = load_scene(str(RAIL))
    placed = auto_base_pose(scene, REACH, RADIUS)
    assert placed.toward == "feature rail"
    base, ez = placed.pose.position_m, placed.pose.rotation[:, 2]
    f = scene.attachable_features()[0]
    mid = 0.5 * (f.p0 + f.p1)
    assert abs(float(ez @ f.axis)) < 0.5  # across the bar
    depth = float((mid - base) @ ez)
    assert depth == pytest.approx(REACH + 0.14, abs=1e-9)
    assert np.linalg.norm(mid - base - depth * ez) == pytest.approx(0.05, abs=1e-9)
    assert _axis_clearance(scene, base, ez, REACH) > RADIUS + 0.02 - 2e-3  # less the sampling error
    for o in scene.objects:  # the base is outside every object's box (the meshes are slabs and posts)
        lo, hi = o.bounds()
        assert np.any((base < lo) | (base > hi))


def test_shipped_bar_scene_attaches_with_auto_pose(tmp_path):
    out = tmp_path / "rail"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["plan", "--scene", str(RAIL), "--task", "attach", "--base-pose", "auto", "--plots", "none",
                     "--quiet", "--out", str(out)])
    assert code == 0
    p = json.loads((out / "plan.json").read_text())
    assert p["status"] == "ok" and p["metrics"]["attached"] and p["attachment"]["feature"] == "rail"
    assert p["scene"]["base_pose_from"] == "auto"
    assert main(["verify", str(out)]) == 0


def test_auto_circumnutation_meets_the_scene(capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = plan(plan_request(scene=str(BOX), task="circumnutate", base_pose="auto"))
    assert res.ok
    assert res.metrics["min_clearance_m"] < 0.05  # the loop comes within 50 mm of the scene


def test_default_pose_warning_suggests_auto_and_far_plan_says_so(tmp_path, capsys):
    code = main(["plan", "--scene", str(BOX), "--task", "circumnutate", "--plots", "none", "--quiet",
                 "--out", str(tmp_path / "far")])
    cap = capsys.readouterr()
    assert "--base-pose auto places it" in cap.err
    p = json.loads((tmp_path / "far" / "plan.json").read_text())
    assert p["status"] == "ok" and code == 0 and p["metrics"]["min_clearance_m"] > 0.05
    assert "never came within 50 mm of any object" in cap.out.splitlines()[0]


def test_position_only_base_pose_keeps_the_scene_orientation():
    with pytest.warns(UserWarning, match="the scene's orientation is kept"):
        s = load_plan_scene("builtin:iss-rack", base_pose="0.1,-0.5,0.8")
    np.testing.assert_allclose(s.base_pose.position_m, [0.1, -0.5, 0.8])
    np.testing.assert_allclose(s.base_pose.quaternion_xyzw, load_scene("builtin:iss-rack").base_pose.quaternion_xyzw)


def test_non_unit_quaternion_is_said():
    with pytest.warns(UserWarning, match="normalised"):
        s = load_plan_scene("builtin:iss-rack", base_pose="0,0,0,0,0,0,2")
    np.testing.assert_allclose(s.base_pose.quaternion_xyzw, [0, 0, 0, 1])


def test_unreachable_advice_names_the_window():
    """The rack's base moved 2.5 m back along its entry axis (position only, so the orientation
    is kept): the refusal names the reach window and the fixes, not a flag the user gave."""
    from planner.core.plan_types import NoFeature

    with pytest.raises(NoFeature, match=r"must cross .* ahead along the entry axis.*--base-pose auto"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plan(plan_request(scene="builtin:iss-rack", task="attach", base_pose="0.245,-3.0,0.8"))
