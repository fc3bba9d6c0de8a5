"""The heuristic sequencer (model.md section 7) against the paper's Table 3 and closed forms.

Shapes are measured through the model, independently of the sequencer: pay-out rows (mm)
-> ``Actuation.lengths_from_payout`` -> ``TendrilModel.q_from_lengths`` -> per section
``(s, b_x, b_y)``. Expected values are hand computations from model.md section 7.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.errors import PlanInputError
from planner.heuristic.sequence import HeuristicOptions, heuristic_rows, table3_increments
from tendril_model import Actuation

DELTA = 5.1  # mm, the paper's step

# Table 3 of the paper (tip motors 6, 7, 8; one row per command row 0..7), mm.
TABLE3 = np.array([
    [0.0, 0.0, 0.0],
    [5.1, 0.0, 0.0],
    [0.0, 10.2, 0.0],
    [0.0, 0.0, 15.3],
    [15.3, 0.0, 0.0],
    [0.0, 15.3, 0.0],
    [0.0, 0.0, 15.3],
    [15.3, 0.0, 0.0],
])

TIP, MIDDLE, BASE = 2, 1, 0


def section_q(model, rows_mm: np.ndarray) -> np.ndarray:
    """(K, 3, 3) per-section (s [m], b_x, b_y) of pay-out rows (mm, motor order)."""
    act = Actuation(model)
    L = act.lengths_from_payout(np.asarray(rows_mm, float) * 1e-3)
    Q = model.evaluate(model.q_from_lengths, L)[0]
    return Q.reshape(len(Q), 3, 3)


def bend(q_sec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bend magnitude (rad) and direction (rad) of (K, 3) section shapes."""
    return np.hypot(q_sec[:, 1], q_sec[:, 2]), np.arctan2(q_sec[:, 2], q_sec[:, 1])


def wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def tip_geometry(model):
    sec = model.robot.sections[TIP]
    return sec.tendon_radius_m * 1e3, np.asarray(sec.tendon_angles_rad), sec


# --------------------------------------------------------------------------------------
# 1. Table 3


def test_table3_reproduced(model):
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",)))
    inc = table3_increments(rows)
    np.testing.assert_allclose(inc[:8], TABLE3, rtol=0, atol=1e-12)
    # every increment is a multiple of delta and every motor outside the tip stays at 0
    assert np.all(rows[:, :6] == 0.0)
    np.testing.assert_allclose(rows[:8, 6:], np.cumsum(TABLE3, axis=0), rtol=0, atol=1e-12)


def test_table3_increments_of_the_running_sum_are_the_rows():
    rows = np.cumsum(np.vstack([np.zeros((1, 9)), np.eye(9)[[6, 7, 8]] * 2.0]), axis=0)
    inc = table3_increments(rows)
    np.testing.assert_array_equal(inc, np.vstack([np.zeros(3), 2.0 * np.eye(3)]))


# --------------------------------------------------------------------------------------
# 2. extensible staircase: closed form, limit stop, direction, order, two sections


def test_staircase_closed_form_payouts(model):
    R, th, _ = tip_geometry(model)
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), cycles=7))
    assert len(rows) == 1 + 21
    gamma = 2 * DELTA / (np.sqrt(3) * R)
    # phi_2 is where the k = 2 row (delta, 2 delta, 0) puts it: theta_6 - 90 deg (hand computation)
    phi2 = th[0] - np.pi / 2
    for k in range(2, len(rows)):
        phi = phi2 + (k - 2) * 2 * np.pi / 3
        expected = (k - 1) * DELTA - R * gamma * np.cos(th - phi)
        np.testing.assert_allclose(rows[k, 6:9], expected, atol=1e-9, err_msg=f"step {k}")
    # the closed form of the staircase itself: step k moves motor order[(k-1) mod 3] to k delta
    for k in range(1, len(rows)):
        changed = np.nonzero(rows[k] != rows[k - 1])[0]
        assert changed.tolist() == [6 + (k - 1) % 3]
        assert rows[k, 6 + (k - 1) % 3] == pytest.approx(k * DELTA, abs=1e-12)


