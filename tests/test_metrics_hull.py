"""explored_area_m2's convex hull (numpy, planner/core/metrics.py) against scipy's Qhull."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from planner.core.metrics import convex_hull_area


def test_hull_area_matches_qhull():
    rng = np.random.default_rng(0)
    for n in (3, 4, 10, 100, 700):
        uv = rng.normal(size=(n, 2)) * 0.03
        assert convex_hull_area(uv) == pytest.approx(ConvexHull(uv).volume, rel=1e-12)


def test_hull_area_degenerate_and_square():
    assert convex_hull_area(np.zeros((0, 2))) == 0.0
    assert convex_hull_area(np.array([[0.0, 0.0], [1.0, 1.0]])) == 0.0
    assert convex_hull_area(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [1.0, 1.0]])) == 0.0
    square = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5], [0.5, 0.0]], dtype=float)
    assert convex_hull_area(square) == 1.0
