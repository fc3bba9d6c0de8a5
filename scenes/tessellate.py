"""Triangle meshes of primitives for pictures (the report, the PNG plots) without trimesh.

Importing trimesh costs about a second (it pulls in scipy.spatial), which is most of a short
``tendril plan`` in a scene of primitives. These functions build the same meshes that
``trimesh.creation.box``, ``cylinder`` and ``capsule`` do (same vertices, same faces, in the
same order; tests/test_scene_tessellate.py compares them), from numpy alone. Metres, the
frame of the 4x4 ``transform`` (world for scene objects).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: trimesh's merge tolerance (``trimesh.tol.merge``), m: vertices closer than this are one.
MERGE_TOL = 1e-8
_MERGE_DIGITS = 8  # trimesh.util.decimal_to_digits(MERGE_TOL)

# trimesh's unit cube (``trimesh.resources`` "box" data), centred at 0.5
_BOX_VERTICES = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, 1, 1], [1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]],
                         dtype=np.float64)
_BOX_FACES = np.array([[1, 3, 0], [4, 1, 0], [0, 3, 2], [2, 4, 0], [1, 7, 3], [5, 1, 4], [5, 7, 1], [3, 7, 2],
                       [6, 4, 2], [2, 7, 6], [6, 5, 4], [7, 5, 6]], dtype=np.int64)


@dataclass
class TriangleMesh:
    """A triangle mesh: ``vertices`` (V, 3) float, m; ``faces`` (F, 3) vertex indices. Has the
    attributes of ``trimesh.Trimesh`` that the pictures read (vertices, faces, triangles, bounds)."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) corner coordinates, m."""
        return self.vertices[self.faces]

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds, m."""
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def copy(self) -> TriangleMesh:
        return TriangleMesh(self.vertices.copy(), self.faces.copy())


def as_trimesh(mesh):  # noqa: ANN201 - trimesh.Trimesh, imported lazily
    """``mesh`` as a ``trimesh.Trimesh`` (a :class:`~scenes.tessellate.TriangleMesh` becomes
    one with the same vertices and faces, unprocessed)."""
    import trimesh  # lazy: a mesh library is only needed where a trimesh is asked for

    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    return trimesh.Trimesh(vertices=np.array(mesh.vertices, float), faces=np.array(mesh.faces), process=False)


def transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``points`` (N, 3) through the 4x4 homogeneous ``matrix`` (the arithmetic of trimesh's)."""
    points = np.asarray(points, dtype=np.float64)
    matrix = np.asarray(matrix, dtype=np.float64)
    if len(points) == 0 or np.abs(matrix - np.eye(4)).max() < 1e-8:
        return np.ascontiguousarray(points.copy())
    stack = np.column_stack((points, np.ones(len(points))))
    return np.dot(matrix, stack.T).T[:, :3]


def _flips_winding(matrix: np.ndarray) -> bool:
    return bool(np.linalg.det(np.asarray(matrix, dtype=np.float64)[:3, :3]) < 0.0)


