"""The report's display decimation (planner/output/report.py) groups vertices and faces as
np.unique(axis=0) does: the same vertices, in the same order, and the same faces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from planner.output.report import decimate_vertex_clustering


def _reference(vertices, faces, cell):
    keys = np.floor(vertices / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    new_v = np.zeros((len(counts), 3))
    np.add.at(new_v, inverse, vertices)
    new_v /= counts[:, None]
    f = inverse[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    if len(f):
        _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
        f = f[np.sort(first)]
    return new_v, f


@pytest.mark.parametrize("cell", [0.003, 0.02, 0.1, 0.5])
def test_same_as_np_unique(cell):
    rng = np.random.default_rng(7)
    m = trimesh.util.concatenate([trimesh.creation.icosphere(subdivisions=3).apply_translation([-0.4, 0.1, 0]),
                                  trimesh.creation.capsule(height=0.5, radius=0.05, count=[24, 24])])
    v = m.vertices + rng.normal(scale=1e-3, size=m.vertices.shape)
    f = np.asarray(m.faces)
    f = np.vstack([f, f[:50, ::-1], f[:20]])  # duplicate faces, some reversed
    got, want = decimate_vertex_clustering(v, f, cell), _reference(v, f, cell)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert len(got[1]) < len(f)
