"""Scene export (.toml description, .glb with names and our extras, merged .stl/.obj with a
sidecar TOML) and a text summary.  Metres, world frame.

What a mesh export keeps besides triangles (docs/scenes.md "Exports"): a GLB carries every
object's id, kind, shape and attachable feature in its mesh extras and the scene's units and
base pose in its scene extras; an STL/OBJ (one merged mesh) gets ``NAME.EXT.tendril.toml``
beside it with the same (:mod:`scenes.sidecar`)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import SceneInputError
from .meshes import EXTRAS_KEY
from .model import Scene, SceneObject, scene_meshes
from .sidecar import scene_extras, sidecar_bytes, sidecar_path
from .toml_io import scene_to_toml_bytes

EXPORT_EXTENSIONS = (".toml", ".glb", ".stl", ".obj")


def scene_bytes(scene: Scene, ext: str, mesh_dir: Path | None = None, stem: str = "scene",
                extras: bool = True) -> bytes:
    """Serialised scene for an export extension (metres).  ``extras``: write our object
    metadata (:func:`object_extras`) into the GLB (False: names and geometry only)."""
    import trimesh  # lazy: exporting meshes is the only use (it costs ~1 s to import)

    ext = ext.lower()
    if ext == ".toml":
        return scene_to_toml_bytes(scene, mesh_dir, stem)
    meshes = scene_meshes(scene)
    if ext == ".glb":
        sc = trimesh.Scene()
        if extras:
            sc.metadata = {EXTRAS_KEY: scene_extras(scene)}
        for o, (oid, _kind, m) in zip(scene.objects, meshes, strict=True):
            m.metadata = {EXTRAS_KEY: object_extras(o)} if extras else {}
            sc.add_geometry(m, node_name=oid, geom_name=oid)
        return sc.export(file_type="glb")
    if ext in (".stl", ".obj"):
        merged = trimesh.util.concatenate([m for _, _, m in meshes])
        data = merged.export(file_type=ext[1:])
        return data if isinstance(data, bytes) else data.encode("utf-8")
    raise SceneInputError(str(ext), "extension", f"expected one of {', '.join(EXPORT_EXTENSIONS)}")


def export_files(scene: Scene, path: Path, extras: bool = True) -> dict[Path, bytes]:
    """Every file an export to ``path`` writes, with its bytes: the scene file, and for
    .stl/.obj (with ``extras``) its sidecar."""
    ext = path.suffix.lower()
    data = scene_bytes(scene, ext, path.parent, path.stem, extras)
    files = {path: data}
    if extras and ext in (".stl", ".obj"):
        meshes = scene_meshes(scene)
        files[sidecar_path(path)] = sidecar_bytes(scene, path.name, data, [len(m.faces) for _, _, m in meshes],
                                                  [object_extras(o) for o in scene.objects])
    return files


def object_extras(o: SceneObject) -> dict:
    """Our glTF mesh ``extras`` of an object (metres): id, kind, shape and, when attachable,
    the feature (diameter_m, axis, centre-line p0/p1), read back by the mesh loader."""
    ex: dict = {"id": o.id, "kind": o.kind, "shape": o.shape, "attachable": bool(o.attachable)}
    if o.attachable and o.feature_p0 is not None:
        ex.update({
            "diameter_m": float(o.diameter_m),
            "axis": [float(v) for v in o.axis],
            "p0": [float(v) for v in o.feature_p0],
            "p1": [float(v) for v in o.feature_p1],
        })
    return ex


def export_scene(scene: Scene, path: str | os.PathLike, extras: bool = True) -> Path:
    """Write ``scene`` to ``path`` (.toml/.glb/.stl/.obj by extension), atomically (temp file in
    the same folder, then rename).  ``extras=False`` leaves our metadata out of a GLB.
    Returns the path."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in EXPORT_EXTENSIONS:
        raise SceneInputError(str(path), "extension", f"expected one of {', '.join(EXPORT_EXTENSIONS)}")
    if not path.parent.is_dir():
        raise SceneInputError(str(path), "out", f"output folder {path.parent} does not exist")
    files = export_files(scene, path, extras)
    for p in sorted(files, key=lambda q: q == path):  # the sidecar first: a scene file never lacks it
        _write_atomic(p, files[p])
    return path


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=str(path.parent))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        mask = os.umask(0o022)  # mkstemp makes the file 0600; give it the user's normal permissions
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _v(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(v):.4f}" for v in x) + "]"


def format_scene_info(scene: Scene) -> str:
    """Human-readable summary: objects (id, kind, shape), bounds (m), triangle count of the
    tessellated view meshes, base pose and attachable features (id, diameter, axis, endpoints)."""
    meshes = scene_meshes(scene)
    ntri = sum(len(m.faces) for _, _, m in meshes)
    b = scene.bounds()
    lines = [
        f"scene: {scene.source}",
        f"sha256: {scene.sha256}",
        f"units: {scene.units}",
        f"objects: {len(scene.objects)}",
        f"bounds_m: min {_v(b[0])} max {_v(b[1])} extent {_v(b[1] - b[0])}",
        f"triangles: {ntri}",
        f"base_pose: position_m {_v(scene.base_pose.position_m)}"
        f" quaternion_xyzw {_v(scene.base_pose.quaternion_xyzw)}" + ("" if scene.base_pose_given else " (default)"),
        f"entry_direction: {_v(scene.entry_direction)}",
        "",
        f"{'id':<32} {'kind':<10} {'shape':<9}",
    ]
    for o in scene.objects:
        lines.append(f"{o.id:<32} {o.kind:<10} {o.shape:<9}")
    feats = scene.attachable_features()
    lines += ["", f"attachable features: {len(feats)}"]
    for f in feats:
        lines.append(f"  {f.id}: diameter {f.diameter_m * 1000:.1f} mm axis {_v(f.axis)} p0 {_v(f.p0)} p1 {_v(f.p1)}")
    return "\n".join(lines)
