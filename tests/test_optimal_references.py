"""The loop reference's bend-angle inversion (planner.optimal.references.bend_for_amplitude)
fills its angle table only as far as each knot needs; the answer must be the whole table's,
computed here the plain way, on random configurations and amplitudes (some past the limit)."""

import numpy as np
import pytest

from planner.optimal.references import BEND_TABLE_ANGLES, bend_for_amplitude
from tendril_model import TendrilModel, load_default_robot


def _whole_table(model, Q, bend_sections, amplitude):
    gmax = min(model.robot.sections[j].bend_max_rad for j in bend_sections)
    grid = np.linspace(0.0, gmax, BEND_TABLE_ANGLES)
    K = len(Q)
    trial = np.repeat(Q[None, :, :], len(grid), axis=0).reshape(-1, 9).copy()
    for j in bend_sections:
        trial[:, 3 * j + 1] = np.repeat(grid, K)
        trial[:, 3 * j + 2] = 0.0
    p = model.evaluate(model.tip_pose, trial)[0].reshape(len(grid), K, 3)
    lateral = np.linalg.norm((p - p[0][None])[:, :, :2], axis=2)
    out = np.empty(K)
    for k in range(K):
        lat = np.maximum.accumulate(lateral[:, k])
        out[k] = np.interp(amplitude[k], lat, grid) if amplitude[k] < lat[-1] else gmax
    return out


@pytest.mark.parametrize("sections", [[2], [1, 2]])
def test_bend_inversion_equals_the_whole_table(sections) -> None:
    model = TendrilModel(load_default_robot())
    rng = np.random.default_rng(11)
    K = 40
    Q = np.repeat(model.q_reference()[None], K, axis=0)
    Q[:, [3, 6]] += rng.uniform(0.0, 0.1, (K, 2))                 # section lengths, m
    Q[:, [4, 5, 7, 8]] = rng.uniform(-0.3, 0.3, (K, 4))           # bends, rad
    amplitude = rng.uniform(0.0, 0.6, K)                          # m; the largest are out of reach
    got = bend_for_amplitude(model, Q, sections, amplitude)
    want = _whole_table(model, Q, sections, amplitude)
    np.testing.assert_array_equal(got, want)
    gmax = min(model.robot.sections[j].bend_max_rad for j in sections)
    assert (got == gmax).any() and (got < gmax).any()             # both branches exercised
