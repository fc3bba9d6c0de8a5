"""Reading and writing the ``tendril-scene/1`` TOML description (see docs/scenes.md)."""

from __future__ import annotations

import hashlib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .errors import SceneInputError
from .geometry import Pose
from .meshes import EXTRAS_KEY as _EXTRAS
from .meshes import components, convex_pieces, read_mesh_file, read_own_glb
from .model import Scene, SceneObject
from .provenance import note_file
from .sidecar import read_sidecar, split_by_sidecar
from .tessellate import as_trimesh

FORMAT = "tendril-scene/1"
UNIT_FACTORS = {"m": 1.0, "mm": 0.001}
PRIMITIVE_SHAPES = ("box", "cylinder", "capsule", "sphere", "cone")


# ----------------------------------------------------------------------------- validation
def check_units(value: Any, source: str, field: str = "units") -> float:
    """Factor to metres of a units value ('m' or 'mm'); SceneInputError otherwise."""
    if not isinstance(value, str) or value not in UNIT_FACTORS:
        raise SceneInputError(source, field, f"expected 'm' or 'mm', got {value!r}")
    return UNIT_FACTORS[value]


def as_float(value: Any, source: str, field: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """A finite float (ints accepted); optional sign checks."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SceneInputError(source, field, f"expected a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise SceneInputError(source, field, f"expected a finite number, got {v}")
    if positive and v <= 0:
        raise SceneInputError(source, field, f"expected a positive dimension, got {v}")
    if nonneg and v < 0:
        raise SceneInputError(source, field, f"expected a non-negative dimension, got {v}")
    return v


def as_vector(value: Any, n: int, source: str, field: str, *, positive: bool = False) -> np.ndarray:
    """A list of n finite floats."""
    if not isinstance(value, list | tuple) or len(value) != n:
        got = f"length {len(value)}" if isinstance(value, list | tuple) else type(value).__name__
        raise SceneInputError(source, field, f"expected a list of {n} numbers, got {got}")
    return np.array([as_float(v, source, f"{field}[{i}]", positive=positive) for i, v in enumerate(value)])


def as_quaternion(value: Any, source: str, field: str) -> np.ndarray:
    """A non-zero quaternion [x, y, z, w] (normalised)."""
    q = as_vector(value, 4, source, field)
    nq = float(np.linalg.norm(q))
    if nq < 1e-9:
        raise SceneInputError(source, field, "expected a non-zero quaternion [x, y, z, w], got zero norm")
    return q / nq


def as_str(value: Any, source: str, field: str) -> str:
    if not isinstance(value, str) or not value:
        raise SceneInputError(source, field, f"expected a non-empty string, got {value!r}")
    return value


def as_bool(value: Any, source: str, field: str) -> bool:
    if not isinstance(value, bool):
        raise SceneInputError(source, field, f"expected true or false, got {value!r}")
    return value


def check_unique_ids(objects: list[SceneObject], source: str) -> None:
    seen: set[str] = set()
    for o in objects:
        if o.id in seen:
            raise SceneInputError(source, f"objects.id={o.id}", "expected unique object ids (duplicate)")
        seen.add(o.id)


# ----------------------------------------------------------------------------- reading
def _base_pose(d: Any, source: str, f: float) -> Pose:
    if not isinstance(d, dict):
        raise SceneInputError(source, "base_pose", "expected a table with position and quaternion_xyzw")
    pos = as_vector(d.get("position", [0.0, 0.0, 0.0]), 3, source, "base_pose.position") * f
    q = as_quaternion(d.get("quaternion_xyzw", [0.0, 0.0, 0.0, 1.0]), source, "base_pose.quaternion_xyzw")
    return Pose(pos, q)


def _primitive(o: dict, i: int, source: str, f: float) -> list[SceneObject]:
    oid = as_str(o.get("id"), source, f"objects[{i}].id")
    fld = f"objects[{i}]({oid})"
    kind = as_str(o.get("kind", "object"), source, f"{fld}.kind")
    shape = as_str(o.get("shape"), source, f"{fld}.shape")
    attachable = as_bool(o.get("attachable", False), source, f"{fld}.attachable")
    if shape == "capsule_chain":
        r = as_float(o.get("radius"), source, f"{fld}.radius", positive=True) * f
        pts = o.get("points")
        if not isinstance(pts, list) or len(pts) < 2:
            raise SceneInputError(source, f"{fld}.points", "expected a list of at least 2 points [x, y, z]")
        P = np.array([as_vector(p, 3, source, f"{fld}.points[{k}]") for k, p in enumerate(pts)]) * f
        out = []
        for k in range(len(P) - 1):
            a, b = P[k], P[k + 1]
            L = float(np.linalg.norm(b - a))
            if L < 1e-12:
                raise SceneInputError(source, f"{fld}.points[{k + 1}]", "expected distinct consecutive points")
            from .geometry import matrix_to_quat, rotation_between

            q = matrix_to_quat(rotation_between(np.array([0, 0, 1.0]), (b - a) / L))
            out.append(
                SceneObject(
                    id=f"{oid}.{k}",
                    kind=kind,
                    shape="capsule",
                    pose=Pose(0.5 * (a + b), q),
                    radius=r,
                    length=L,
                    attachable=attachable,
                    diameter_m=2 * r if attachable else None,
                    metadata={"chain": oid},
                )
            )
        return out
    if shape not in PRIMITIVE_SHAPES:
        raise SceneInputError(
            source,
            f"{fld}.shape",
            f"expected one of {', '.join(PRIMITIVE_SHAPES)}, capsule_chain, mesh; got {shape!r}",
        )
    pos = as_vector(o.get("position", [0.0, 0.0, 0.0]), 3, source, f"{fld}.position") * f
    q = as_quaternion(o.get("quaternion_xyzw", [0.0, 0.0, 0.0, 1.0]), source, f"{fld}.quaternion_xyzw")
    kw: dict[str, Any] = {}
    if shape == "box":
        kw["size"] = as_vector(o.get("size"), 3, source, f"{fld}.size", positive=True) * f
    else:
        kw["radius"] = as_float(o.get("radius"), source, f"{fld}.radius", positive=True) * f
        if shape != "sphere":
            kw["length"] = (
                as_float(
                    o.get("length"),
                    source,
                    f"{fld}.length",
                    nonneg=shape == "capsule",
                    positive=shape != "capsule",
                )
                * f
            )
    obj = SceneObject(id=oid, kind=kind, shape=shape, pose=Pose(pos, q), **kw)
    if attachable:
        if shape not in ("cylinder", "capsule"):
            raise SceneInputError(source, f"{fld}.attachable", "expected attachable only on cylinder or capsule")
        if "diameter" in o:
            obj.diameter_m = as_float(o["diameter"], source, f"{fld}.diameter", positive=True) * f
        obj.set_feature_from_primitive()
        if "axis" in o:
            ax = as_vector(o["axis"], 3, source, f"{fld}.axis")
            if np.linalg.norm(ax) < 1e-9:
                raise SceneInputError(source, f"{fld}.axis", "expected a non-zero vector")
            ax = ax / np.linalg.norm(ax)
            if abs(abs(float(ax @ obj.axis)) - 1) > 1e-6:
                raise SceneInputError(source, f"{fld}.axis", "expected the object's local z-axis in world")
    return [obj]


def _extras_feature(ex: dict, factor: float, source: str, fld: str) -> dict:
    """Validated feature fields of our glTF extras (lengths scaled to metres)."""
    out: dict[str, Any] = {}
    if "kind" in ex:
        out["kind"] = as_str(ex["kind"], source, f"{fld}.kind")
    if "id" in ex:
        out["id"] = as_str(ex["id"], source, f"{fld}.id")
    if "shape" in ex:
        out["shape"] = as_str(ex["shape"], source, f"{fld}.shape")
    att = as_bool(ex.get("attachable", False), source, f"{fld}.attachable")
    out["attachable"] = att
    if att:
        out["diameter_m"] = as_float(ex.get("diameter_m"), source, f"{fld}.diameter_m", positive=True) * factor
        ax = as_vector(ex.get("axis"), 3, source, f"{fld}.axis")
        if np.linalg.norm(ax) < 1e-9:
            raise SceneInputError(source, f"{fld}.axis", "expected a non-zero vector")
        out["axis"] = ax / np.linalg.norm(ax)
        out["p0"] = as_vector(ex.get("p0"), 3, source, f"{fld}.p0") * factor
        out["p1"] = as_vector(ex.get("p1"), 3, source, f"{fld}.p1") * factor
    return out


#: Shapes of our glTF extras whose mesh is one convex solid.
CONVEX_SHAPES = frozenset({"box", "cylinder", "cone", "capsule", "sphere"})


def mesh_objects(
    path: Path,
    factor: float,
    source: str,
    base_id: str,
    kind: str = "mesh",
    solid: bool = True,
    component: int | None = None,
    file_ref: str | None = None,
    scale: float = 1.0,
    names_from_file: bool = False,
    own_glb: bool = False,
) -> list[SceneObject]:
    """Objects from a mesh file: one per connected component (world frame, metres), with
    convex pieces.

    Ids: with ``names_from_file``, the file's own names (glTF node, OBJ object/group, or our
    extras ``id``); else ``base_id``, or ``base_id.<name>`` when the file has several named
    parts.  A part with several components gives ``<id>.<k>``.  Kind and attachable features
    come from our glTF extras where present; elsewhere features are detected by cylinder fit
    (:mod:`scenes.features`), leaving out fits chained end to end with another of the same
    diameter (cable and hose links). ``own_glb``: read a GLB of our own export without
    trimesh (:func:`scenes.meshes.read_own_glb`; the same objects, their meshes
    :class:`~scenes.tessellate.TriangleMesh`), any other file as before. A bare STL/OBJ
    (``names_from_file``) with our sidecar (:mod:`scenes.sidecar`) is cut back into the
    exported objects, each with the sidecar's id, kind and feature."""
    from .features import chained, detect_bar

    note_file(path, "mesh")
    parts = read_own_glb(path, factor, CONVEX_SHAPES, source) if own_glb and path.suffix.lower() == ".glb" else None
    if parts is None:
        parts = read_mesh_file(path, factor, source)
        side = read_sidecar(path, source) if names_from_file and path.suffix.lower() in (".stl", ".obj") else None
        if side is not None:
            parts = split_by_sidecar(parts, side, source)
    comps = []  # (part name, k in part, n in part, mesh, extras)
    for name, m, ex in parts:
        cs = components(m)
        comps.extend((name, k, len(cs), c, ex) for k, c in enumerate(cs))
    if component is not None:
        if not 0 <= component < len(comps):
            raise SceneInputError(source, "component", f"expected 0..{len(comps) - 1}, got {component}")
    # geometry detection for parts without our extras (all of them: the chain rule needs them)
    fits = [detect_bar(c) if not ex else None for (_n, _k, _nn, c, ex) in comps]
    found = [i for i, f in enumerate(fits) if f is not None]
    for i, ch in zip(found, chained([fits[i] for i in found]), strict=True):
        if ch:
            fits[i] = None
    sel = [component] if component is not None else list(range(len(comps)))
    out = []
    for idx in sel:
        name, k, n_in, c, ex = comps[idx]
        fld = f"extras({name}).{_EXTRAS}"
        meta = _extras_feature(ex, factor, source, fld) if ex else {}
        if names_from_file:
            stem = meta.get("id", name)
        else:
            stem = base_id if len(parts) == 1 else f"{base_id}.{name}"
        oid = stem if n_in == 1 else f"{stem}.{k}"
        # our export's primitives (extras shape) are convex, one component each
        pieces = convex_pieces(c, known_convex=meta.get("shape") in CONVEX_SHAPES) if solid else []
        for x in (c, *pieces):  # trimesh caches (adjacency, hull tests) would hold ~2 MB/part
            if hasattr(x, "_cache"):
                x._cache.clear()
        obj = SceneObject(
            id=oid,
            kind=meta.get("kind", kind),
            shape="mesh",
            mesh=c,
            convex_pieces=pieces,
            solid=solid,
            mesh_file=file_ref,
            mesh_scale=scale,
            mesh_component=idx,
        )
        if meta.get("attachable"):
            mid = 0.5 * (meta["p0"] + meta["p1"])
            if n_in == 1 or bool(np.all((c.bounds[0] - 1e-6 <= mid) & (mid <= c.bounds[1] + 1e-6))):
                obj.attachable = True
                obj.diameter_m = meta["diameter_m"]
                obj.axis, obj.feature_p0, obj.feature_p1 = meta["axis"], meta["p0"], meta["p1"]
        elif not ex and fits[idx] is not None:
            f = fits[idx]
            obj.kind = "bar" if kind == "mesh" else kind
            obj.attachable = True
            obj.diameter_m, obj.axis, obj.feature_p0, obj.feature_p1 = f.diameter_m, f.axis, f.p0, f.p1
        out.append(obj)
    return out


