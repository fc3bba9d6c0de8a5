"""plan.json's scene load record: how a scene was loaded, and loading it again exactly so.

The record (docs/interfaces-additions.md "plan.json scene load record") keeps the scene's
``source`` and top-level ``sha256``, the ``units`` actually used ("m" or "mm") and where they
came from, where the base pose came from, the ids marked attachable on the command line, the
overlays the loader applied and ``files``: every file the scene was built from (absolute
path, role, sha256; scenes/provenance.py). :func:`load_recorded_scene` reloads from it and
raises :class:`SceneRecordMismatch` naming the file when one is missing or changed.
Lengths in metres (the base pose in plan.json's ``base_pose``, position m, quaternion x y z w).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneInputError, SceneUnitsWarning
from .geometry import Pose
from .model import DEFAULT_BASE_POSE, Scene
from .provenance import file_sha256

UNITS = ("m", "mm")
UNITS_FROM = ("default", "command-line")
BASE_POSE_FROM = ("scene", "command-line", "auto", "default")


@dataclass(frozen=True)
class FileChange:
    """One recorded scene file that is not as planned: ``path``, its ``role`` and ``what``
    ("missing", "changed": sha256 differs, "not recorded": read now but not at planning)."""

    path: str
    role: str
    what: str

    def text(self) -> str:
        words = {"missing": "is missing", "changed": "changed since planning (sha256 differs)",
                 "not recorded": "was not among the files the plan was built from"}[self.what]
        return f"scene file {self.path} ({self.role}) {words}"


class SceneRecordMismatch(Exception):
    """The recorded scene cannot be reloaded as planned: ``changes`` (FileChange) or a
    ``reason`` (units, source); the message is one line per problem."""

    def __init__(self, problems: list[str], changes: tuple[FileChange, ...] = ()) -> None:
        self.problems = list(problems)
        self.changes = tuple(changes)
        super().__init__("; ".join(self.problems))


def scene_record(scene: Scene, *, units: str = "m", units_from: str = "default", base_pose_from: str = "default",
                 attachable: list[str] | tuple[str, ...] = ()) -> dict:
    """plan.json's ``scene`` object for a loaded ``scene``: source, sha256, the units used
    and where from, where the base pose came from, the --attachable ids, the overlays and the
    files (``scene.metadata["files"]``, filled by :func:`scenes.loaders.load_scene`)."""
    if units not in UNITS or units_from not in UNITS_FROM or base_pose_from not in BASE_POSE_FROM:
        raise ValueError(f"scene record: units {units!r} from {units_from!r}, base pose from {base_pose_from!r}")
    meta = scene.metadata or {}
    overlays = []
    if meta.get("include"):
        overlays.append({"source": scene.source, "include": meta["include"],
                         "attachable": list(meta.get("attachable_ids", []))})
    return {"source": scene.source, "sha256": scene.sha256, "units": units, "units_from": units_from,
            "base_pose_from": base_pose_from, "attachable_from_command_line": [str(i) for i in attachable],
            "overlays": overlays, "files": [dict(f) for f in meta.get("files", [])]}


def file_changes(files: list[dict]) -> list[FileChange]:
    """The recorded ``files`` that are missing or whose bytes' sha256 differ now."""
    out: list[FileChange] = []
    for f in files:
        path, role = str(f.get("path")), str(f.get("role", "scene"))
        try:
            sha = file_sha256(path)
        except OSError:
            out.append(FileChange(path, role, "missing"))
            continue
        if sha != f.get("sha256"):
            out.append(FileChange(path, role, "changed"))
    return out


def _spec(rec: dict) -> str:
    """What to load: the recorded source, or, when that relative path is not found from
    here, the recorded absolute path of the top-level file."""
    src = str(rec.get("source", ""))
    if src.startswith("builtin:") or Path(src).exists():
        return src
    top = [f["path"] for f in rec.get("files", []) if f.get("role") in ("scene", "overlay")]
    return top[0] if top else src


