"""Scenes for the tendril planner: data model, file formats, the procedural ISS rack and the
collision world.  World frame, metres.  Imports nothing from ``tendril_model`` or ``planner``."""

from .collision import CollisionWorld, ContactBatch
from .errors import SceneInputError, SceneUnitsWarning
from .export import export_scene, format_scene_info
from .geometry import Pose
from .loaders import load_scene, parse_base_pose
from .model import DEFAULT_BASE_POSE, Feature, Scene, SceneObject, scene_meshes
from .rack import build_iss_rack
from .toml_io import scene_to_toml_bytes

__all__ = [
    "CollisionWorld",
    "ContactBatch",
    "DEFAULT_BASE_POSE",
    "Feature",
    "Pose",
    "Scene",
    "SceneInputError",
    "SceneObject",
    "SceneUnitsWarning",
    "build_iss_rack",
    "export_scene",
    "format_scene_info",
    "load_scene",
    "parse_base_pose",
    "scene_meshes",
    "scene_to_toml_bytes",
]