def scene_from_dict(d: Any, source: str, base_dir: Path) -> Scene:
    """Build a Scene from a parsed ``tendril-scene/1`` table."""
    if not isinstance(d, dict):
        raise SceneInputError(source, "<root>", "expected a TOML table")
    fmt = d.get("format")
    if fmt != FORMAT:
        raise SceneInputError(source, "format", f'expected "{FORMAT}", got {fmt!r}')
    if "units" not in d:
        raise SceneInputError(source, "units", 'missing; expected units = "m" or "mm"')
    f = check_units(d["units"], source)
    objs_raw = d.get("objects", [])
    if not isinstance(objs_raw, list):
        raise SceneInputError(source, "objects", "expected an array of tables [[objects]]")
    objects: list[SceneObject] = []
    for i, o in enumerate(objs_raw):
        if not isinstance(o, dict):
            raise SceneInputError(source, f"objects[{i}]", "expected a table")
        if o.get("shape") == "mesh":
            oid = as_str(o.get("id"), source, f"objects[{i}].id")
            fref = as_str(o.get("file"), source, f"objects[{i}]({oid}).file")
            scale = as_float(o.get("scale", 1.0), source, f"objects[{i}]({oid}).scale", positive=True)
            solid = as_bool(o.get("solid", True), source, f"objects[{i}]({oid}).solid")
            comp = o.get("component")
            if comp is not None and (isinstance(comp, bool) or not isinstance(comp, int)):
                raise SceneInputError(source, f"objects[{i}]({oid}).component", "expected an integer")
            objs = mesh_objects(
                base_dir / fref,
                f * scale,
                source,
                oid,
                kind=as_str(o.get("kind", "mesh"), source, f"objects[{i}]({oid}).kind"),
                solid=solid,
                component=comp,
                file_ref=fref,
                scale=f * scale,
            )
            if comp is not None:
                for ob in objs:
                    ob.id = oid
            objects.extend(objs)
        else:
            objects.extend(_primitive(o, i, source, f))
    check_unique_ids(objects, source)
    meta = {k: v for k, v in d.items() if k not in ("objects", "base_pose")}
    scene = Scene(objects=objects, source=source, metadata=meta)
    if "base_pose" in d:
        scene.base_pose = _base_pose(d["base_pose"], source, f)
        scene.base_pose_given = True
    else:
        scene.base_pose_given = False
    return scene


