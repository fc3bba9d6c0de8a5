"""What a mesh export keeps besides its triangles: the scene's base pose and units (glTF scene
``extras``) and, for STL/OBJ, which has no room for names, a sidecar TOML next to the mesh
with the base pose and every object's id, kind, shape, face count and attachable feature.

Metres and the world frame throughout (the files say ``units = "m"``); quaternions
[x, y, z, w].  The sidecar of ``rack7.stl`` is ``rack7.stl.tendril.toml``; it names the mesh
and its SHA-256, so a sidecar left beside a changed mesh is not applied (a warning says so).
"""

from __future__ import annotations

import hashlib
import json
import struct
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SceneFileWarning, SceneInputError
from .geometry import Pose
from .meshes import EXTRAS_KEY
from .provenance import note_file

#: Format of the STL/OBJ sidecar.
SIDECAR_FORMAT = "tendril-sidecar/1"


def sidecar_path(mesh_path: Path) -> Path:
    """The sidecar TOML of a mesh file: ``NAME.EXT.tendril.toml`` beside it."""
    return mesh_path.with_name(mesh_path.name + ".tendril.toml")


def pose_table(pose: Pose) -> dict:
    """``{position_m, quaternion_xyzw}`` of a pose (m), plain floats."""
    return {"position_m": [float(v) for v in pose.position_m],
            "quaternion_xyzw": [float(v) for v in pose.quaternion_xyzw]}


def scene_extras(scene: Any) -> dict:
    """Our glTF scene-level extras: units (always "m") and, when the scene places the robot,
    its base pose (m)."""
    ex: dict = {"format": "tendril-scene/1", "units": "m"}
    if scene.base_pose_given:
        ex["base_pose"] = pose_table(scene.base_pose)
    return ex


def sidecar_bytes(scene: Any, mesh_name: str, mesh_bytes: bytes, face_counts: list[int],
                  object_extras: list[dict]) -> bytes:
    """The sidecar TOML of a merged STL/OBJ export: the objects in the mesh's face order."""
    import tomli_w

    doc: dict = {"format": SIDECAR_FORMAT, "units": "m", "mesh": mesh_name,
                 "mesh_sha256": hashlib.sha256(mesh_bytes).hexdigest()}
    if scene.base_pose_given:
        doc["base_pose"] = pose_table(scene.base_pose)
    doc["objects"] = [{**ex, "faces": int(n)} for ex, n in zip(object_extras, face_counts, strict=True)]
    return tomli_w.dumps(doc).encode("utf-8")


def _gltf_json(path: Path) -> dict | None:
    """The JSON document of a .glb/.gltf file (None when it cannot be read as one)."""
    try:
        data = path.read_bytes()
        if path.suffix.lower() == ".gltf":
            return json.loads(data)
        if len(data) < 20 or data[:4] != b"glTF":
            return None
        n, kind = struct.unpack_from("<II", data, 12)
        return json.loads(data[20:20 + n]) if kind == 0x4E4F534A else None
    except (OSError, ValueError, struct.error):
        return None


def _numbers(v: Any, n: int, source: str, fld: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise SceneInputError(source, fld, f"expected {n} finite numbers, got {v!r}")
    return a


def _pose_from(d: Any, source: str, fld: str) -> Pose:
    if not isinstance(d, dict):
        raise SceneInputError(source, fld, "expected a table with position_m and quaternion_xyzw")
    pos = _numbers(d.get("position_m"), 3, source, f"{fld}.position_m")
    q = _numbers(d.get("quaternion_xyzw", [0.0, 0.0, 0.0, 1.0]), 4, source, f"{fld}.quaternion_xyzw")
    if abs(float(np.linalg.norm(q)) - 1.0) > 1e-6:
        raise SceneInputError(source, f"{fld}.quaternion_xyzw",
                              f"expected a unit quaternion, got norm {np.linalg.norm(q):g}")
    return Pose(pos, q / np.linalg.norm(q))


def read_mesh_extras(path: Path, source: str) -> dict:
    """What a mesh file says of itself: ``{"units": "m", "base_pose": Pose}`` (keys present
    when the file has them): from a glTF's scene extras, or an STL/OBJ's sidecar."""
    ext = path.suffix.lower()
    d: Any = None
    fld = "extras"
    if ext in (".glb", ".gltf"):
        doc = _gltf_json(path)
        if doc:
            try:
                d = (doc["scenes"][doc.get("scene", 0)].get("extras") or {}).get(EXTRAS_KEY)
            except (KeyError, IndexError, TypeError, AttributeError):
                d = None
        fld = "scenes.extras.tendril"
    elif ext in (".stl", ".obj"):
        d = read_sidecar(path, source)
        source, fld = str(sidecar_path(path)), "sidecar"
    if not isinstance(d, dict):
        return {}
    out: dict = {}
    if "units" in d:
        out["units"] = str(d["units"])
    if "base_pose" in d:
        out["base_pose"] = _pose_from(d["base_pose"], source, f"{fld}.base_pose" if fld != "sidecar" else "base_pose")
    return out


def read_sidecar(path: Path, source: str) -> dict | None:
    """The sidecar of an STL/OBJ (parsed), or None when there is none or it belongs to other
    bytes (then a warning says it was not applied).  A malformed sidecar is bad input."""
    sc = sidecar_path(path)
    if not sc.is_file():
        return None
    try:
        d = tomllib.loads(sc.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SceneInputError(str(sc), "file", f"could not read the sidecar TOML ({exc})") from exc
    if d.get("format") != SIDECAR_FORMAT:
        raise SceneInputError(str(sc), "format", f'expected "{SIDECAR_FORMAT}", got {d.get("format")!r}')
    if d.get("mesh_sha256") != hashlib.sha256(path.read_bytes()).hexdigest():
        warnings.warn(f"{sc}: not applied, it was written for other contents of {path.name} (mesh_sha256 differs);"
                      f" object names and the base pose come from {path.name} alone", SceneFileWarning, stacklevel=3)
        return None
    objs = d.get("objects")
    if not isinstance(objs, list) or not all(isinstance(o, dict) and isinstance(o.get("faces"), int) for o in objs):
        raise SceneInputError(str(sc), "objects", "expected a list of tables, each with an integer faces count")
    note_file(sc, "sidecar")  # it places the robot and names the objects: part of the scene's record
    return d


def split_by_sidecar(parts: list, sidecar: dict, source: str) -> list:
    """The single mesh of a merged STL/OBJ cut back into the exported objects, in face order:
    ``(id, mesh, extras)`` triples as :func:`scenes.meshes.read_mesh_file` gives them."""
    import trimesh  # lazy: only meshes read with trimesh get here

    objs = sidecar["objects"]
    if len(parts) != 1:
        raise SceneInputError(source, "sidecar", f"expected one merged mesh for its objects; got {len(parts)}")
    _name, mesh, _ex = parts[0]
    counts = [int(o["faces"]) for o in objs]
    if sum(counts) != len(mesh.faces):
        raise SceneInputError(str(sidecar.get("mesh", source)), "sidecar.objects.faces",
                              f"the face counts add up to {sum(counts)}; the mesh has {len(mesh.faces)}")
    out, start = [], 0
    for o, n in zip(objs, counts, strict=True):
        sub = mesh.submesh([np.arange(start, start + n)], append=True, repair=False)
        start += n
        ex = {k: v for k, v in o.items() if k != "faces"}
        out.append((str(o.get("id", f"part{len(out)}")), trimesh.Trimesh(sub.vertices, sub.faces, process=True), ex))
    return out
