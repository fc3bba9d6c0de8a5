"""The replay of command rows (planner.heuristic.replay) and the plan metrics (planner.core.metrics)
against hand computations and closed forms on synthetic inputs."""

from __future__ import annotations

import numpy as np
import pytest

from planner.core.metrics import (
    compute_metrics,
    explored_area,
    max_strain_rate,
    mean_squared_jerk,
    tip_path_length,
)
from planner.heuristic.replay import replay_rows
from planner.heuristic.sequence import HeuristicOptions, heuristic_rows
from tendril_model import Actuation

DT = 0.1


@pytest.fixture(scope="module")
def act(model):
    return Actuation(model)


def _rows_synthetic() -> np.ndarray:
    rows = np.zeros((5, 9))
    rows[1, 6] = 5.1
    rows[2, [6, 7]] = [5.1, 10.2]
    rows[3, [3, 6, 7, 8]] = [-2.0, 0.0, 10.2, 0.01]   # a motor moving back, a tiny move
    rows[4] = rows[3]                                  # a row equal to the previous one
    return rows


@pytest.mark.parametrize("source", ["synthetic", "heuristic"])
def test_replay_rate_targets_and_times(model, act, source):
    rows = _rows_synthetic() if source == "synthetic" else heuristic_rows(
        model, HeuristicOptions(sections=("middle", "tip"), cycles=2))
    tr = replay_rows(act, rows, DT)
    cpm = np.abs(act.counts_per_m)
    per_step = np.floor(act.rate_limit * DT) - 1.0           # rate limit less one count per step
    # uniform times from 0
    np.testing.assert_allclose(tr.t, DT * np.arange(len(tr.t)), rtol=0, atol=1e-12)
    # every row reached exactly at its knot (bitwise: no drift from integration)
    assert tr.row_knots[0] == 0 and len(tr.row_knots) == len(rows)
    np.testing.assert_array_equal(tr.payout_m[tr.row_knots], rows * 1e-3)
    # never faster than the rate limit less one count per step
    step_counts = np.abs(np.diff(tr.payout_m, axis=0)) * cpm
    assert np.all(step_counts <= per_step + 1e-6)
    assert np.all(step_counts <= act.rate_limit * DT - 1.0 + 1e-6)
    for i in range(1, len(rows)):
        a, b = tr.row_knots[i - 1], tr.row_knots[i]
        d_counts = np.abs(rows[i] - rows[i - 1]) * 1e-3 * cpm
        # the row takes the minimal number of whole steps at that speed (at least one)
        n_hand = max(1, int(np.ceil(np.max(d_counts / per_step) - 1e-9)))
        assert b - a == n_hand, f"row {i}"
        seg = tr.payout_m[a:b + 1]
        for m in range(9):
            # each motor runs monotonically to its own target and stays there
            dif = np.diff(seg[:, m]) * np.sign(rows[i, m] - rows[i - 1, m])
            assert np.all(dif >= -1e-15)
            # at full speed until it arrives (all steps but its last move exactly per_step)
            moving = np.abs(np.diff(seg[:, m])) * cpm[m] > 1e-9
            full = np.abs(np.diff(seg[:, m]))[moving][:-1] * cpm[m]
            np.testing.assert_allclose(full, per_step[m], rtol=1e-9)


def test_replay_refuses_too_short_dt(act):
    with pytest.raises(ValueError, match="too short"):
        replay_rows(act, _rows_synthetic(), 1.0 / 200.0)


# --------------------------------------------------------------------------------------
# metrics


def test_tip_path_length_of_known_polyline():
    P = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 12], [3, 4, 12], [0, 0, 12]], float)
    assert tip_path_length(P) == pytest.approx(5 + 12 + 0 + 5)
    assert tip_path_length(P[:1]) == 0.0


