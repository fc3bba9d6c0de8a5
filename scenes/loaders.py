"""``load_scene``: builtin racks, tendril-scene TOML, bare meshes, MoveIt YAML and URDF.

Everything is converted to the world frame in metres.  Robot base pose: the scene's own, else
the ``base_pose`` argument, else :data:`scenes.model.DEFAULT_BASE_POSE` (identity at the
origin, entry direction +z).
"""

from __future__ import annotations

import hashlib
import math
import tomllib
import warnings
from pathlib import Path
from urllib.parse import parse_qs

import numpy as np
import yaml
from lxml import etree

from .errors import SceneInputError, SceneUnitsWarning
from .geometry import Pose, rpy_to_matrix
from .meshes import FEATURE_DIAMETER_RANGE_M, FEATURE_MIN_ASPECT, MESH_EXTENSIONS
from .model import DEFAULT_BASE_POSE, Scene, SceneObject
from .provenance import note_file, recording
from .rack import build_iss_rack
from .sidecar import read_mesh_extras
from .toml_io import (
    UNIT_FACTORS,
    as_float,
    as_quaternion,
    as_vector,
    check_unique_ids,
    check_units,
    mesh_objects,
    read_scene_toml,
)

#: Largest plausible scene extent in metres; above it a units warning is issued.
MAX_PLAUSIBLE_EXTENT_M = 20.0
#: Smallest plausible extent (m) of a mesh read as millimetres; below it a units warning is issued.
MIN_PLAUSIBLE_MM_EXTENT_M = 0.05