def row_groups(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(order, start): a stable lexicographic sort of the integer ``rows`` (N, k), and where
    each run of equal rows starts in it (bool (N,)): the grouping np.unique(axis=0) computes,
    without its structured-array sort (several times slower)."""
    order = np.lexsort(rows.T[::-1])
    s = rows[order]
    start = np.ones(len(s), dtype=bool)
    start[1:] = (s[1:] != s[:-1]).any(axis=1)
    return order, start


def merge_vertices(vertices: np.ndarray, faces: np.ndarray) -> TriangleMesh:
    """Merge vertices equal to :data:`MERGE_TOL` (first occurrence kept, order kept), as
    trimesh does when it builds a mesh with ``process=True``; unreferenced vertices dropped."""
    referenced = np.zeros(len(vertices), dtype=bool)
    referenced[faces] = True
    rows = (vertices * (10 ** _MERGE_DIGITS)).round().astype(np.int64)[referenced]
    # ``first`` the first occurrence of each distinct row, ``inverse`` each row's group
    # (groups in sorted order; only the grouping matters below)
    o, new = row_groups(rows)
    inverse = np.empty(len(rows), dtype=np.int64)
    inverse[o] = np.cumsum(new) - 1
    first = o[new]
    order = np.argsort(first, kind="stable")      # unique rows in order of first occurrence
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    full = np.zeros(len(vertices), dtype=np.int64)
    full[referenced] = rank[inverse.ravel()]
    mask = np.nonzero(referenced)[0][first[order]]
    return TriangleMesh(vertices[mask], full[faces])


def revolve(linestring: np.ndarray, sections: int, transform: np.ndarray | None = None) -> TriangleMesh:
    """A full revolution of the 2-D ``linestring`` (radius, height) about z in ``sections``
    wedges (``trimesh.creation.revolve`` with its defaults), vertices merged."""
    linestring = np.asarray(linestring, dtype=np.float64)
    theta = np.linspace(0, np.pi * 2.0, sections + 1)
    points = np.column_stack((np.cos(theta), np.sin(theta)))
    per = len(linestring)
    radius, height = linestring[:, 0], linestring[:, 1]
    vertices = np.column_stack((np.tile(points, (1, per)).reshape((-1, 2))
                                * np.tile(radius, len(points)).reshape((-1, 1)), np.tile(height, len(points))))
    vertices = vertices[:-per]                   # the closing slice repeats the first
    slices = len(theta) - 1
    quad = np.array([0, per, 1, 1, per, per + 1])
    single = np.tile(quad, per - 1).reshape((-1, 3))
    single += np.tile(np.arange(per - 1), (2, 1)).T.reshape((-1, 1))
    tri = vertices[single]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2.0
    single = single[area > MERGE_TOL]            # drop the zero-area triangles at the poles
    offset = np.tile(np.arange(slices) * per, (len(single), 1)).T.reshape((-1, 1))
    faces = (np.tile(single.ravel(), slices).reshape((-1, 3)) + offset) % len(vertices)
    if transform is not None:
        vertices = transform_points(vertices, transform)
        if _flips_winding(transform):
            faces = np.ascontiguousarray(np.fliplr(faces))
    return merge_vertices(vertices, faces)


def box(extents: np.ndarray, transform: np.ndarray | None = None) -> TriangleMesh:
    """A box of full side lengths ``extents`` (3,), m, centred at the frame's origin."""
    vertices = (_BOX_VERTICES - 0.5) * np.asarray(extents, dtype=np.float64)
    return apply_transform(TriangleMesh(vertices, _BOX_FACES.copy()), transform)


def cylinder(radius: float, height: float, sections: int, transform: np.ndarray | None = None) -> TriangleMesh:
    """A closed cylinder along z, centred at the origin (radius and height in m)."""
    half = abs(float(height)) / 2.0
    return revolve(np.array([[0, -half], [radius, -half], [radius, half], [0, half]], dtype=np.float64),
                   sections, transform)


def capsule(height: float, radius: float, count: tuple[int, int], transform: np.ndarray | None = None
            ) -> TriangleMesh:
    """A capsule along z: cylinder part ``height`` (m, centred at the origin), caps of
    ``radius`` (m); ``count`` = (latitude, longitude) sections, rounded up to even."""
    n = np.array(count, dtype=np.int64)
    n += np.mod(n, 2)
    height, radius = abs(float(height)), abs(float(radius))
    theta = np.concatenate((np.linspace(-np.pi / 2.0, 0.0, n[0] // 2 + 1),
                            np.linspace(0.0, np.pi / 2.0, n[0] // 2 + 1)))
    line = np.column_stack((np.cos(theta), np.sin(theta))) * radius
    half = len(line) // 2
    line[:half][:, 1] -= height / 2.0
    line[half:][:, 1] += height / 2.0
    return apply_transform(revolve(line, int(n[1])), transform)  # merged first, then placed (as trimesh)


def apply_transform(mesh: TriangleMesh, transform: np.ndarray | None) -> TriangleMesh:
    """``mesh`` moved by the 4x4 ``transform`` (faces reversed if it mirrors), a new mesh."""
    if transform is None:
        return mesh.copy()
    faces = mesh.faces.copy()
    if _flips_winding(transform):
        faces = np.ascontiguousarray(np.fliplr(faces))
    return TriangleMesh(transform_points(mesh.vertices, transform), faces)
