"""Rack distances against an independent method (trimesh closest_point on sampled axes)."""

import numpy as np
import trimesh

from bench.bench_collision import robot_chains
from scenes import CollisionWorld, build_iss_rack


def test_rack_min_distance_matches_trimesh_sampling():
    s = build_iss_rack(0)
    w = CollisionWorld(s)
    a, b, r = robot_chains(s, k=40)
    md, oi, ci = w.min_distance(a, b, r, return_argmin=True)
    knots = [int(k) for k in np.argsort(md)[[5, 20, 35]]]
    checked = 0
    for k in knots:
        # independent: tessellated view meshes (48 sections, faceting error < 0.03 mm) of the
        # objects near the closest capsule and its neighbours, brute-force closest points
        cs = np.arange(max(0, ci[k] - 2), min(a.shape[1], ci[k] + 3))
        lo = np.minimum(a[k, cs], b[k, cs]).min(0) - 0.1
        hi = np.maximum(a[k, cs], b[k, cs]).max(0) + 0.1
        near = [o.view_mesh(48) for o in s.objects if np.all(o.bounds()[0] <= hi) and np.all(o.bounds()[1] >= lo)]
        mesh = trimesh.util.concatenate(near)
        n_per = 9
        t = np.linspace(0, 1, n_per)
        pts = (a[k, cs][:, None, :] + t[None, :, None] * (b[k, cs] - a[k, cs])[:, None, :]).reshape(-1, 3)
        rad = np.repeat(r[cs], n_per)
        tri = mesh.triangles
        dist = np.empty(len(pts))
        for j, pt in enumerate(pts):  # brute force over all triangles (no rtree needed)
            cp = trimesh.triangles.closest_point(tri, np.repeat(pt[None], len(tri), axis=0))
            dist[j] = np.linalg.norm(cp - pt, axis=1).min()
        d_s = float(np.min(dist - rad))
        if md[k] > 0:
            # sampling can only over-estimate the clearance; tessellation adds < 0.1 mm
            assert d_s >= md[k] - 1e-4
            assert d_s - md[k] <= 0.004, (k, d_s, md[k])
            checked += 1
    assert checked >= 2


def test_query_consistent_with_min_distance_and_in_collision():
    s = build_iss_rack(1)
    w = CollisionWorld(s)
    a, b, r = robot_chains(s, k=60)
    md = w.min_distance(a, b, r)
    cb = w.query(a, b, r, margin=0.05)
    for k in range(60):
        rows = cb.knot == k
        if md[k] < 0.05:
            assert rows.any() and np.isclose(cb.distance[rows].min(), md[k], atol=1e-12)
        else:
            assert not rows.any()
    np.testing.assert_array_equal(w.in_collision(a, b, r, 0.05), md < 0.05)
    np.testing.assert_array_equal(w.in_collision(a, b, r), md < 0.0)
    np.testing.assert_allclose(cb.witness_robot - cb.witness_scene, cb.distance[:, None] * cb.normal, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(cb.normal, axis=1), 1.0, atol=1e-9)
    # witness on the robot lies on the capsule surface
    i = cb.knot * a.shape[1] + cb.capsule
    P0, P1 = a.reshape(-1, 3)[i], b.reshape(-1, 3)[i]
    v = P1 - P0
    tt = np.clip(np.einsum("ij,ij->i", cb.witness_robot - P0, v) / np.einsum("ij,ij->i", v, v), 0, 1)
    dist_axis = np.linalg.norm(cb.witness_robot - (P0 + tt[:, None] * v), axis=1)
    np.testing.assert_allclose(dist_axis, np.broadcast_to(r, (60, a.shape[1])).reshape(-1)[i], atol=1e-9)


def test_broad_phase_far_objects_cost_nothing():
    s = build_iss_rack(0)
    w = CollisionWorld(s)
    far = np.array([[[10.0, 10, 10], [10.0, 10, 10.1]]])
    farb = far + [0, 0, 0.05]
    P0, P1, rr, Kn, C = w._prep(far, farb, 0.01)
    seg, _ = w._broad(P0, P1, rr, Kn, C, 0.05)
    assert len(seg) == 0
    assert len(w.query(far, farb, 0.01, 0.05)) == 0
