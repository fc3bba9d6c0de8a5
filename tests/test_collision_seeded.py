"""min_distance over many knots (the seeded search, scenes/collision.py) gives exactly what
the growing search gives: the same distances, objects and capsules, ties included."""

from __future__ import annotations

import numpy as np
import pytest

import scenes.collision as collision
from bench.bench_collision import robot_chains
from scenes import CollisionWorld, build_iss_rack
from scenes.geometry import Pose
from scenes.model import Scene, SceneObject


def _both(world, a, b, r, monkeypatch):
    seeded = world.min_distance(a, b, r, return_argmin=True)
    with monkeypatch.context() as m:
        m.setattr(collision, "SEED_MIN_KNOTS", 10**9)   # the growing search everywhere
        grown = world.min_distance(a, b, r, return_argmin=True)
    return seeded, grown


def _assert_same(seeded, grown):
    for x, y in zip(seeded, grown, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("seed", [0, 3])
def test_rack_sweep_is_the_same(seed, monkeypatch):
    s = build_iss_rack(seed)
    w = CollisionWorld(s)
    a, b, r = robot_chains(s, k=300, seed=seed)
    _assert_same(*_both(w, a, b, r, monkeypatch))


def test_random_chains_near_and_inside_the_rack_are_the_same(monkeypatch):
    s = build_iss_rack(0)
    w = CollisionWorld(s)
    a, b, r = robot_chains(s, k=200)
    rng = np.random.default_rng(1)
    shift = rng.normal(scale=0.08, size=(200, 1, 3))  # moved about: some knots penetrate
    a, b = a + shift, b + shift
    (d, o, c), grown = _both(w, a, b, r, monkeypatch)
    assert (d < 0).any() and (d > 0).any()
    _assert_same((d, o, c), grown)


def test_exact_ties_go_to_the_same_pair(monkeypatch):
    """A straight chain along a box face: every capsule is at the same distance, and two boxes
    side by side are equally near: the pair reported is the growing search's."""
    boxes = [SceneObject(f"box{i}", "panel", "box", Pose(np.array([0.1 * i, 0.0, -0.05]), np.array([0, 0, 0, 1.0])),
                         size=np.array([0.1, 0.3, 0.1])) for i in range(2)]
    w = CollisionWorld(Scene(boxes))
    K, C = 100, 10
    z = np.linspace(0.01, 0.08, K)[:, None, None]
    x = np.linspace(-0.05, 0.15, C + 1)
    pts = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)[None] + np.array([0.0, 0.0, 1.0]) * z
    a, b = pts[:, :-1], pts[:, 1:]
    (d, o, c), grown = _both(w, a, b, np.full(C, 0.004), monkeypatch)
    _assert_same((d, o, c), grown)
    np.testing.assert_allclose(d, z.ravel() - 0.004, atol=1e-12)
