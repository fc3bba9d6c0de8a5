"""python-fcl 0.7 quirks (collision.md §2): each test shows the raw bug and that the wrapper
corrects it, so it fails if the workaround is removed."""

import fcl
import numpy as np
import pytest
import trimesh
from scipy.optimize import minimize_scalar

from scenes import CollisionWorld, Pose, Scene, SceneObject
from scenes import fcl_adapter as A
from scenes.geometry import quat_to_matrix
from scenes.kernels import box_sdf_local

BOX = trimesh.creation.box(extents=[0.2, 0.2, 0.2])  # surface z = +-0.1


def _bvh_obj():
    return fcl.CollisionObject(A.mesh_to_bvh(BOX), fcl.Transform())


def _on_capsule(p, p0, p1, r, tol=1e-6):
    return abs(A._dist_to_segment(p, p0, p1) - r) < tol


def test_raw_bvh_witnesses_are_swapped_and_wrapper_fixes():
    p0, p1, r = np.array([0, 0, 0.178]), np.array([0, 0, 0.222]), 0.006
    o, _ = A.robot_object(p0, p1, r)
    d, pa, pb = A.raw_distance(o, _bvh_obj())
    assert d == pytest.approx(0.072, abs=1e-5)
    assert abs(pa[2] - 0.1) < 1e-6 and not _on_capsule(pa, p0, p1, r)  # bug: [mesh point, shape point]
    dw, wr, ws, n = A.capsule_vs_fcl(p0, p1, r, _bvh_obj(), surface=True)
    assert _on_capsule(wr, p0, p1, r) and abs(ws[2] - 0.1) < 1e-6
    np.testing.assert_allclose(n, [0, 0, 1], atol=1e-3)
    # the named fix alone
    rr, ss = A.fix_witness_order(pa, pb, p0, p1, r)
    assert _on_capsule(rr, p0, p1, r)


def test_raw_sphere_witness_local_frame_and_wrapper_fixes():
    c = np.array([0.3, 0.3, 0.3])
    o = fcl.CollisionObject(fcl.Sphere(0.01), fcl.Transform(np.eye(3), c))
    d, pa, pb = A.raw_distance(o, _bvh_obj())
    pts = [pa, pb]
    assert any(abs(np.linalg.norm(p) - 0.01) < 1e-6 for p in pts)  # bug: sphere point in local frame
    assert not any(abs(np.linalg.norm(p - c) - 0.01) < 1e-6 for p in pts)
    # a degenerate robot capsule is queried as a sphere
    dw, wr, ws, n = A.capsule_vs_fcl(c, c.copy(), 0.01, _bvh_obj(), surface=True)
    assert abs(np.linalg.norm(wr - c) - 0.01) < 1e-6
    np.testing.assert_allclose(ws, [0.1, 0.1, 0.1], atol=1e-6)
    assert dw == pytest.approx(np.linalg.norm(c - 0.1) - 0.01, abs=1e-6)


def test_raw_bvh_penetration_minus_one_and_wrapper_fixes():
    # capsule axis outside the surface, capsule 4 mm into the top face
    p0, p1, r = np.array([0, 0, 0.104]), np.array([0, 0, 0.150]), 0.008
    o, _ = A.robot_object(p0, p1, r)
    d, _, _ = A.raw_distance(o, _bvh_obj())
    assert d == -1.0  # bug
    assert A.is_bogus_mesh_penetration(d, p0, p1)
    dw, wr, ws, n = A.capsule_vs_fcl(p0, p1, r, _bvh_obj(), surface=True)
    assert dw == pytest.approx(-0.004, abs=1e-6)
    np.testing.assert_allclose(n, [0, 0, 1], atol=1e-5)
    np.testing.assert_allclose(ws, [0, 0, 0.1], atol=1e-5)
    np.testing.assert_allclose(wr, [0, 0, 0.096], atol=1e-5)
    # through the CollisionWorld with a non-solid (surface) mesh object
    w = CollisionWorld(Scene(objects=[SceneObject("m", "mesh", "mesh", mesh=BOX.copy(), solid=False)]))
    cb = w.query(np.array([[p0]]), np.array([[p1]]), np.array([r]), margin=0.1)
    assert cb.distance[0] == pytest.approx(-0.004, abs=1e-6) and not cb.deep[0]
    # axis through the surface: reported as deep collision (sanitiser), never clear
    cb = w.query(np.array([[[0, 0, 0.05]]]), np.array([[[0, 0, 0.15]]]), np.array([r]), margin=0.1)
    assert cb.distance[0] <= -r + 1e-12 and np.all(np.isfinite(cb.normal[0]))


