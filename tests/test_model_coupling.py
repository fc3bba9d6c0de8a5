"""Tendon coupling across sections (model.md section 6)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from conftest import random_q

from tendril_model import TendrilModel

# model.md section 6: a 30 deg base bend, every tendon assumed at 6 mm inside the base.
NOTE_BASE = np.array([-3.14, 1.57, 1.57])
NOTE_MID = np.array([-2.41, 2.95, -0.55])
NOTE_TIP = np.array([-0.55, 2.95, -2.41])


def test_M_block_lower_triangular(model: TendrilModel) -> None:
    M = model.M
    assert M.shape == (9, 9)
    for j in range(3):
        for k in range(3):
            block = M[3 * j:3 * j + 3, 3 * k:3 * k + 3]
            if k > j:
                assert np.all(block == 0.0), (j, k)
            else:
                # tendon (j, i) crosses section k at its own radius R_j and angle theta_ji
                sec = model.robot.sections[j]
                th = np.asarray(sec.tendon_angles_rad)
                np.testing.assert_allclose(block[:, 0], 1.0)
                np.testing.assert_allclose(block[:, 1:], -sec.tendon_radius_m * np.column_stack(
                    [np.cos(th), np.sin(th)]), rtol=1e-15)
        assert abs(np.linalg.det(M[3 * j:3 * j + 3, 3 * j:3 * j + 3])) > 1e-6
    # and M is the derivative of tendon_lengths (default gains)
    L0 = np.asarray(model.tendon_lengths(np.zeros(9))).ravel()
    G = np.column_stack([np.asarray(model.tendon_lengths(e)).ravel() - L0 for e in np.eye(9)])
    np.testing.assert_allclose(G, M, rtol=1e-14, atol=1e-16)


@pytest.mark.parametrize("section", [0, 1, 2])
def test_decoupled_change_moves_only_that_section(model: TendrilModel, section: int) -> None:
    rng = np.random.default_rng(section)
    for q in random_q(model, rng, 5, bend_scale=0.8):
        dq = np.array([0.0 if section == 0 else 0.02, 0.15, -0.1])
        dL = model.decoupled_tendon_change(q, section, dq)
        # proximal sections' tendons do not move
        np.testing.assert_allclose(dL[:3 * section], 0.0, atol=1e-16)
        L = np.asarray(model.tendon_lengths(q)).ravel()
        q_new = np.asarray(model.q_from_lengths(L + dL)).ravel()
        expected = q.copy()
        expected[3 * section:3 * section + 3] += dq
        np.testing.assert_allclose(q_new, expected, rtol=0, atol=1e-12)
        # without compensation (only the section's own tendons) the distal sections move
        dL_naive = np.zeros(9)
        dL_naive[3 * section:3 * section + 3] = dL[3 * section:3 * section + 3]
        q_naive = np.asarray(model.q_from_lengths(L + dL_naive)).ravel()
        if section < 2:
            assert np.max(np.abs(q_naive[3 * section + 3:] - q[3 * section + 3:])) > 1e-3


def test_decoupled_change_is_independent_of_q(model: TendrilModel) -> None:
    """C1 is affine in q, so the compensation depends only on dq (up to rounding)."""
    dq = np.array([0.01, 0.2, 0.05])
    a, b = random_q(model, np.random.default_rng(4), 2)
    np.testing.assert_allclose(model.decoupled_tendon_change(a, 1, dq),
                               model.decoupled_tendon_change(b, 1, dq), atol=1e-15)


def thirty_degree_base_bend(m: TendrilModel) -> np.ndarray:
    q = m.q_reference()
    return m.decoupled_tendon_change(q, 0, np.array([0.0, np.radians(30.0), 0.0])) * 1e3  # mm


def test_note_numbers_with_every_tendon_at_6mm(make_model: Callable) -> None:
    """The note's numbers assume every tendon at 6 mm inside the base: build such a robot
    (middle/tip tendons at 6 mm, so their spacers must be 14 mm for the file to validate).
    The numbers come from a bend toward +x (b = (+30 deg, 0)): tendon 1 at 0 deg shortens."""

    def six_mm(doc: dict[str, Any]) -> None:
        for sec in doc["sections"]:
            sec["tendon_radius_mm"] = 6.0
            sec["spacer_diameter_mm"] = 14.0

    dL = thirty_degree_base_bend(make_model(six_mm))
    np.testing.assert_allclose(dL[0:3], NOTE_BASE, atol=0.005)
    np.testing.assert_allclose(dL[3:6], NOTE_MID, atol=0.005)
    np.testing.assert_allclose(dL[6:9], NOTE_TIP, atol=0.005)


def test_note_numbers_with_model_routing(model: TendrilModel) -> None:
    """The model routes each tendon at its own section's radius inside the base (as the
    reference vectors do; model.md section 8 'R_jk: the owning section's R'), so the middle
    and tip changes are the note's numbers scaled by 3.5/6 and 3.25/6."""
    dL = thirty_degree_base_bend(model)
    np.testing.assert_allclose(dL[0:3], NOTE_BASE, atol=0.005)
    np.testing.assert_allclose(dL[3:6], NOTE_MID * 3.5 / 6.0, atol=0.005 * 3.5 / 6.0)
    np.testing.assert_allclose(dL[6:9], NOTE_TIP * 3.25 / 6.0, atol=0.005 * 3.25 / 6.0)
    # the opposite bend direction would flip every sign
    q = model.q_reference()
    dL_neg = model.decoupled_tendon_change(q, 0, np.array([0.0, -np.radians(30.0), 0.0])) * 1e3
    assert np.sign(dL_neg[0]) == 1.0