def read_scene_toml(path: Path, source: str | None = None) -> Scene:
    """Load a ``.toml`` scene file; sha256 of the file bytes."""
    src = source or str(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SceneInputError(src, "file", f"cannot read file ({exc.strerror})") from exc
    try:
        d = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneInputError(src, "toml", f"expected valid TOML ({exc})") from exc
    scene = scene_from_dict(d, src, path.parent)
    scene.sha256 = hashlib.sha256(data).hexdigest()
    return scene


# ----------------------------------------------------------------------------- writing
def _r(v: float) -> float:
    x = round(float(v), 9)
    return 0.0 if x == 0 else x


def _vec(v: np.ndarray) -> list[float]:
    return [_r(x) for x in np.asarray(v, dtype=float).ravel()]


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple | np.ndarray):
        return [_plain(x) for x in v]
    if isinstance(v, bool | str):
        return v
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return _r(v)
    return str(v)


def scene_to_dict(scene: Scene, mesh_dir: Path | None = None, mesh_stem: str = "scene") -> dict:
    """Canonical ``tendril-scene/1`` table (metres).  Mesh objects refer to their source file;
    meshes without one are written as STL files next to the TOML (needs ``mesh_dir``)."""
    meta = dict(scene.metadata)
    d: dict[str, Any] = {"format": FORMAT, "units": "m", "frame": str(meta.pop("frame", "world"))}
    for k in ("format", "units", "files", "record"):   # files, record: how it was loaded (scenes/record.py)
        meta.pop(k, None)
    if "seed" in meta:
        d["seed"] = int(meta.pop("seed"))
    for k in sorted(meta):
        d[k] = _plain(meta[k])
    d["base_pose"] = {
        "position": _vec(scene.base_pose.position_m),
        "quaternion_xyzw": _vec(scene.base_pose.quaternion_xyzw),
    }
    objs = []
    for o in scene.objects:
        e: dict[str, Any] = {"id": o.id, "kind": o.kind, "shape": o.shape}
        if o.shape == "mesh":
            if o.mesh_file is None:
                if mesh_dir is None:
                    raise ValueError(f"mesh object {o.id} has no file; give mesh_dir")
                fname = f"{mesh_stem}.{o.id}.stl".replace("/", "_")
                as_trimesh(o.mesh).export(str(mesh_dir / fname))
                e.update({"file": fname, "scale": 1.0})
            else:
                e.update({"file": o.mesh_file, "scale": _r(o.mesh_scale)})
                if o.mesh_component is not None:
                    e["component"] = int(o.mesh_component)
            e["solid"] = bool(o.solid)
        else:
            if o.shape == "box":
                e["size"] = _vec(o.size)
            else:
                e["radius"] = _r(o.radius)
                if o.shape != "sphere":
                    e["length"] = _r(o.length)
            e["position"] = _vec(o.pose.position_m)
            e["quaternion_xyzw"] = _vec(o.pose.quaternion_xyzw)
        if o.attachable:
            e["attachable"] = True
            e["diameter"] = _r(o.diameter_m)
            e["axis"] = _vec(o.axis)
        objs.append(e)
    d["objects"] = objs
    return d


def scene_to_toml_bytes(scene: Scene, mesh_dir: Path | None = None, mesh_stem: str = "scene") -> bytes:
    """Deterministic TOML bytes of a scene (floats rounded to 1e-9 m)."""
    return tomli_w.dumps(scene_to_dict(scene, mesh_dir, mesh_stem)).encode("utf-8")
