"""Property tests over random configurations within the limits (|b| <= bend max)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tendril_model import TendrilModel, load_default_robot, parse_robot
from tendril_model.description import default_robot_text

MODEL = TendrilModel(load_default_robot())
SETTINGS = settings(max_examples=50, deadline=None)


@st.composite
def configurations(draw: st.DrawFn) -> np.ndarray:
    q = np.empty(9)
    for j in range(3):
        lo, hi = MODEL.q_lower[3 * j], MODEL.q_upper[3 * j]
        q[3 * j] = draw(st.floats(lo, hi))
        mag = draw(st.one_of(st.just(0.0), st.floats(0.0, 1e-6), st.floats(0.0, float(MODEL.bend_max[j]))))
        ang = draw(st.floats(-np.pi, np.pi))
        q[3 * j + 1], q[3 * j + 2] = mag * np.cos(ang), mag * np.sin(ang)
    return q


def segment_distance(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(N, C) distance from each point (N, 3) to each segment A[c]-B[c] (C, 3)."""
    AB = B - A
    AP = P[:, None, :] - A[None, :, :]
    denom = np.maximum(np.einsum("cd,cd->c", AB, AB), 1e-300)
    t = np.clip(np.einsum("ncd,cd->nc", AP, AB) / denom, 0.0, 1.0)
    closest = A[None] + t[..., None] * AB[None]
    return np.linalg.norm(P[:, None, :] - closest, axis=2)


@SETTINGS
@given(configurations())
def test_rotations_orthonormal(q: np.ndarray) -> None:
    _, R = MODEL.tip_pose(q)
    R = np.asarray(R)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
    assert abs(np.linalg.det(R) - 1.0) < 1e-13
    for j in range(3):
        for frac in (0.0, 0.37, 1.0):
            _, Rf = MODEL.section_frame[j](q, frac)
            Rf = np.asarray(Rf)
            np.testing.assert_allclose(Rf.T @ Rf, np.eye(3), atol=1e-13)
            assert abs(np.linalg.det(Rf) - 1.0) < 1e-13


@SETTINGS
@given(configurations())
def test_tendon_lengths_positive_and_base_ordered(q: np.ndarray) -> None:
    L = np.asarray(MODEL.tendon_lengths(q)).ravel()
    assert np.all(L > 0)
    # a distal tendon runs through every proximal section: it is longer than the proximal
    # sections' minimum possible path
    assert np.all(L[3:6] > q[0] - 6e-3 * MODEL.bend_max[0])
    assert np.all(L[6:9] > q[0] + q[3] - 6e-3 * (MODEL.bend_max[0] + MODEL.bend_max[1]))


@SETTINGS
@given(configurations())
def test_backbone_arclength_and_tangent(q: np.ndarray) -> None:
    n = 400
    fr = np.linspace(0.0, 1.0, n + 1)
    for j in range(3):
        s = q[3 * j]
        p = np.array([np.asarray(MODEL.section_frame[j](q, f)[0]).ravel() for f in fr])
        chord_sum = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
        gamma = np.hypot(q[3 * j + 1], q[3 * j + 2])
        # a polyline inscribed in an arc is shorter by s * (gamma/n)^2 / 24 to leading order
        assert chord_sum <= s + 1e-12
        assert s - chord_sum <= s * (gamma / n) ** 2 / 24 * 1.01 + 1e-12
        # the frame's z axis is the backbone tangent
        h = 1e-6
        pm = np.asarray(MODEL.section_frame[j](q, 0.5 - h)[0]).ravel()
        pp = np.asarray(MODEL.section_frame[j](q, 0.5 + h)[0]).ravel()
        _, R = MODEL.section_frame[j](q, 0.5)
        np.testing.assert_allclose((pp - pm) / (2 * h * s), np.asarray(R)[:, 2], atol=1e-8)
    # backbone(q) samples the same curve at fifths, and its last point is the tip
    (P,) = MODEL.evaluate(MODEL.backbone, q)
    p_tip, _ = MODEL.tip_pose(q)
    np.testing.assert_allclose(P[0][:, -1], np.asarray(p_tip).ravel(), atol=1e-15)
    np.testing.assert_allclose(P[0][:, 7], np.asarray(MODEL.section_frame[1](q, 0.6)[0]).ravel(), atol=1e-15)


