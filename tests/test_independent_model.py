"""The independent check's own pieces against independent references: its frame-ODE
kinematics and tendon lengths against the shared vectors (kinematics_v1.json, mm, made by a
separate integration of the tendon paths), its actuation against closed-form facts of the
design note, its python-fcl distances against 1-D minimisation of exact point distances, its
pair search against evaluating every pair, its sampling against its own bound.
Units: SI inside (m, rad); the vectors are mm.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from planner.independent import clearance as clr
from planner.independent.frames import capsule_chain, chain_points
from planner.independent.robot_file import read_robot
from planner.independent.sampling import dense
from planner.independent.shapes_fcl import Entry, robot_capsule, scene_entries, signed_distance
from planner.independent.tendons import count_limits, geometric_shape, lengths_from_shape, shapes_from_counts
from scenes.model import Pose, Scene, SceneObject

ROOT = Path(__file__).resolve().parents[1]
VECTORS = json.loads((ROOT / "tests/data/shared/vectors/kinematics_v1.json").read_text())
HOME = Pose(np.zeros(3), np.array([0, 0, 0, 1.0]))
ROBOT_DOC = tomllib.loads((ROOT / "tendril_model/data/default_robot.toml").read_text())


@pytest.fixture(scope="module")
def robot():
    return read_robot(ROBOT_DOC, "default_robot.toml")


def _vector_q() -> np.ndarray:
    Q = np.array([np.ravel(c["section_q"]) for c in VECTORS["cases"]])
    Q[:, 0::3] *= 1e-3
    return Q


def test_frame_ode_reproduces_the_shared_vectors() -> None:
    pts, p, R = chain_points(_vector_q(), [np.arange(1, 6) / 5] * 3)
    P = np.concatenate(pts, axis=1) * 1e3
    assert np.abs(P - np.array([c["backbone_mm_at_fifths"] for c in VECTORS["cases"]])).max() < 1e-6
    assert np.abs(p * 1e3 - np.array([c["tip_position_mm"] for c in VECTORS["cases"]])).max() < 1e-6
    assert np.abs(R - np.array([c["tip_rotation"] for c in VECTORS["cases"]])).max() < 1e-9


def test_coupled_tendon_lengths_reproduce_the_shared_vectors(robot) -> None:
    Q = _vector_q()
    L = lengths_from_shape(robot, Q) * 1e3
    assert np.abs(L - np.array([c["tendon_length_mm"] for c in VECTORS["cases"]])).max() < 1e-5
    assert np.abs(geometric_shape(robot, lengths_from_shape(robot, Q)) - Q).max() < 1e-12


def test_counts_to_shapes_closed_form_facts(robot) -> None:
    cpm = 38.2e3
    assert np.abs(shapes_from_counts(robot, np.zeros(9)) - [0.616, 0, 0, 0.290, 0, 0, 0.098, 0, 0]).max() < 1e-15
    # equal pay-out on the tip's three motors: the tip grows by it, nothing bends (design note §1)
    q = shapes_from_counts(robot, np.array([0, 0, 0, 0, 0, 0, 382, 382, 382]))[0]
    assert q[6] == pytest.approx(0.098 + 382 / cpm, abs=1e-15) and np.abs(q[[7, 8]]).max() < 1e-15
    assert q[3] == pytest.approx(0.290, abs=1e-15)
    # the base bent 30 deg towards tendon 1: the distal tendons must follow (§6: -2.41/+2.95/-0.55 mm
    # for the middle's, -0.55/+2.95/-2.41 mm for the tip's at 6 mm radius; here each at its own radius)
    straight = np.array([[0.616, 0, 0, 0.290, 0, 0, 0.098, 0, 0]])
    bent = straight + [0, np.deg2rad(30), 0, 0, 0, 0, 0, 0, 0]
    dL = (lengths_from_shape(robot, bent) - lengths_from_shape(robot, straight))[0] * 1e3
    assert dL[:3] == pytest.approx([-3.1416, 1.5708, 1.5708], abs=1e-3)
    assert dL[3:6] == pytest.approx(np.array([-2.41, 2.95, -0.55]) * 3.5 / 6, abs=0.01)
    assert dL[6:9] == pytest.approx(np.array([-0.55, 2.95, -2.41]) * 3.25 / 6, abs=0.01)
    # those pay-outs as counts (the default robot drives tendon i with motor i) give the bend back,
    # the distal sections straight: half a count is 0.013 mm of tendon, about 0.003 rad of
    # bend (more for the distal sections,
    # which subtract the base's)
    back = shapes_from_counts(robot, np.round(dL * 38.2))[0]
    assert back[1] == pytest.approx(np.deg2rad(30), abs=3e-3) and abs(back[2]) < 3e-3
    assert np.abs(back[[4, 5, 7, 8]]).max() < 6e-3 and np.abs(back[[3, 6]] - [0.290, 0.098]).max() < 2e-5


def test_calibration_gains_act_on_the_shape(robot) -> None:
    doc = json.loads(json.dumps(ROBOT_DOC))
    doc["sections"][2]["calibration"] = {"bending_gain": 0.5, "extension_gain": 2.0, "zero_length_mm": 98.0}
    half = read_robot(doc, "gains")
    c = np.array([0, 0, 0, 0, 0, 0, 300, -100, 50])
    q1, q2 = shapes_from_counts(robot, c)[0], shapes_from_counts(half, c)[0]
    assert q2[6] - 0.098 == pytest.approx(2 * (q1[6] - 0.098), rel=1e-12)
    gain = 0.5
    assert q2[7:9] == pytest.approx(gain * q1[7:9], rel=1e-12)


def test_count_limits_hold_every_shape_inside_the_limits(robot) -> None:
    rng = np.random.default_rng(3)
    lo, hi = count_limits(robot)
    for _ in range(200):
        Qg = np.zeros((1, 9))
        for j, sec in enumerate(robot.sections):
            Qg[0, 3 * j] = rng.uniform(sec.length_min, sec.length_max)
            a, m = rng.uniform(0, 2 * np.pi), rng.uniform(0, sec.bend_max)
            Qg[0, 3 * j + 1:3 * j + 3] = m * np.cos(a), m * np.sin(a)
        zero = np.array([[0.616, 0, 0, 0.29, 0, 0, .098, 0, 0]])
        L = lengths_from_shape(robot, Qg)[0] - lengths_from_shape(robot, zero)[0]
        counts = L * 38.2e3
        assert np.all(counts >= lo - 1e-9) and np.all(counts <= hi + 1e-9)


def test_capsules_cover_the_arc(robot) -> None:
    """Every arc point lies inside some capsule of radius spacer radius + sagitta (radius 0 in
    the test: the axis plus the sagitta covers the backbone)."""
    q = np.array([[0.616, 0.3, -0.2, 0.4, 1.5, 0.8, 0.15, -1.9, 0.4]])
    A, B, r = capsule_chain(robot, q)
    pts, _, _ = chain_points(q, [np.linspace(0, 1, 241)] * 3)
    radius = np.array([s.radius for s in robot.sections])
    for P in pts:
        for x in P[0]:
            ab = B[0] - A[0]
            t = np.clip(np.einsum("ci,ci->c", x - A[0], ab) / np.einsum("ci,ci->c", ab, ab), 0, 1)
            d = np.linalg.norm(A[0] + t[:, None] * ab - x, axis=1) - (r[0] - np.repeat(radius, [12, 16, 12]))
            assert d.min() <= 1e-9
    # and the sagitta is needed: without it a mid-arc point is outside the axis
    assert np.max(r[0] - np.repeat(radius, [12, 16, 12])) > 1e-4


def _point_box(p, h):
    q = np.abs(p) - h
    return np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0)


def _point_cylinder(p, radius, half):
    d = np.array([np.hypot(p[0], p[1]) - radius, abs(p[2]) - half])
    return np.linalg.norm(np.maximum(d, 0)) + min(d.max(), 0)


def _reference(a, b, r, f):
    g = lambda t: f(a + t * (b - a))  # noqa: E731
    res = minimize_scalar(g, bounds=(0, 1), method="bounded", options={"xatol": 1e-12})
    return min(res.fun, g(0.0), g(1.0)) - r


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_fcl_distances_against_exact_minimisation(shape: str) -> None:
    """Separated: within 0.05 mm of the exact clearance (the check's CLEARANCE_TOL); any pair whose
    segment enters the solid: negative."""
    rng = np.random.default_rng(7)
    if shape == "box":
        obj = SceneObject("b", "panel", "box", HOME, size=np.array([0.4, 0.02, 0.6]))
        f = lambda p: _point_box(p, np.array([0.2, 0.01, 0.3]))  # noqa: E731
    else:
        obj = SceneObject("c", "bar", "cylinder", HOME, radius=0.008, length=0.5)
        f = lambda p: _point_cylinder(p, 0.008, 0.25)  # noqa: E731
    (entry,) = scene_entries(Scene([obj]))
    errors, pen = [], 0
    for _ in range(400):
        c = rng.uniform(-0.06, 0.06, 3) + (np.array([rng.uniform(-0.3, 0.3), 0, 0]) if shape == "box" else 0)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        a, b = c - 0.015 * d, c + 0.015 * d
        ref = _reference(a, b, 0.004, f)
        got = signed_distance(robot_capsule(a, b, 0.004), entry)
        if ref > 1e-6:
            errors.append(got - ref)
        elif ref < -1e-6:
            pen += 1
            assert got < 0.0
    assert pen > 20 and len(errors) > 100
    assert np.max(np.abs(errors)) < 5e-5


def test_capsule_inside_a_box_is_a_collision() -> None:
    obj = SceneObject("b", "locker", "box", HOME, size=np.array([0.2, 0.2, 0.2]))
    (entry,) = scene_entries(Scene([obj]))
    assert signed_distance(robot_capsule(np.array([0, 0, -0.02]), np.array([0, 0, 0.02]), 0.004), entry) < -0.05


def test_pair_search_equals_every_pair(robot) -> None:
    """The AABB-pruned search finds the same minimum per kind, and the same too-close pairs, as
    evaluating every pair."""
    rng = np.random.default_rng(11)
    objs = [SceneObject(f"p{i}", "panel" if i % 2 else "cable", "box" if i % 2 else "capsule",
                        Pose(rng.uniform(-0.3, 0.3, 3) + [0, 0, 0.9], np.array([0, 0, 0, 1.0])),
                        size=rng.uniform(0.02, 0.2, 3), radius=0.01, length=0.2) for i in range(12)]
    entries = scene_entries(Scene(objs))
    Q = np.tile([0.616, 0, 0, 0.3, 0, 0, 0.1, 0, 0], (30, 1)).astype(float)
    Q[:, 4] = np.linspace(-1.5, 1.5, 30)
    Q[:, 7] = np.linspace(1.5, -1.5, 30)
    A, B, r = capsule_chain(robot, Q)
    required = np.full(len(entries), 0.02)
    fast = clr.clearances(A, B, r, entries, required)
    best: dict[str, float] = {}
    close = set()
    for f in range(len(Q)):
        for c in range(A.shape[1]):
            cap = robot_capsule(A[f, c], B[f, c], float(r[f, c]))
            for e in entries:
                d = signed_distance(cap, e)
                best[e.kind] = min(best.get(e.kind, np.inf), d)
                if d < 0.02:
                    close.add((f, c, e.object_id))
    assert {k: v.distance for k, v in fast.by_kind.items()} == pytest.approx(best, abs=1e-12)
    assert {(f, c, o) for f, c, o, _, _ in fast.too_close} == close and close
    assert fast.pairs_evaluated < len(Q) * A.shape[1] * len(entries) / 3


def test_dense_sampling_bounds_the_motion(robot) -> None:
    t = np.array([0.0, 1.0, 2.0, 5.0])
    counts = np.array([[0] * 9, [0, 0, 0, 100, -50, 0, 200, 0, -100], [0, 0, 0, 100, -50, 0, -300, 400, 0],
                       [30, -15, -15, 0, 0, 0, 0, 0, 0]], float)
    step = 0.5e-3
    tf, Q, P, motion = dense(robot, t, counts, step)
    assert set(t) <= set(tf) and np.all(np.diff(tf) > 0)
    assert motion <= step
    from planner.independent.frames import capsule_ends
    assert np.max(np.linalg.norm(np.diff(capsule_ends(robot, Q), axis=0), axis=2)) <= step
    # the counts between rows are linear in time, as the motors move
    k = np.searchsorted(tf, 1.5)
    mid = shapes_from_counts(robot, np.interp(tf[k], t, counts[:, 6]) * np.eye(9)[6] +
                             np.array([np.interp(tf[k], t, counts[:, m]) for m in range(9)]) * (1 - np.eye(9)[6]))[0]
    assert np.abs(Q[k] - mid).max() < 1e-12
    assert len(tf) > 50


def test_entries_of_a_solid_mesh_are_its_convex_pieces() -> None:
    import trimesh

    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    obj = SceneObject("m", "scan", "mesh", mesh=box, convex_pieces=[box])
    (entry,) = scene_entries(Scene([obj]))
    assert isinstance(entry, Entry) and entry.solid is not None
    assert signed_distance(robot_capsule(np.array([0.1, 0, 0]), np.array([0.2, 0, 0]), 0.004), entry) == \
        pytest.approx(0.046, abs=5e-5)
    assert signed_distance(robot_capsule(np.array([0.0, 0, -0.01]), np.array([0.0, 0, 0.01]), 0.004), entry) < 0


def test_the_robot_toml_and_plan_json_documents_read_alike(robot) -> None:
    from planner.independent.robot_file import read_robot_toml

    assert read_robot_toml(ROOT / "tendril_model/data/default_robot.toml") == robot
    assert robot.sections[1].radius == pytest.approx(4e-3) and robot.counts_per_m[0] == pytest.approx(38200.0)
    assert robot.rate_limit == (200.0,) * 9 and robot.sections[2].capsules == 12


def test_a_bad_robot_field_is_one_line_naming_it() -> None:
    from planner.independent.errors import IndependentInputError

    doc = json.loads(json.dumps(ROBOT_DOC))
    doc["sections"][1]["bend_max_deg"] = float("nan")
    with pytest.raises(IndependentInputError, match=r"^plan.json:robot: sections\[1\]\.bend_max_deg: expected"):
        read_robot(doc, "plan.json:robot")


def test_the_count_sign_flips_the_counts_not_the_shape(robot) -> None:
    doc = json.loads(json.dumps(ROBOT_DOC))
    doc["motors"]["count_sign"] = -1
    flipped = read_robot(doc, "flipped")
    c = np.array([[0, 0, 0, 120, -40, 7, 300, -100, 50]], float)
    assert np.abs(shapes_from_counts(flipped, -c) - shapes_from_counts(robot, c)).max() < 1e-15
    assert np.abs(shapes_from_counts(flipped, c) - shapes_from_counts(robot, c)).max() > 1e-3


def test_the_start_state() -> None:
    from planner.independent.record import from_start

    t = np.array([0.0, 1.0])
    home = np.zeros((2, 9))
    assert from_start({}, t, home)[2] == []
    moved = home + [[0, 0, 0, 0, 0, 0, 732, 0, 0]]
    (problem,) = from_start({}, t, moved)[2]
    assert problem.startswith("start: the schedule starts at t = 0 s at counts [0, 0, 0, 0, 0, 0, 732, 0, 0]")
    assert from_start({}, t + 2.0, home)[2]                      # home, but not at t = 0
    # a declared start state: row 0 may be it, or come after it (the first move is then a row)
    declared = {"start_state": {"counts": [0, 0, 0, 0, 0, 0, 732, 0, 0], "t_s": 0.0}}
    assert from_start(declared, t, moved)[2] == []
    t2, c2, problems = from_start({"start_state": {"counts": [0] * 9, "t_s": -1.0}}, t, moved)
    assert problems == [] and list(t2) == [-1.0, 0.0, 1.0] and c2[0, 6] == 0 and c2[1, 6] == 732
