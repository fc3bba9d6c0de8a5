"""Mesh helpers: reading mesh files, connected components, thin-cylinder feature detection
and convex pieces.  All lengths in metres, world frame unless said otherwise."""

from __future__ import annotations

import json
import struct
from collections.abc import Collection
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # trimesh is imported where a mesh file is read (it costs ~1 s)
    import trimesh

from .errors import SceneInputError
from .features import FEATURE_DIAMETER_RANGE_M, FEATURE_MIN_ASPECT, detect_bar
from .tessellate import TriangleMesh, as_trimesh, merge_vertices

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


_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942
_INDEX_TYPES = {5121: "<u1", 5123: "<u2", 5125: "<u4"}


def read_own_glb(path: Path, factor: float, shapes: Collection[str], source: str | None = None
                 ) -> list[tuple[str, TriangleMesh, dict]] | None:
    """:func:`read_mesh_file` of a GLB as our export writes it (``scenes.export``), without
    trimesh (whose import, with scipy.spatial, and processing cost about a second): a flat
    list of named nodes without transforms, one triangle primitive each (float32 positions,
    indices), every mesh with our extras of a shape in ``shapes`` and one connected body.
    The same parts, in the same (sorted) order, the vertices merged as trimesh merges them
    (:func:`scenes.tessellate.merge_vertices`), as :class:`~scenes.tessellate.TriangleMesh`.
    None when the file is anything else (then :func:`read_mesh_file` reads it)."""
    src = source or str(path)
    try:
        data = path.read_bytes()
        if len(data) < 20 or data[:4] != b"glTF" or struct.unpack_from("<II", data, 4) != (2, len(data)):
            return None
        chunks: dict[int, bytes] = {}
        off = 12
        while off + 8 <= len(data):
            n, kind = struct.unpack_from("<II", data, off)
            chunks.setdefault(kind, data[off + 8:off + 8 + n])
            off += 8 + n
        doc = json.loads(chunks[_GLB_JSON])
        blob = chunks[_GLB_BIN]
        if doc.get("extensionsRequired") or doc.get("extensionsUsed") or len(doc.get("buffers", [])) != 1 \
                or "uri" in doc["buffers"][0]:
            return None
        nodes, meshes, acc, views = doc["nodes"], doc["meshes"], doc["accessors"], doc["bufferViews"]
        if sorted(doc["scenes"][doc.get("scene", 0)]["nodes"]) != list(range(len(nodes))):
            return None

        def array(i: int, dtype: str, width: int) -> np.ndarray | None:
            a = acc[i]
            bv = views[a["bufferView"]]
            size = np.dtype(dtype).itemsize * width
            if a.get("sparse") or a.get("normalized") or bv.get("byteStride", size) != size or bv.get("buffer", 0):
                return None
            start = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
            if start + a["count"] * size > bv.get("byteOffset", 0) + bv["byteLength"]:
                return None
            return np.frombuffer(blob, dtype=dtype, count=a["count"] * width, offset=start).reshape(-1, width)

        parts = []
        for node in nodes:
            if set(node) != {"name", "mesh"}:
                return None
            mesh = meshes[node["mesh"]]
            ex = (mesh.get("extras") or {}).get(EXTRAS_KEY)
            if not isinstance(ex, dict) or ex.get("shape") not in shapes or len(mesh["primitives"]) != 1:
                return None
            prim = mesh["primitives"][0]
            if set(prim) - {"attributes", "indices", "mode"} or prim.get("mode", 4) != 4 \
                    or set(prim["attributes"]) != {"POSITION"} or "indices" not in prim:
                return None
            pa, ia = acc[prim["attributes"]["POSITION"]], acc[prim["indices"]]
            if (pa["componentType"], pa["type"]) != (5126, "VEC3") or ia["type"] != "SCALAR" \
                    or ia["componentType"] not in _INDEX_TYPES or ia["count"] % 3:
                return None
            v = array(prim["attributes"]["POSITION"], "<f4", 3)
            f = array(prim["indices"], _INDEX_TYPES[ia["componentType"]], 1)
            f = None if f is None else f.reshape(-1, 3)
            if v is None or f is None or (len(f) and int(f.max()) >= len(v)):
                return None
            parts.append((str(node["name"]), v, f.astype(np.int64), ex))
    except (KeyError, IndexError, TypeError, ValueError, AttributeError, struct.error):
        return None
    if len({p[0] for p in parts}) != len(parts):
        return None
    out = []
    for name, v, f, ex in sorted(parts, key=lambda p: p[0]):
        v = v.astype(np.float64)
        if not np.all(np.isfinite(v)):
            raise SceneInputError(src, "vertices", f"mesh '{name}' has NaN/inf vertices; expected finite numbers")
        if len(f) == 0:
            continue
        m = merge_vertices(v * factor, f)
        if not len(m.faces) or _body_count(m.faces, len(m.vertices)) != 1:
            return None
        out.append((name, m, ex))
    return out or None


def _body_count(faces: np.ndarray, n: int) -> int:
    """Connected groups of the vertices 0..n-1 joined by the edges of ``faces`` (trimesh's
    ``body_count``), by label propagation with pointer jumping."""
    lab = np.arange(n)
    a, b, c = faces.T
    while True:
        low = np.minimum(np.minimum(lab[a], lab[b]), lab[c])  # each face's smallest label
        new = lab.copy()
        for k in (a, b, c):
            np.minimum.at(new, k, low)
        new = new[new]
        if np.array_equal(new, lab):
            return int(len(np.unique(lab)))
        lab = new


def components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Connected components (face adjacency), in a deterministic order (by bounds).  A mesh
    of one body is returned as is (no copy; a :class:`~scenes.tessellate.TriangleMesh` from
    :func:`read_own_glb` is one body)."""
    if isinstance(mesh, TriangleMesh):
        return [mesh]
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
    if isinstance(m, TriangleMesh):
        if known_convex:
            return [TriangleMesh(np.array(m.vertices, float), np.array(m.faces))]
        m = as_trimesh(m)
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