def test_staircase_shape_constant_bend_rotating_120(model):
    R, th, sec = tip_geometry(model)
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), cycles=7))
    q = section_q(model, rows)
    tip = q[:, TIP]
    mag, direction = bend(tip)
    gamma = 2 * DELTA / (np.sqrt(3) * R)
    s0 = sec.calibration.zero_length_m * 1e3
    # row 0: zero reference, straight, fully compressed
    assert tip[0, 0] * 1e3 == pytest.approx(s0, abs=1e-9)
    assert mag[0] == pytest.approx(0.0, abs=1e-12)
    # step 1 is the ramp: mean delta/3, bend 2 delta/(3R)
    assert tip[1, 0] * 1e3 == pytest.approx(s0 + DELTA / 3, abs=1e-9)
    assert mag[1] == pytest.approx(2 * DELTA / (3 * R), rel=1e-9)
    # k >= 2: constant bend gamma*, direction +120 deg per step, s grows by delta per step
    np.testing.assert_allclose(mag[2:], gamma, rtol=1e-9)
    np.testing.assert_allclose(wrap(np.diff(direction[2:])), 2 * np.pi / 3, atol=1e-9)
    np.testing.assert_allclose(np.diff(tip[2:, 0]) * 1e3, DELTA, atol=1e-9)
    np.testing.assert_allclose(tip[2:, 0] * 1e3, s0 + DELTA * np.arange(1, len(rows) - 1), atol=1e-9)
    # the other sections do not move (no coupling from a distal section)
    np.testing.assert_allclose(q[:, BASE], np.tile(q[0, BASE], (len(q), 1)), atol=1e-12)
    np.testing.assert_allclose(q[:, MIDDLE], np.tile(q[0, MIDDLE], (len(q), 1)), atol=1e-12)


def test_staircase_stops_at_extension_limit(model):
    _, _, sec = tip_geometry(model)
    e_max = (sec.length_max_m - sec.length_min_m) * 1e3  # 110 mm
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), cycles=12))  # 36 steps asked
    k_last = len(rows) - 1
    # hand: the last step k has a mean extension (k-1) delta <= E_max, the next would exceed it
    assert k_last == int(np.floor(e_max / DELTA)) + 1 == 22
    assert (k_last - 1) * DELTA <= e_max < k_last * DELTA
    q = section_q(model, rows)
    assert np.all(q[:, TIP, 0] <= sec.length_max_m + 1e-12)


def test_staircase_direction_cw_reverses_sense(model):
    R, _, _ = tip_geometry(model)
    ccw = heuristic_rows(model, HeuristicOptions(sections=("tip",), cycles=3))
    cw = heuristic_rows(model, HeuristicOptions(sections=("tip",), cycles=3, direction="cw"))
    moved = [int(np.nonzero(cw[k] != cw[k - 1])[0][0]) for k in range(1, 7)]
    assert moved == [6, 8, 7, 6, 8, 7]
    d_ccw = bend(section_q(model, ccw)[:, TIP])[1]
    d_cw = bend(section_q(model, cw)[:, TIP])[1]
    np.testing.assert_allclose(wrap(np.diff(d_ccw[2:])), 2 * np.pi / 3, atol=1e-9)
    np.testing.assert_allclose(wrap(np.diff(d_cw[2:])), -2 * np.pi / 3, atol=1e-9)


def test_staircase_order_option(model):
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), cycles=2, orders={"tip": (8, 6, 7)}))
    moved = [int(np.nonzero(rows[k] != rows[k - 1])[0][0]) for k in range(1, 7)]
    assert moved == [8, 6, 7, 8, 6, 7]
    assert rows[1, 8] == pytest.approx(DELTA)
    with pytest.raises(PlanInputError, match="permutation"):
        heuristic_rows(model, HeuristicOptions(sections=("tip",), orders={"tip": (6, 7, 3)}))


