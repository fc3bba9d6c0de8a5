"""Scenes with one bar placed where a plan's engaging hook passes (for the attach tests).

``bar_beside_hook`` puts a 13 mm bar next to a hook tip at one configuration: 6 mm out along
the hook's facing direction and 6 mm radially outwards from the backbone, its axis across
both, so the hook faces it at 45 deg with its tip 2 mm from the surface and the backbone
clear of it. World frame, m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenes.export import export_scene
from scenes.geometry import Pose, matrix_to_quat
from scenes.model import Scene, SceneObject

BAR_RADIUS_M = 0.0065
BAR_LENGTH_M = 0.10


def bar_beside_hook(hook_tip: np.ndarray, hook_dir: np.ndarray, backbone_point: np.ndarray) -> SceneObject:
    """A bar beside a hook (world frame): see the module docstring."""
    d = hook_dir / np.linalg.norm(hook_dir)
    radial = hook_tip - backbone_point
    radial -= (radial @ d) * d
    radial /= np.linalg.norm(radial)
    centre = hook_tip + 0.006 * d + 0.006 * radial
    axis = np.cross(d, radial)
    R = np.column_stack([radial, np.cross(axis, radial), axis])  # local z = the bar axis
    return SceneObject(id="bar", kind="bar", shape="capsule", pose=Pose(centre, matrix_to_quat(R)),
                       radius=BAR_RADIUS_M, length=BAR_LENGTH_M, attachable=True, diameter_m=2 * BAR_RADIUS_M,
                       axis=axis)


def write_bar_scene(path: Path, bar: SceneObject) -> Path:
    """The one-bar scene (robot base at the origin, entry direction +z) as our TOML."""
    scene = Scene(objects=[bar], base_pose=Pose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])),
                  source=str(path))
    return export_scene(scene, path)
