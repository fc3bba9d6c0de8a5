"""Analytic signed distances / witnesses: capsule vs box, cylinder, sphere, capsule."""

import numpy as np
import pytest

from scenes import CollisionWorld, Pose, Scene, SceneObject

R_CAP = 0.01
S2 = np.sqrt(0.5)


def _world(obj):
    return CollisionWorld(Scene(objects=[obj]))


def _one(world, a, b, r=R_CAP):
    cb = world.query(np.array([[a]], float), np.array([[b]], float), np.array([r]), margin=1.0)
    assert len(cb) == 1
    return cb.distance[0], cb.witness_robot[0], cb.witness_scene[0], cb.normal[0]


def _check(res, d, wr, ws, n, tol=1e-6):
    dd, wr_, ws_, n_ = res
    assert dd == pytest.approx(d, abs=tol)
    np.testing.assert_allclose(wr_, wr, atol=tol)
    np.testing.assert_allclose(ws_, ws, atol=tol)
    np.testing.assert_allclose(n_, n, atol=tol)
    np.testing.assert_allclose(wr_ - ws_, dd * n_, atol=1e-9)


# a pose that maps local -> world: rotate 90 deg about y (local z -> world x), shift
ROT_Y = np.array([0.0, S2, 0.0, S2])
SHIFT = np.array([0.3, -0.2, 0.5])


def _tf(p):
    """Local point -> world point for Pose(SHIFT, ROT_Y)."""
    return Pose(SHIFT, ROT_Y).rotation @ np.asarray(p, float) + SHIFT


def _tv(v):
    return Pose(SHIFT, ROT_Y).rotation @ np.asarray(v, float)


def test_capsule_box_separated_corner():
    w = _world(SceneObject("b", "locker", "box", Pose(SHIFT, ROT_Y), size=[0.2, 0.4, 0.6]))
    q = np.array([0.2, 0.0, 0.35])
    c = np.array([0.1, 0.0, 0.3])
    n = (q - c) / np.linalg.norm(q - c)
    d = np.linalg.norm(q - c) - R_CAP
    res = _one(w, _tf(q), _tf([0.3, 0.0, 0.45]))
    _check(res, d, _tf(q - R_CAP * n), _tf(c), _tv(n))


def test_capsule_box_shallow_penetration():
    w = _world(SceneObject("b", "locker", "box", Pose(SHIFT, ROT_Y), size=[0.2, 0.4, 0.6]))
    res = _one(w, _tf([0.0, 0.0, 0.305]), _tf([0.0, 0.0, 0.5]))
    _check(res, -0.005, _tf([0, 0, 0.295]), _tf([0, 0, 0.3]), _tv([0, 0, 1]))


def test_capsule_box_deep_penetration_axis_inside():
    w = _world(SceneObject("b", "locker", "box", Pose(SHIFT, ROT_Y), size=[0.2, 0.4, 0.6]))
    res = _one(w, _tf([0.02, 0.0, 0.2]), _tf([0.08, 0.0, 0.2]))
    _check(res, -0.09, _tf([0.01, 0, 0.2]), _tf([0.1, 0, 0.2]), _tv([1, 0, 0]))


def test_capsule_cylinder_separated_and_penetrating():
    w = _world(SceneObject("c", "pipe", "cylinder", Pose(SHIFT, ROT_Y), radius=0.05, length=0.4))
    res = _one(w, _tf([0.1, 0, 0]), _tf([0.2, 0, 0.0]))
    _check(res, 0.04, _tf([0.09, 0, 0]), _tf([0.05, 0, 0]), _tv([1, 0, 0]))
    res = _one(w, _tf([0.04, 0, 0.1]), _tf([0.2, 0, 0.1]))
    _check(res, -0.02, _tf([0.03, 0, 0.1]), _tf([0.05, 0, 0.1]), _tv([1, 0, 0]))
    # end cap: axis along the cylinder axis, beyond the cap
    res = _one(w, _tf([0.0, 0.01, 0.25]), _tf([0.0, 0.01, 0.4]))
    _check(res, 0.04, _tf([0, 0.01, 0.24]), _tf([0, 0.01, 0.2]), _tv([0, 0, 1]))


def test_capsule_sphere():
    w = _world(SceneObject("s", "ball", "sphere", Pose([0.1, 0.2, 0.3]), radius=0.1))
    o = np.array([0.1, 0.2, 0.3])
    res = _one(w, o + [0.2, 0, -0.1], o + [0.2, 0, 0.1])
    _check(res, 0.09, o + [0.19, 0, 0], o + [0.1, 0, 0], [1, 0, 0])
    res = _one(w, o + [0.105, 0, -0.1], o + [0.105, 0, 0.1])
    _check(res, -0.005, o + [0.095, 0, 0], o + [0.1, 0, 0], [1, 0, 0])


def test_capsule_capsule():
    w = _world(SceneObject("k", "cable", "capsule", Pose(SHIFT, ROT_Y), radius=0.02, length=0.2))
    # obstacle axis is world x through SHIFT
    res = _one(w, SHIFT + [0, -0.1, 0.05], SHIFT + [0, 0.1, 0.05])
    _check(res, 0.02, SHIFT + [0, 0, 0.04], SHIFT + [0, 0, 0.02], [0, 0, 1])
    res = _one(w, SHIFT + [0, -0.1, 0.025], SHIFT + [0, 0.1, 0.025])
    _check(res, -0.005, SHIFT + [0, 0, 0.015], SHIFT + [0, 0, 0.02], [0, 0, 1])


def test_margin_filter_exclude_and_ordering():
    objs = [
        SceneObject("b", "locker", "box", Pose([0, 0, 0]), size=[0.2, 0.2, 0.2]),
        SceneObject("s", "ball", "sphere", Pose([0.5, 0, 0]), radius=0.05),
    ]
    w = CollisionWorld(Scene(objects=objs))
    a = np.array([[[0.25, 0, -0.1], [0.25, 0, 0.0]], [[5, 5, 5], [5, 5, 6]]])
    b = np.array([[[0.25, 0, 0.0], [0.25, 0, 0.1]], [[5, 5, 5.5], [5, 5, 6.5]]])
    cb = w.query(a, b, np.array([0.01, 0.01]), margin=0.5)
    keys = list(zip(cb.knot, cb.capsule, cb.object_index, strict=True))
    assert keys == sorted(keys) and len(keys) == 4
    assert set(cb.knot) == {0}
    cb2 = w.query(a, b, np.array([0.01, 0.01]), margin=0.5, exclude=[(0, "s")])
    assert len(cb2) == 3 and not any((c == 0 and o == 1) for c, o in zip(cb2.capsule, cb2.object_index, strict=True))
    md = w.min_distance(a, b, 0.01)
    assert md[0] == pytest.approx(0.14, abs=1e-9) and md[1] > 5
    md_c = w.min_distance(a, b, 0.01, cutoff=1.0)
    assert md_c[1] == 1.0
    np.testing.assert_array_equal(w.in_collision(a, b, 0.01, margin=0.15), [True, False])
    np.testing.assert_array_equal(w.in_collision(a, b, 0.01, margin=0.1), [False, False])
