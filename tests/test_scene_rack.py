"""Procedural rack: determinism, envelope, no overlapping payloads, robot reachability."""

import numpy as np
import pytest

from scenes import CollisionWorld, build_iss_rack, load_scene, scene_to_toml_bytes
from scenes.rack import FRONT_ALLOWANCE

SEEDS = [0, 1, 2, 3, 7, 42]
L_MIN = 1.004
R_COLLAR = 0.008


def test_deterministic_bytes_and_seeds_differ():
    a = scene_to_toml_bytes(build_iss_rack(3))
    assert a == scene_to_toml_bytes(build_iss_rack(3))
    assert a != scene_to_toml_bytes(build_iss_rack(4))
    s = load_scene("builtin:iss-rack?seed=3")
    assert s.sha256 == build_iss_rack(3).sha256 and s.source == "builtin:iss-rack?seed=3"
    assert load_scene("builtin:iss-rack").sha256 == build_iss_rack(0).sha256
    assert b"seed = 3" in a and b"[generator]" in a


@pytest.mark.parametrize("seed", SEEDS)
def test_envelope_and_no_payload_overlap(seed):
    s = build_iss_rack(seed)
    b = s.bounds()
    assert b[0][0] >= -0.525 - 1e-9 and b[1][0] <= 0.525 + 1e-9
    assert b[0][1] >= -FRONT_ALLOWANCE and b[1][1] <= 0.86 + 1e-9
    assert b[0][2] >= -1e-9 and b[1][2] <= 2.0 + 1e-9
    boxes = [o for o in s.objects if o.kind in ("locker", "drawer") or o.id.startswith("shelf")]
    for i, p in enumerate(boxes):
        for q in boxes[i + 1 :]:
            bp, bq = p.bounds(), q.bounds()
            ov = np.minimum(bp[1], bq[1]) - np.maximum(bp[0], bq[0])
            assert np.any(ov <= 1e-9), f"{p.id} overlaps {q.id}"
    assert len({o.id for o in s.objects}) == len(s.objects)


def _axis(s):
    o = s.base_pose.position_m
    return o, s.entry_direction


@pytest.mark.parametrize("seed", SEEDS)
def test_straight_robot_clear_with_40mm(seed):
    s = build_iss_rack(seed)
    o, e = _axis(s)
    np.testing.assert_allclose(e, [0, 1, 0], atol=1e-12)
    assert 0.5 - 1e-9 <= -o[1] <= 0.55 + 1e-9
    w = CollisionWorld(s)
    a, b = o[None, None], (o + L_MIN * e)[None, None]
    d = w.min_distance(a, b, R_COLLAR)[0]
    assert d >= 0.04, d
    # independent: sample the axis, brute-force point-to-AABB (all rack boxes are axis aligned)
    pts = o + np.linspace(0, L_MIN, 400)[:, None] * e
    for ob in s.objects:
        lo, hi = ob.bounds()
        dd = np.linalg.norm(np.maximum(np.maximum(lo - pts, pts - hi), 0), axis=1).min()
        assert dd - R_COLLAR >= 0.04 - 1e-9, ob.id  # AABB distance <= true distance


def _seg_line_dist(p0, p1, o, e):
    """Distance between segment p0-p1 and the entry line o + s e, with s at the closest point."""
    ts = np.linspace(0, 1, 2001)
    P = p0 + ts[:, None] * (p1 - p0)
    s = (P - o) @ e
    perp = np.linalg.norm((P - o) - s[:, None] * e, axis=1)
    k = int(np.argmin(perp))
    return perp[k], s[k], P[k]


@pytest.mark.parametrize("seed", SEEDS)
def test_attachable_bar_reachable(seed):
    s = build_iss_rack(seed)
    o, e = _axis(s)
    ok = []
    for f in s.attachable_features():
        if not (0.008 - 1e-9 <= f.diameter_m <= 0.020 + 1e-9) or abs(f.axis[0]) < 0.999:
            continue
        perp, depth, _ = _seg_line_dist(f.p0, f.p1, o, e)
        spans = min(f.p0[0], f.p1[0]) < o[0] < max(f.p0[0], f.p1[0])
        if spans and 1.05 <= depth <= 1.25 and 0.03 <= perp <= 0.07:
            ok.append(f.id)
    assert ok, "no attachable bar spans the entry cavity within reach"
    # the bar itself is not hit by the straight robot at maximum length
    w = CollisionWorld(s)
    d = w.min_distance(o[None, None], (o + 1.326 * e)[None, None], 0.004)[0]
    assert d > 0.0


@pytest.mark.parametrize("seed", SEEDS)
def test_cavity_is_congested(seed):
    s = build_iss_rack(seed)
    o, e = _axis(s)
    w = CollisionWorld(s)
    entry = o + (-o[1] + 0.05) * e  # 5 cm inside the front face
    hits = []
    for lat in ([1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]):
        tip = entry + 0.45 * e + 0.3 * np.array(lat, float)
        hits.append(bool(w.in_collision(entry[None, None], tip[None, None], 0.004)[0]))
    assert all(hits)
    # something within 200 mm of the axis inside the cavity (first 0.5 m)
    a = (o + (-o[1]) * e)[None, None]
    b = (o + (-o[1] + 0.5) * e)[None, None]
    assert w.min_distance(a, b, 0.0)[0] <= 0.2
