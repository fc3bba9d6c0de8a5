"""Mesh helpers: reading mesh files, connected components, thin-cylinder feature detection
and convex pieces.  All lengths in metres, world frame unless said otherwise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .errors import SceneInputError

MESH_EXTENSIONS = (".stl", ".obj", ".ply", ".glb", ".gltf")

#: Diameter range (metres) of cylindrical components / primitives tagged attachable.  The
#: nominal attachable bars are 8-30 mm; the upper bound is 80 mm so that the 72 mm vertical
#: bars of MotionBenchMaker's table_bars come out as features too.
FEATURE_DIAMETER_RANGE_M = (0.008, 0.030)
#: Minimum length / diameter ratio for a cylinder to count as a bar.
FEATURE_MIN_ASPECT = 5.0


def read_mesh_file(path: Path, factor: float, source: str | None = None) -> list[tuple[str, trimesh.Trimesh]]:
    """Read a mesh file; return ``(name, mesh)`` pairs in the file's world frame, scaled by
    ``factor`` (file units -> metres).  Multi-geometry files (GLB/GLTF) are flattened through
    the scene graph; names are the node names.  Raises SceneInputError for unreadable, empty or
    non-finite meshes."""
    src = source or str(path)
    if not path.is_file():
        raise SceneInputError(src, "file", f"mesh file not found: {path}")
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # noqa: BLE001 - any loader failure is bad input
        raise SceneInputError(src, "file", f"could not read mesh ({type(exc).__name__}: {exc})") from exc
    parts: list[tuple[str, trimesh.Trimesh]] = []
    if isinstance(loaded, trimesh.Scene):
        for node in sorted(loaded.graph.nodes_geometry):
            T, gname = loaded.graph[node]
            g = loaded.geometry[gname]
            if not isinstance(g, trimesh.Trimesh):
                continue
            m = g.copy()
            m.apply_transform(T)
            parts.append((str(node), m))
    elif isinstance(loaded, trimesh.Trimesh):
        parts.append((path.stem, loaded))
    else:
        raise SceneInputError(src, "file", "expected a triangle mesh")
    out = []
    for name, m in parts:
        v = np.asarray(m.vertices, dtype=float)
        if not np.all(np.isfinite(v)):
            raise SceneInputError(src, "vertices", f"mesh '{name}' has NaN/inf vertices; expected finite numbers")
        if len(m.faces) == 0:
            continue
        m = trimesh.Trimesh(vertices=v * factor, faces=np.asarray(m.faces), process=True)
        if len(m.faces):
            out.append((name, m))
    if not out:
        raise SceneInputError(src, "faces", "mesh is empty; expected at least one triangle")
    return out


def components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Connected components (face adjacency), in a deterministic order (by bounds)."""
    comps = mesh.split(only_watertight=False)
    if len(comps) == 0:
        comps = [mesh]
    keys = [tuple(np.round(c.bounds.ravel(), 9)) + (len(c.faces),) for c in comps]
    order = sorted(range(len(comps)), key=lambda i: keys[i])
    return [comps[i] for i in order]


def detect_cylinder_feature(
    mesh: trimesh.Trimesh,
    diameter_range: tuple[float, float] = FEATURE_DIAMETER_RANGE_M,
    min_aspect: float = FEATURE_MIN_ASPECT,
    rel_tol: float = 0.08,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
    """Detect a long thin cylinder: PCA axis, cross-section radius check.

    Returns ``(diameter_m, axis, p0, p1)`` (world frame) or None.  The component qualifies when
    its vertices' distances to the principal axis are nearly constant (within ``rel_tol``
    relative, i.e. a round cross-section, not a square one), its diameter lies in
    ``diameter_range`` and length / diameter >= ``min_aspect``.
    """
    v = np.asarray(mesh.vertices, dtype=float)
    if len(v) < 6:
        return None
    c = v.mean(axis=0)
    _, _, vt = np.linalg.svd(v - c, full_matrices=False)
    ax = vt[0]
    s = (v - c) @ ax
    radial = np.linalg.norm((v - c) - np.outer(s, ax), axis=1)
    # vertices on the end-cap centres (if any) have radial ~ 0: ignore them
    rim = radial[radial > 0.2 * radial.max()] if radial.max() > 0 else radial
    if len(rim) < 6:
        return None
    r = float(np.median(rim))
    if r <= 0 or (rim.max() - rim.min()) > rel_tol * r * 2:
        return None
    d = 2 * r
    length = float(s.max() - s.min())
    if not (diameter_range[0] <= d <= diameter_range[1]) or length < min_aspect * d:
        return None
    # canonical axis direction: largest |component| positive
    k = int(np.argmax(np.abs(ax)))
    if ax[k] < 0:
        ax = -ax
        s = -s
    p0 = c + s.min() * ax
    p1 = c + s.max() * ax
    return d, ax, p0, p1


def _is_convex_enough(m: trimesh.Trimesh, tol: float = 0.02) -> bool:
    if m.is_convex:
        return True
    try:
        hv = m.convex_hull.volume
        return m.is_watertight and hv > 0 and abs(hv - m.volume) <= tol * hv
    except Exception:  # noqa: BLE001
        return False


def _split_by_plane(m: trimesh.Trimesh, normal: np.ndarray, offset: float) -> list[trimesh.Trimesh]:
    """Split a watertight mesh by the plane normal . x = offset into two closed halves
    (manifold3d ``split_by_plane``).  Returns [] on failure."""
    try:
        import manifold3d

        mm = manifold3d.Manifold(
            manifold3d.Mesh(
                vert_properties=np.asarray(m.vertices, dtype=np.float32),
                tri_verts=np.asarray(m.faces, dtype=np.uint32),
            )
        )
        out = []
        for h in mm.split_by_plane(tuple(float(v) for v in normal), offset):
            mesh = h.to_mesh()
            if len(mesh.tri_verts) == 0:
                return []
            out.append(trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts)))
        return out
    except Exception:  # noqa: BLE001
        return []


def convex_pieces(
    m: trimesh.Trimesh, max_depth: int = 5, tol: float = 0.05, max_pieces: int = 64
) -> list[trimesh.Trimesh]:
    """Approximate convex decomposition of one connected component (world frame).

    A component that is (nearly) convex becomes its convex hull.  Otherwise, if it is
    watertight, it is cut recursively in half across its longest AABB extent (closed planar
    splits with manifold3d) until every piece's hull volume is within
    ``tol`` of the piece volume or ``max_depth`` is reached; each piece becomes its hull.  Hulls
    contain their pieces, so the result errs on the safe side (never smaller than the mesh).
    A non-watertight component becomes its single convex hull.
    """
    if _is_convex_enough(m) or not m.is_watertight:
        return [m.convex_hull]
    out: list[trimesh.Trimesh] = []

    def rec(piece: trimesh.Trimesh, depth: int) -> None:
        if len(out) >= max_pieces or depth >= max_depth or _is_convex_enough(piece, tol):
            out.append(piece.convex_hull)
            return
        lo, hi = piece.bounds
        k = int(np.argmax(hi - lo))
        n = np.zeros(3)
        n[k] = 1.0
        origin = 0.5 * (lo + hi)
        halves = _split_by_plane(piece, n, float(origin[k]))
        if len(halves) != 2:
            out.append(piece.convex_hull)
            return
        for h in halves:
            rec(h, depth + 1)

    rec(m, 0)
    return out
