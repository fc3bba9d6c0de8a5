"""Mesh helpers: reading mesh files, connected components, thin-cylinder feature detection
and convex pieces.  All lengths in metres, world frame unless said otherwise."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # trimesh is imported where a mesh file is read (it costs ~1 s)
    import trimesh

from .errors import SceneInputError
from .features import FEATURE_DIAMETER_RANGE_M, FEATURE_MIN_ASPECT, detect_bar

MESH_EXTENSIONS = (".stl", ".obj", ".ply", ".glb", ".gltf")



#: Key of our own object metadata in glTF mesh ``extras`` (written by scenes.export).
EXTRAS_KEY = "tendril"


def read_mesh_file(path: Path, factor: float, source: str | None = None) -> list[tuple[str, trimesh.Trimesh, dict]]:
    """Read a mesh file; return ``(name, mesh, extras)`` triples in the file's world frame,
    scaled by ``factor`` (file units -> metres).  Multi-geometry files (GLB/GLTF) are flattened
    through the scene graph and OBJ files split by their ``o``/``g`` names; names are the node
    (object, group) names, ``extras`` our glTF metadata of that mesh ({} when absent, lengths
    still in file units).  Raises SceneInputError for unreadable, empty or non-finite meshes."""
    import trimesh  # lazy: see the imports

    src = source or str(path)
    if not path.is_file():
        raise SceneInputError(src, "file", f"mesh file not found: {path}")
    kw = {"split_objects": True, "split_groups": True, "group_material": False} if path.suffix.lower() == ".obj" else {}
    try:
        loaded = trimesh.load(str(path), process=False, **kw)
    except Exception as exc:  # noqa: BLE001 - any loader failure is bad input
        raise SceneInputError(src, "file", f"could not read mesh ({type(exc).__name__}: {exc})") from exc
    parts: list[tuple[str, trimesh.Trimesh, dict]] = []
    if isinstance(loaded, trimesh.Scene):
        for node in sorted(loaded.graph.nodes_geometry):
            T, gname = loaded.graph[node]
            g = loaded.geometry[gname]
            if not isinstance(g, trimesh.Trimesh):
                continue
            m = g.copy()
            m.apply_transform(T)
            ex = g.metadata.get(EXTRAS_KEY) if isinstance(g.metadata, dict) else None
            parts.append((str(node), m, ex if isinstance(ex, dict) else {}))
    elif isinstance(loaded, trimesh.Trimesh):
        parts.append((path.stem, loaded, {}))
    else:
        raise SceneInputError(src, "file", "expected a triangle mesh")
    out = []
    for name, m, ex in parts:
        v = np.asarray(m.vertices, dtype=float)
        if not np.all(np.isfinite(v)):
            raise SceneInputError(src, "vertices", f"mesh '{name}' has NaN/inf vertices; expected finite numbers")
        if len(m.faces) == 0:
            continue
        m = trimesh.Trimesh(vertices=v * factor, faces=np.asarray(m.faces), process=True)
        if len(m.faces):
            out.append((name, m, ex))
    if not out:
        raise SceneInputError(src, "faces", "mesh is empty; expected at least one triangle")
    return out


def components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Connected components (face adjacency), in a deterministic order (by bounds).  A mesh
    of one body is returned as is (no copy)."""
    if mesh.body_count == 1:
        return [mesh]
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
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
    """The longest hookable bar of ``mesh`` by cylinder fit (:func:`scenes.features.detect_bar`):
    ``(diameter_m, axis, p0, p1)`` (world frame) or None."""
    f = detect_bar(mesh, diameter_range, min_aspect)
    return None if f is None else (f.diameter_m, f.axis, f.p0, f.p1)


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
        import trimesh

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
    m: trimesh.Trimesh, max_depth: int = 5, tol: float = 0.05, max_pieces: int = 64, known_convex: bool = False
) -> list[trimesh.Trimesh]:
    """Approximate convex decomposition of one connected component (world frame).

    A convex component (``is_convex``: watertight, one body, every edge convex) is its own
    single piece (a copy: the same solid as its hull, without a hull computation, which takes
    ~10 ms for a finely tessellated bar); one that is nearly convex becomes its convex hull.
    Otherwise, if it is
    watertight, it is cut recursively in half across its longest AABB extent (closed planar
    splits with manifold3d) until every piece's hull volume is within
    ``tol`` of the piece volume or ``max_depth`` is reached; each piece becomes its hull.  Hulls
    contain their pieces, so the result errs on the safe side (never smaller than the mesh).
    A non-watertight component becomes its single convex hull. ``known_convex``: the caller
    knows the component is convex (a primitive of our own export, by its glTF extras), which
    skips the convexity test (~4 ms per component: half the load of an exported rack).
    """
    if known_convex or m.is_convex:
        return [type(m)(vertices=np.array(m.vertices, float), faces=np.array(m.faces), process=False)]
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