def parse_base_pose(text: str) -> Pose:
    """Parse ``"x,y,z[,qx,qy,qz,qw]"`` (metres, quaternion [x, y, z, w]) into a Pose."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in (3, 7):
        raise SceneInputError(
            "--base-pose", "base_pose", f"expected x,y,z or x,y,z,qx,qy,qz,qw; got {len(parts)} values"
        )
    try:
        vals = [float(p) for p in parts]
    except ValueError as exc:
        raise SceneInputError("--base-pose", "base_pose", f"expected numbers; got {text!r}") from exc
    if not all(math.isfinite(v) for v in vals):
        raise SceneInputError("--base-pose", "base_pose", "expected finite numbers")
    q = as_quaternion(vals[3:], "--base-pose", "base_pose.quaternion_xyzw") if len(vals) == 7 else [0, 0, 0, 1.0]
    norm = math.sqrt(sum(v * v for v in vals[3:])) if len(vals) == 7 else 1.0
    if abs(norm - 1.0) > 1e-6:
        warnings.warn(f"--base-pose: the quaternion {','.join(parts[3:])} has norm {norm:.6g}, not 1; normalised to "
                      f"{','.join(f'{x:.6g}' for x in q)}", SceneUnitsWarning, stacklevel=2)
    return Pose(np.array(vals[:3]), np.asarray(q))


def _sha_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _check_file(path: Path, source: str) -> None:
    if not path.exists():
        raise SceneInputError(source, "file", "file not found")
    if not path.is_file():
        raise SceneInputError(source, "file", "expected a regular file")
    try:
        with path.open("rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise SceneInputError(source, "file", f"cannot read file ({exc.strerror})") from exc


def check_scene_units(scene: Scene, hint: str = "--units mm", read_as_mm: bool = False) -> None:
    """Warn (SceneUnitsWarning) when the scene's extent suggests millimetres read as metres,
    or (``read_as_mm``) metres read as millimetres."""
    if not scene.objects:
        return
    ext = float(np.max(scene.bounds()[1] - scene.bounds()[0]))
    if ext > MAX_PLAUSIBLE_EXTENT_M:
        warnings.warn(f"{scene.source}: extent {ext:g} m; did you mean {hint}?", SceneUnitsWarning, stacklevel=3)
    elif read_as_mm and ext < MIN_PLAUSIBLE_MM_EXTENT_M:
        warnings.warn(f"{scene.source}: extent {ext * 1e3:.3g} mm with --units mm (the file's numbers read as "
                      "millimetres); did you mean --units m?", SceneUnitsWarning, stacklevel=3)


# ----------------------------------------------------------------------------- MoveIt YAML
def _yaml_primitive(oid: str, kind_hint: str, prim: dict, pose: dict, source: str, fld: str) -> SceneObject:
    if not isinstance(prim, dict) or not isinstance(pose, dict):
        raise SceneInputError(source, fld, "expected a primitive {type, dimensions} and a pose {position, orientation}")
    typ = prim.get("type")
    dims = prim.get("dimensions")
    if not isinstance(dims, list):
        raise SceneInputError(source, f"{fld}.dimensions", "expected a list of numbers")
    pos = as_vector(pose.get("position", [0, 0, 0]), 3, source, f"{fld}.position")
    q = as_quaternion(pose.get("orientation", [0, 0, 0, 1]), source, f"{fld}.orientation")
    P = Pose(pos, q)
    if typ == "box":
        size = as_vector(dims, 3, source, f"{fld}.dimensions", positive=True)
        return SceneObject(id=oid, kind=kind_hint, shape="box", pose=P, size=size)
    if typ == "sphere":
        rad = as_vector(dims, 1, source, f"{fld}.dimensions", positive=True)[0]
        return SceneObject(id=oid, kind=kind_hint, shape="sphere", pose=P, radius=rad)
    if typ in ("cylinder", "cone"):
        h, rad = as_vector(dims, 2, source, f"{fld}.dimensions [height, radius]", positive=True)
        o = SceneObject(id=oid, kind=kind_hint, shape=typ, pose=P, radius=float(rad), length=float(h))
        _maybe_attachable(o)
        return o
    raise SceneInputError(source, f"{fld}.type", f"expected box, sphere, cylinder or cone; got {typ!r}")


def _maybe_attachable(o: SceneObject) -> None:
    if o.shape == "cylinder":
        dia = 2 * float(o.radius)
        if (
            FEATURE_DIAMETER_RANGE_M[0] <= dia <= FEATURE_DIAMETER_RANGE_M[1]
            and float(o.length) >= FEATURE_MIN_ASPECT * dia
        ):
            o.kind = "bar"
            o.diameter_m = dia
            o.set_feature_from_primitive()


def load_moveit_yaml(path: Path, source: str) -> Scene:
    """MoveIt-style ``world: collision_objects:`` YAML (header.frame_id treated as world)."""
    try:
        d = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SceneInputError(source, "yaml", f"expected valid YAML ({where}{what})") from exc
    world = d.get("world") if isinstance(d, dict) else None
    cobjs = world.get("collision_objects") if isinstance(world, dict) else None
    if not isinstance(cobjs, list):
        raise SceneInputError(source, "world.collision_objects", "expected a list of collision objects")
    objs: list[SceneObject] = []
    for i, co in enumerate(cobjs):
        fld = f"world.collision_objects[{i}]"
        if not isinstance(co, dict):
            raise SceneInputError(source, fld, "expected a mapping")
        oid = str(co.get("id", f"object_{i}")).strip()
        prims = co.get("primitives", []) or []
        poses = co.get("primitive_poses", []) or []
        if not isinstance(prims, list) or not isinstance(poses, list) or len(prims) != len(poses):
            raise SceneInputError(source, f"{fld}({oid}).primitive_poses", "expected one pose per primitive")
        for k, (pr, po) in enumerate(zip(prims, poses, strict=True)):
            pid = oid if len(prims) == 1 else f"{oid}#{k}"
            objs.append(_yaml_primitive(pid, "object", pr, po, source, f"{fld}({oid}).primitives[{k}]"))
    check_unique_ids(objs, source)
    return Scene(
        objects=objs,
        source=source,
        sha256=_sha_file(path),
        metadata={"frame": "world", "format_in": "moveit-yaml"},
    )


# ----------------------------------------------------------------------------- URDF
def _origin(el, source: str, fld: str) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    try:
        xyz = [float(v) for v in (el.get("xyz") or "0 0 0").split()]
        rpy = [float(v) for v in (el.get("rpy") or "0 0 0").split()]
    except ValueError as exc:
        raise SceneInputError(source, f"{fld}.origin", "expected numbers in xyz/rpy") from exc
    if len(xyz) != 3 or len(rpy) != 3:
        raise SceneInputError(source, f"{fld}.origin", "expected 3 values in xyz and rpy")
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = xyz
    return T


def resolve_package_path(uri: str, urdf_dir: Path, source: str) -> Path:
    """Resolve ``package://pkg/a/b/c.stl`` (or a relative / file:// path) against the URDF's
    folder: try the path, then progressively shorter suffixes of it, relative to the URDF
    folder and its parents."""
    raw = uri
    if raw.startswith("file://"):
        raw = raw[len("file://") :]
    if raw.startswith("package://"):
        parts = raw[len("package://") :].split("/")
    else:
        p = Path(raw)
        if p.is_absolute() and p.is_file():
            return p
        parts = raw.split("/")
    bases = [urdf_dir, *urdf_dir.parents[:2]]
    for k in range(len(parts)):
        suffix = Path(*parts[k:])
        for base in bases:
            cand = base / suffix
            if cand.is_file():
                return cand
    raise SceneInputError(source, "mesh.filename", f"cannot resolve {uri!r} relative to {urdf_dir}")


def load_urdf(path: Path, source: str) -> Scene:
    """URDF collision geometry of all links; joints composed from the root, non-fixed joints
    at their zero position."""
    try:
        root = etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as exc:
        raise SceneInputError(source, "xml", f"expected valid URDF XML ({exc})") from exc
    if root.tag != "robot":
        raise SceneInputError(source, "robot", "expected a <robot> root element")
    links = {ln.get("name"): ln for ln in root.findall("link")}
    children: dict[str, list] = {}
    child_set = set()
    for j in root.findall("joint"):
        par = j.find("parent").get("link")
        ch = j.find("child").get("link")
        children.setdefault(par, []).append((j, ch))
        child_set.add(ch)
    roots = [n for n in links if n not in child_set]
    link_T: dict[str, np.ndarray] = {}
    stack = [(n, np.eye(4)) for n in roots]
    while stack:
        name, T = stack.pop()
        link_T[name] = T
        for j, ch in children.get(name, []):
            stack.append((ch, T @ _origin(j.find("origin"), source, f"joint({j.get('name')})")))
    objs: list[SceneObject] = []
    for lname, ln in links.items():
        T_l = link_T.get(lname, np.eye(4))
        cols = ln.findall("collision")
        for ci, col in enumerate(cols):
            fld = f"link({lname}).collision[{ci}]"
            T = T_l @ _origin(col.find("origin"), source, fld)
            geom = col.find("geometry")
            if geom is None or len(geom) == 0:
                raise SceneInputError(source, f"{fld}.geometry", "expected box, cylinder, sphere or mesh")
            g = geom[0]
            base_id = lname if len(cols) == 1 else f"{lname}#{ci}"
            P = Pose.from_matrix(T)
            try:
                if g.tag == "box":
                    size = np.array([float(v) for v in g.get("size").split()])
                    if len(size) != 3 or np.any(size <= 0):
                        raise SceneInputError(source, f"{fld}.box.size", "expected 3 positive numbers")
                    objs.append(SceneObject(id=base_id, kind="object", shape="box", pose=P, size=size))
                elif g.tag == "cylinder":
                    rad = as_float(float(g.get("radius")), source, f"{fld}.cylinder.radius", positive=True)
                    L = as_float(float(g.get("length")), source, f"{fld}.cylinder.length", positive=True)
                    o = SceneObject(id=base_id, kind="object", shape="cylinder", pose=P, radius=rad, length=L)
                    _maybe_attachable(o)
                    objs.append(o)
                elif g.tag == "sphere":
                    rad = as_float(float(g.get("radius")), source, f"{fld}.sphere.radius", positive=True)
                    objs.append(SceneObject(id=base_id, kind="object", shape="sphere", pose=P, radius=rad))
                elif g.tag == "mesh":
                    mp = resolve_package_path(g.get("filename") or "", path.parent, source)
                    note_file(mp, "urdf-mesh")
                    sc = [float(v) for v in (g.get("scale") or "1 1 1").split()]
                    sc = sc * 3 if len(sc) == 1 else sc
                    if len(set(sc)) != 1:
                        raise SceneInputError(source, f"{fld}.mesh.scale", "expected a uniform scale")
                    mo = mesh_objects(mp, sc[0], source, base_id, file_ref=None, scale=sc[0])
                    for o in mo:
                        o.mesh.apply_transform(T)
                        for pc in o.convex_pieces:
                            pc.apply_transform(T)
                        if o.attachable:
                            o.feature_p0 = (T @ np.append(o.feature_p0, 1))[:3]
                            o.feature_p1 = (T @ np.append(o.feature_p1, 1))[:3]
                            o.axis = T[:3, :3] @ o.axis
                    objs.extend(mo)
                else:
                    raise SceneInputError(
                        source, f"{fld}.geometry", f"expected box, cylinder, sphere or mesh; got {g.tag}"
                    )
            except (TypeError, ValueError, AttributeError) as exc:
                if isinstance(exc, SceneInputError):
                    raise
                raise SceneInputError(source, f"{fld}.{g.tag}", f"expected numeric attributes ({exc})") from exc
    check_unique_ids(objs, source)
    return Scene(objects=objs, source=source, sha256=_sha_file(path), metadata={"frame": "world", "format_in": "urdf"})


# ----------------------------------------------------------------------------- overlay TOML
def _is_overlay(path: Path) -> bool:
    try:
        return "include" in tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # read_scene_toml reports it


def _read_overlay(path: Path, source: str, base_pose: Pose | None) -> Scene:
    """An overlay: ``format``, ``units``, ``include = "<scene file>"`` (relative to the
    overlay; any format :func:`load_scene` reads, ``include_units`` for a bare mesh) and
    ``attachable = ["id", ...]`` marking objects of the included scene attachable
    (:func:`scenes.features.mark_attachable`); an optional ``[base_pose]``."""
    from .features import mark_attachable

    d = tomllib.loads(path.read_text(encoding="utf-8"))
    if d.get("format") != "tendril-scene/1":
        raise SceneInputError(source, "format", f'expected "tendril-scene/1", got {d.get("format")!r}')
    if "units" not in d:
        raise SceneInputError(source, "units", 'missing; expected units = "m" or "mm"')
    f = check_units(d["units"], source)
    inc = d["include"]
    if not isinstance(inc, str) or not inc:
        raise SceneInputError(source, "include", "expected the path of a scene file (string)")
    if not inc.startswith("builtin:") and (path.parent / inc).resolve() == path.resolve():
        raise SceneInputError(source, "include", "expected another scene file, not the overlay itself")
    spec = inc if inc.startswith("builtin:") else str(path.parent / inc)
    scene = load_scene(spec, units=str(d.get("include_units", "m")), base_pose=base_pose)
    ids = d.get("attachable", [])
    if not isinstance(ids, list) or not all(isinstance(x, str) for x in ids):
        raise SceneInputError(source, "attachable", "expected a list of object ids (strings)")
    mark_attachable(scene, ids, source, "attachable")
    if "base_pose" in d:
        bp = d["base_pose"]
        if not isinstance(bp, dict):
            raise SceneInputError(source, "base_pose", "expected a table with position and quaternion_xyzw")
        pos = as_vector(bp.get("position", [0.0, 0.0, 0.0]), 3, source, "base_pose.position") * f
        q = as_quaternion(bp.get("quaternion_xyzw", [0.0, 0.0, 0.0, 1.0]), source, "base_pose.quaternion_xyzw")
        scene.base_pose = Pose(pos, q)
        scene.base_pose_given = True
    scene.source = source
    scene.sha256 = _sha_file(path)
    scene.metadata = {**scene.metadata, "include": inc, "attachable_ids": list(ids)}
    return scene


# ----------------------------------------------------------------------------- entry point
def load_scene(spec: str, *, units: str = "m", base_pose: Pose | None = None) -> Scene:
    """Load a scene from ``spec`` (:func:`_load_scene`); ``scene.metadata["files"]``: every
    file it was built from, with role and sha256 (scenes/provenance.py; [] for builtins)."""
    with recording() as files:
        scene = _load_scene(spec, units=units, base_pose=base_pose)
        scene.metadata = {**scene.metadata, "files": [dict(f) for f in files]}
    return scene


def _load_scene(spec: str, *, units: str = "m", base_pose: Pose | None = None) -> Scene:
    """Load a scene from ``spec``: ``builtin:iss-rack[?seed=N]``, ``.toml``, a mesh file
    (``.stl .obj .ply .glb .gltf``, in ``units`` m|mm), MoveIt ``.yaml`` or ``.urdf``.

    Returns a Scene in metres.  Base pose: the scene's own, else ``base_pose``, else the default
    (identity at the origin).  Raises SceneInputError on bad input; warns SceneUnitsWarning when
    the extent suggests the wrong units."""
    factor = check_units(units, str(spec), "units")
    spec = str(spec)
    if spec.startswith("builtin:"):
        name, _, query = spec[len("builtin:") :].partition("?")
        if name != "iss-rack":
            raise SceneInputError(spec, "builtin", f"expected builtin:iss-rack, got builtin:{name}")
        q = parse_qs(query, keep_blank_values=True)
        unknown = set(q) - {"seed"}
        if unknown:
            raise SceneInputError(spec, sorted(unknown)[0], "expected only 'seed' as a builtin parameter")
        try:
            seed = int(q.get("seed", ["0"])[0])
        except ValueError as exc:
            raise SceneInputError(spec, "seed", "expected an integer seed") from exc
        scene = build_iss_rack(seed)
        scene.source = spec
        return scene
    path = Path(spec)
    ext = path.suffix.lower()
    known = (".toml", ".yaml", ".yml", ".urdf", *MESH_EXTENSIONS)
    if ext not in known:
        raise SceneInputError(
            spec,
            "extension",
            f"expected one of {', '.join(known)} or builtin:iss-rack; got {ext or 'none'!r}",
        )
    if units != "m" and ext not in MESH_EXTENSIONS:
        raise SceneInputError(spec, "--units", f"applies to bare mesh files ({', '.join(MESH_EXTENSIONS)}); a {ext} "
                              "scene says its own units (TOML units, YAML and URDF metres): leave --units out")
    _check_file(path, spec)
    overlay = ext == ".toml" and _is_overlay(path)
    note_file(path, "overlay" if overlay else "scene")
    own_pose: Pose | None = None  # a base pose the file carries itself (mesh exports of ours)
    if ext == ".toml":
        scene = _read_overlay(path, spec, base_pose) if overlay else read_scene_toml(path, spec)
        hint = 'units = "mm"'
    elif ext in (".yaml", ".yml"):
        scene = load_moveit_yaml(path, spec)
        hint = "millimetres converted to metres"
    elif ext == ".urdf":
        scene = load_urdf(path, spec)
        hint = "a mesh scale of 0.001"
    else:
        own = read_mesh_extras(path, spec)
        if own.get("units", units) != units:
            raise SceneInputError(spec, "--units", f"the file says its lengths are in {own['units']} (a tendril "
                                  f"export); expected --units {own['units']} or none, got --units {units}")
        if "base_pose" in own:
            own_pose = own["base_pose"]
        objs = mesh_objects(path, factor, spec, path.stem, file_ref=path.name, scale=1.0, names_from_file=True,
                            own_glb=True)
        if factor != 1.0:
            for o in objs:
                o.mesh_scale = factor
        scene = Scene(
            objects=objs,
            source=spec,
            sha256=_sha_file(path),
            units="m",
            metadata={"frame": "world", "format_in": "mesh", "units_in": units},
        )
        hint = "--units mm"
    if own_pose is not None:
        scene.base_pose, scene.base_pose_given = own_pose, True
    elif not (ext == ".toml" and scene.base_pose_given) and not scene.metadata.get("include"):
        bp = base_pose if base_pose is not None else DEFAULT_BASE_POSE
        scene.base_pose = Pose(bp.position_m.copy(), bp.quaternion_xyzw.copy())
        scene.base_pose_given = base_pose is not None
    check_scene_units(scene, hint, read_as_mm=factor != 1.0)
    return scene


__all__ = ["load_scene", "parse_base_pose", "resolve_package_path", "UNIT_FACTORS"]