@pytest.mark.parametrize("normal", [(0, 1, 0), (0, 0, 1), (1, 1, 1), (1, 0, 0)])
def test_explored_area_circle(normal):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    # an orthonormal basis of the plane normal to n, built by hand
    a = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    r, N = 0.07, 720
    ang = np.linspace(0, 2 * np.pi, N, endpoint=False)
    rng = np.random.default_rng(1)
    depth = rng.uniform(-0.3, 0.3, N)                      # motion along the entry axis: no area
    pts = np.array([0.2, -0.5, 0.8]) + r * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v) + depth[:, None] * n
    pts = np.vstack([pts, pts[:100] * 0 + np.array([0.2, -0.5, 0.8])])  # interior points
    area = explored_area(pts, np.asarray(normal, float) * 3.0)
    polygon = 0.5 * N * r**2 * np.sin(2 * np.pi / N)       # regular N-gon inscribed in the circle
    assert area == pytest.approx(polygon, rel=1e-9)
    assert area == pytest.approx(np.pi * r**2, rel=1e-4)


def test_explored_area_degenerate():
    line = np.column_stack([np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)])
    assert explored_area(line, np.array([0, 0, 1.0])) == 0.0
    assert explored_area(line[:2], np.array([0, 0, 1.0])) == 0.0


def test_mean_squared_jerk_of_cubic():
    t = np.arange(41) * 0.1
    a, b, c = 0.3, -0.2, 0.05
    tip = np.column_stack([a * t**3 + 0.1 * t**2, b * t**3 - t, c * t**3 + 2.0])
    # jerk is constant (6a, 6b, 6c): mean squared jerk = 36 (a^2 + b^2 + c^2)
    assert mean_squared_jerk(t, tip) == pytest.approx(36 * (a * a + b * b + c * c), rel=1e-6)
    # a quadratic has no jerk
    quad = np.column_stack([t**2, 0.5 * t**2, np.zeros_like(t)])
    assert mean_squared_jerk(t, quad) == pytest.approx(0.0, abs=1e-9)


def test_mean_squared_jerk_dense_knots():
    """Knots 10x denser than the resampling step: resampled points are knots, still exact."""
    t = np.arange(401) * 0.01
    tip = np.column_stack([0.3 * t**3, np.zeros_like(t), np.zeros_like(t)])
    assert mean_squared_jerk(t, tip) == pytest.approx(36 * 0.09, rel=1e-4)


def test_max_strain_rate_of_exponential_growth():
    t = np.linspace(0.0, 20.0, 201)
    rates = np.array([0.0, 0.01, -0.005, 0.002, 0.03, -0.045, 0.0, 0.001, 0.02])
    L0 = np.linspace(0.6, 1.0, 9)
    L = L0 * np.exp(np.outer(t, rates))
    assert max_strain_rate(t, L) == pytest.approx(0.045, rel=1e-9)
    assert max_strain_rate(t[:1], L[:1]) == 0.0


def test_compute_metrics_keys_and_pass_through():
    t = np.arange(41) * 0.1
    tip = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    L = np.ones((41, 9))
    m = compute_metrics(t, tip, L, np.full(41, 0.02), np.array([0, 1.0, 0]), True, 1.5, 0.25)
    assert set(m) == {"solve_time_s", "min_clearance_m", "collision_free", "tip_path_length_m",
                      "mean_squared_jerk", "max_strain_rate_per_s", "attached", "time_to_contact_s",
                      "explored_area_m2"}
    assert m["min_clearance_m"] == pytest.approx(0.02) and m["collision_free"] is True
    assert m["tip_path_length_m"] == pytest.approx(4.0)
    assert m["attached"] is True and m["time_to_contact_s"] == 1.5 and m["solve_time_s"] == 0.25
    clear = np.full(41, 0.02)
    clear[7] = 0.0                                             # touching is not collision-free
    m = compute_metrics(t, tip, L, clear, np.array([0, 1.0, 0]), False, None, 0.0)
    assert m["collision_free"] is False and m["time_to_contact_s"] is None