def test_staircase_two_sections_step_simultaneously(model):
    rows = heuristic_rows(model, HeuristicOptions(sections=("middle", "tip"), cycles=10))
    assert len(rows) == 31  # the middle (212 mm range) runs all 30 steps
    for k in range(1, 31):
        changed = np.nonzero(rows[k] != rows[k - 1])[0].tolist()
        expect = [3 + (k - 1) % 3] + ([6 + (k - 1) % 3] if k <= 22 else [])
        assert changed == expect, f"step {k}"
        assert rows[k, 3 + (k - 1) % 3] == pytest.approx(k * DELTA)
    # the tip froze at its extension limit (step 22) while the middle went on
    np.testing.assert_array_equal(rows[23:, 6:], np.tile(rows[22, 6:], (8, 1)))
    assert np.all(rows[:, :3] == 0.0)


def test_extensible_variant_refuses_base(model):
    with pytest.raises(PlanInputError, match="not extensible"):
        heuristic_rows(model, HeuristicOptions(sections=("base",)))


def test_coupling_compensation_default_is_the_papers():
    """Issue 4: "The paper did not compensate; default to the paper's behaviour." (model.md
    7.3 suggests on; the issue decides, and the CLI offers --compensate.)"""
    assert HeuristicOptions().coupling_compensation is False


# --------------------------------------------------------------------------------------
# 3. non-extensible variants


def _preload_s(sec) -> float:
    return sec.calibration.zero_length_m * 1e3 + 0.5 * (sec.length_max_m - sec.length_min_m) * 1e3


def test_clean_variant_constant_bend_60_per_half_step(model):
    R, th, sec = tip_geometry(model)
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), variant="clean", cycles=2))
    assert len(rows) == 1 + 12
    tip = section_q(model, rows)[:, TIP]
    mag, direction = bend(tip)
    assert mag[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(mag[1:], DELTA / R, rtol=1e-9)
    assert direction[1] == pytest.approx(wrap(th[0]), abs=1e-9)  # starts at motor 6's tendon
    np.testing.assert_allclose(wrap(np.diff(direction[1:])), np.pi / 3, atol=1e-9)
    np.testing.assert_allclose(tip[:, 0] * 1e3, _preload_s(sec), atol=1e-9)  # zero-mean: constant s


def test_clean_variant_substeps_and_cw(model):
    R, _, _ = tip_geometry(model)
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), variant="clean", cycles=1,
                                                  clean_substeps=4, direction="cw"))
    assert len(rows) == 1 + 24
    mag, direction = bend(section_q(model, rows)[:, TIP])
    np.testing.assert_allclose(mag[1:], DELTA / R, rtol=1e-9)
    np.testing.assert_allclose(wrap(np.diff(direction[1:])), -np.pi / 12, atol=1e-9)


def test_clean_variant_on_base_keeps_length(model):
    sec = model.robot.sections[BASE]
    rows = heuristic_rows(model, HeuristicOptions(sections=("base",), variant="clean", cycles=1))
    q = section_q(model, rows)
    np.testing.assert_allclose(q[:, BASE, 0], sec.length_min_m, atol=1e-12)
    np.testing.assert_allclose(bend(q[1:, BASE])[0], DELTA / (sec.tendon_radius_m * 1e3), rtol=1e-9)


def test_literal_variant_pull_release_sequence(model):
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), variant="literal", cycles=1))
    # pulled sets: {6}, {6,7}, {7}, {7,8}, {8}
    assert len(rows) == 1 + 5
    pulled = [set(np.nonzero(rows[k, 6:] < rows[0, 6:] - 1e-9)[0] + 6) for k in range(1, 6)]
    assert pulled == [{6}, {6, 7}, {7}, {7, 8}, {8}]