def recorded_pose(plan: dict) -> Pose:
    """The base pose plan.json records (``base_pose``: position m, quaternion x y z w)."""
    bp = plan["base_pose"]
    pos = np.array(bp["position_m"], float)
    q = np.array(bp["quaternion_xyzw"], float)
    if pos.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
        raise ValueError("base_pose: expected 3 finite position_m (m) and 4 finite quaternion_xyzw")
    n = float(np.linalg.norm(q))
    if not abs(n - 1.0) < 1e-6:
        raise ValueError(f"base_pose.quaternion_xyzw: expected a unit quaternion, norm {n:g}")
    return Pose(pos, q)


def load_recorded_scene(plan: dict, source: str = "plan.json") -> Scene:
    """The scene plan.json's record describes, loaded as it was at planning: the recorded
    units, the --attachable marks, plan.json's base pose. Raises SceneRecordMismatch when a
    recorded file is missing or changed, the scene reads other files now, the top-level hash
    differs, or the extent suggests the recorded units are wrong (a SceneUnitsWarning); and
    SceneInputError for a scene that no longer loads (or a bad base pose: ``source`` names
    the plan file in the message)."""
    from .features import mark_attachable
    from .loaders import load_scene

    rec = plan.get("scene")
    if not isinstance(rec, dict) or not isinstance(rec.get("source"), str):
        raise SceneRecordMismatch(["plan.json scene: expected the scene load record (source, sha256, units, files)"])
    units = rec.get("units", "m")
    if units not in UNITS:
        raise SceneRecordMismatch([f"plan.json scene.units: expected \"m\" or \"mm\", got {units!r}"])
    changes = file_changes(rec.get("files", []))
    if changes:
        raise SceneRecordMismatch([c.text() for c in changes], tuple(changes))
    spec = _spec(rec)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SceneUnitsWarning)
        scene = load_scene(spec, units=units)
    problems = [f"scene {rec['source']} in the recorded units \"{units}\": {w.message}" for w in caught
                if issubclass(w.category, SceneUnitsWarning)]
    if scene.sha256 != rec.get("sha256"):
        problems.append(f"scene {rec['source']} changed since planning (sha256 differs)")
    if "files" in rec:
        known = {f.get("path") for f in rec["files"]}
        extra = [FileChange(f["path"], f["role"], "not recorded") for f in scene.metadata.get("files", [])
                 if f["path"] not in known]
        problems += [c.text() for c in extra]
        changes = extra
    if problems:
        raise SceneRecordMismatch(problems, tuple(changes))
    ids = rec.get("attachable_from_command_line") or []
    if ids:
        mark_attachable(scene, ids, source, "scene.attachable_from_command_line")
    try:
        pose = recorded_pose(plan)
    except (KeyError, TypeError, ValueError) as exc:
        raise SceneInputError(source, "base_pose", str(exc)) from None
    origin = rec.get("base_pose_from")
    if origin in ("scene", "default"):
        own = scene.base_pose if origin == "scene" else DEFAULT_BASE_POSE
        if not (np.allclose(own.position_m, pose.position_m, rtol=0.0, atol=POSE_TOL)
                and np.allclose(own.quaternion_xyzw, pose.quaternion_xyzw, rtol=0.0, atol=POSE_TOL)):
            raise SceneRecordMismatch([f"plan.json base_pose differs from the {origin} base pose it was recorded from "
                                       f"(scene.base_pose_from = {origin!r}): {_pose_text(pose)} recorded, "
                                       f"{_pose_text(own)} loaded"])
    scene.base_pose = pose
    scene.base_pose_given = True
    return scene


#: plan.json rounds the base pose to 9 decimals (m, quaternion): this much is the same pose.
POSE_TOL = 1e-8


def _pose_text(p: Pose) -> str:
    return ",".join(f"{v:g}" for v in (*p.position_m, *p.quaternion_xyzw))