def test_solid_mesh_uses_convex_and_is_exact():
    w = CollisionWorld(Scene(objects=[SceneObject("m", "mesh", "mesh", mesh=BOX.copy(), convex_pieces=[BOX.copy()])]))
    r = 0.006
    # separated, shallow penetration (axis outside): exact and never on the unsafe side
    for z in (0.2, 0.125):
        p0, p1 = np.array([0.01, 0.02, z - 0.022]), np.array([0.01, 0.02, z + 0.022])
        cb = w.query(np.array([[p0]]), np.array([[p1]]), np.array([r]), margin=0.5)
        ref = (z - 0.022) - 0.1 - r
        assert cb.distance[0] == pytest.approx(ref, abs=2e-6)
        assert cb.distance[0] <= ref + 1e-9
        np.testing.assert_allclose(cb.normal[0], [0, 0, 1], atol=1e-3)
    # deep (axis inside, EPA): right to ~1e-6 and flagged deep
    p0, p1 = np.array([0.01, 0.02, 0.098]), np.array([0.01, 0.02, 0.142])
    cb = w.query(np.array([[p0]]), np.array([[p1]]), np.array([r]), margin=0.5)
    assert cb.distance[0] == pytest.approx(-0.008, abs=1e-6) and cb.deep[0]


def _exact_box_ref(p0, p1, r, h):
    f = lambda t: box_sdf_local((p0 + t * (p1 - p0))[None], h[None])[0]  # noqa: E731
    res = minimize_scalar(f, bounds=(0, 1), method="bounded", options={"xatol": 1e-12})
    return min(res.fun, f(0.0), f(1.0)) - r


def test_fcl_box_overestimates_and_wrapper_is_exact():
    h = np.array([0.1, 0.15, 0.2])
    box = fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform())
    w = CollisionWorld(Scene(objects=[SceneObject("b", "locker", "box", Pose(), size=2 * h)]))
    rng = np.random.default_rng(0)
    worst_fcl = 0.0
    for _ in range(300):
        R = quat_to_matrix(rng.normal(size=4))
        c = rng.normal(size=3)
        c = c / np.linalg.norm(c) * rng.uniform(0.25, 0.35)
        p0, p1 = c - 0.022 * R[:, 2], c + 0.022 * R[:, 2]
        o, _ = A.robot_object(p0, p1, 0.006)
        d_fcl, _, _ = A.raw_distance(o, box)
        ref = _exact_box_ref(p0, p1, 0.006, h)
        worst_fcl = max(worst_fcl, d_fcl - ref)
        cb = w.query(np.array([[p0]]), np.array([[p1]]), np.array([0.006]), margin=1.0)
        assert cb.distance[0] == pytest.approx(ref, abs=1e-9)
    assert worst_fcl > 1e-5  # python-fcl's GJK over-estimate exists (unsafe side) ...


def test_sanitiser():
    d, n, deep = A.sanitize(float("nan"), np.array([np.nan] * 3), np.zeros(3), np.array([0, 0, 1.0]), 0.01)
    assert deep and d == -0.01
    np.testing.assert_allclose(n, [0, 0, 1])
    d, n, deep = A.sanitize(-0.05, np.zeros(3), np.zeros(3), np.zeros(3), 0.01, fallback=np.array([1.0, 0, 0]))
    assert deep and d == -0.05
    np.testing.assert_allclose(n, [1, 0, 0])