@SETTINGS
@given(configurations())
def test_capsule_chain_covers_the_arc(q: np.ndarray) -> None:
    A, B, r, chord = (np.asarray(x) for x in MODEL.capsules(q))
    lay = MODEL.layout
    outer = np.array([MODEL.robot.sections[j].outer_radius_m for j in lay.section])
    np.testing.assert_allclose(r.ravel(), outer + chord.ravel(), rtol=0, atol=1e-15)
    assert A.shape == (3, 40)
    # the chain is connected
    np.testing.assert_allclose(A[:, 1:], B[:, :-1], atol=1e-15)
    np.testing.assert_allclose(A[:, 0], 0.0, atol=0)
    for j, sec in enumerate(MODEL.robot.sections):
        cols = np.flatnonzero(lay.section == j)
        n = sec.capsules
        fr = np.linspace(0.0, 1.0, 8 * n + 1)  # includes every capsule's end and mid fraction
        pts = np.array([np.asarray(MODEL.section_frame[j](q, f)[0]).ravel() for f in fr])
        d = segment_distance(pts, A[:, cols].T, B[:, cols].T).min(axis=1)
        assert np.all(d <= chord[0, cols[0]] + 1e-12), (d.max(), chord[0, cols[0]])
        # ... and the bound is tight: the arc midpoint of a piece sits exactly at the sagitta
        mids = pts[4::8]
        d_mid = segment_distance(mids, A[:, cols].T, B[:, cols].T).min(axis=1)
        np.testing.assert_allclose(d_mid, chord[0, cols[0]], rtol=1e-6, atol=2e-12)


@SETTINGS
@given(configurations())
def test_ring_prickles_sit_around_the_spacer(q: np.ndarray) -> None:
    P, D = (np.asarray(x) for x in MODEL.prickles(q))
    pk = MODEL.robot.prickles
    assert pk.design == "ring" and pk.section == "tip" and pk.spacer == -1
    p_sp, R_sp = MODEL.section_frame[2](q, 1.0)
    p_sp, R_sp = np.asarray(p_sp).ravel(), np.asarray(R_sp)
    assert P.shape == (3, pk.hooks)
    rel = P - p_sp[:, None]
    axial = R_sp[:, 2] @ rel
    radial = rel - np.outer(R_sp[:, 2], axial)
    beta = pk.hook_bend_rad
    # hook tips: a nail leaves the collar radially and is bent by beta towards the proximal
    # side, so the tip sits at collar + hook_length cos(beta) radially and hook_length
    # sin(beta) proximally, and points along cos(beta) radial - sin(beta) tangent.
    np.testing.assert_allclose(np.linalg.norm(radial, axis=0), pk.collar_radius_m + pk.hook_length_m * np.cos(beta),
                               rtol=1e-12)
    np.testing.assert_allclose(axial, -pk.hook_length_m * np.sin(beta), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(D, axis=0), 1.0, rtol=1e-14)
    u = radial / np.linalg.norm(radial, axis=0)
    np.testing.assert_allclose(D, np.cos(beta) * u - np.sin(beta) * R_sp[:, 2:3], atol=1e-14)
    np.testing.assert_allclose(u[:, 0] @ u[:, 1], np.cos(2 * np.pi / pk.hooks), atol=1e-12)
    local = R_sp.T @ u[:, 0]
    assert abs(np.arctan2(local[1], local[0]) - pk.hook_angle_offset_rad) < 1e-12


def test_opposed_prickles_geometry() -> None:
    import tomllib

    doc = tomllib.loads(default_robot_text())
    doc["prickles"]["design"] = "opposed"
    m = TendrilModel(parse_robot(doc))
    q = np.array([0.616, 0.2, -0.1, 0.4, -0.3, 0.5, 0.15, 0.4, 0.2])
    P, D = (np.asarray(x) for x in m.prickles(q))
    pk = m.robot.prickles
    assert P.shape == (3, 2 * pk.hooks)
    # the tip set on the tip's first spacer past the junction, facing proximally; the middle
    # set on the middle's last spacer (the junction), facing distally (the paper's design B)
    tip_frac = pk.opposed_tip_spacer / (m.robot.sections[2].spacer_count - 1)
    assert 0.0 < tip_frac < 1.0
    for cols, j, frac, sign in ((slice(0, pk.hooks), 2, tip_frac, -1.0), (slice(pk.hooks, None), 1, 1.0, 1.0)):
        p_end, R_end = (np.asarray(x) for x in m.section_frame[j](q, frac))
        rel = P[:, cols] - p_end.ravel()[:, None]
        axial = R_end[:, 2] @ rel
        radial = rel - np.outer(R_end[:, 2], axial)
        np.testing.assert_allclose(axial, sign * pk.hook_length_m, atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(radial, axis=0), pk.collar_radius_m, rtol=1e-12)
        np.testing.assert_allclose(D[:, cols], np.outer(sign * R_end[:, 2], np.ones(pk.hooks)), atol=1e-14)