def test_literal_variant_bend_alternates_delta_and_2delta(model):
    """model.md 7.3: literal variant, reference a straight section with zero-mean lengths:
    the bend alternates between delta/R (one tendon pulled) and 2 delta/R (two pulled), the
    direction advances 60 degrees per half-step and the section length does not change."""
    R, th, sec = tip_geometry(model)
    rows = heuristic_rows(model, HeuristicOptions(sections=("tip",), variant="literal", cycles=2))
    tip = section_q(model, rows)[:, TIP]
    mag, direction = bend(tip)
    expected = np.where(np.arange(1, len(rows)) % 2 == 1, DELTA / R, 2 * DELTA / R)
    np.testing.assert_allclose(mag[1:], expected, rtol=1e-9)
    np.testing.assert_allclose(wrap(np.diff(direction[1:])), np.pi / 3, atol=1e-9)
    np.testing.assert_allclose(tip[:, 0] * 1e3, _preload_s(sec), atol=1e-9)


def test_literal_variant_on_base_keeps_base_length(model):
    """The base cannot change length: a non-extensible variant must keep its mean pay-out 0."""
    sec = model.robot.sections[BASE]
    rows = heuristic_rows(model, HeuristicOptions(sections=("base",), variant="literal", cycles=1))
    q = section_q(model, rows)
    np.testing.assert_allclose(q[:, BASE, 0], sec.length_min_m, atol=1e-9)


# --------------------------------------------------------------------------------------
# 4. coupling compensation


def test_compensation_keeps_tip_at_reference(model):
    q_ref = model.q_reference().reshape(3, 3)
    opt = dict(sections=("middle",), cycles=3)
    raw = heuristic_rows(model, HeuristicOptions(**opt, coupling_compensation=False))
    comp = heuristic_rows(model, HeuristicOptions(**opt, coupling_compensation=True))
    q_raw = section_q(model, raw)
    q_comp = section_q(model, comp)
    # compensated: the tip keeps its zero-reference shape at every row
    np.testing.assert_allclose(q_comp[:, TIP], np.tile(q_ref[TIP], (len(comp), 1)), atol=1e-9)
    # ... while the middle does what it did uncompensated (its own pay-out defines its shape)
    np.testing.assert_allclose(q_comp[:, MIDDLE], q_raw[:, MIDDLE], atol=1e-9)
    np.testing.assert_allclose(comp[:, 3:6], raw[:, 3:6], atol=1e-9)
    # the compensation actually moved the tip motors
    assert np.max(np.abs(comp[:, 6:9])) > 1.0
    # uncompensated: the middle's bend and growth disturb the tip
    assert np.max(bend(q_raw[:, TIP])[0]) > 0.1
    assert np.max(np.abs(q_raw[:, TIP, 0] - q_ref[TIP, 0])) > 1e-3


def test_compensation_tip_compensation_equals_hand_c1(model):
    """Hand C1: a tip tendon crosses the middle at the tip's R and angle, so it changes by
    ds_mid - R_tip (b_mid . n_tip,i); compensation adds exactly that to the tip motors."""
    opt = dict(sections=("middle",), cycles=1)
    raw = heuristic_rows(model, HeuristicOptions(**opt, coupling_compensation=False))
    comp = heuristic_rows(model, HeuristicOptions(**opt, coupling_compensation=True))
    qm = section_q(model, raw)[:, MIDDLE]
    sec_t = model.robot.sections[TIP]
    th = np.asarray(sec_t.tendon_angles_rad)
    R_t = sec_t.tendon_radius_m
    s0 = model.robot.sections[MIDDLE].calibration.zero_length_m
    hand = ((qm[:, 0:1] - s0) - R_t * (qm[:, 1:2] * np.cos(th) + qm[:, 2:3] * np.sin(th))) * 1e3
    np.testing.assert_allclose(comp[:, 6:9], hand, atol=1e-9)
