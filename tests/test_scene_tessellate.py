"""The trimesh-free picture meshes of primitives (scenes/tessellate.py) are trimesh's own:
the same vertices and faces, in the same order."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from scenes.geometry import Pose
from scenes.loaders import load_scene
from scenes.model import SceneObject, picture_meshes, scene_meshes


@pytest.mark.parametrize("sections", [12, 32])
def test_rack_picture_meshes_equal_trimesh(sections):
    scene = load_scene("builtin:iss-rack?seed=3")
    for (i, k, m), (i2, k2, p) in zip(scene_meshes(scene, sections), picture_meshes(scene, sections), strict=True):
        assert (i, k) == (i2, k2)
        np.testing.assert_array_equal(p.vertices, m.vertices, err_msg=i)
        np.testing.assert_array_equal(p.faces, m.faces, err_msg=i)
        np.testing.assert_array_equal(p.triangles, m.triangles, err_msg=i)


def test_primitives_in_random_poses_equal_trimesh():
    rng = np.random.default_rng(4)
    for j in range(20):
        q = rng.normal(size=4)
        pose = Pose(rng.uniform(-1, 1, 3), q / np.linalg.norm(q))
        for o in (SceneObject(f"b{j}", "panel", "box", pose, size=rng.uniform(0.01, 0.5, 3)),
                  SceneObject(f"c{j}", "bar", "cylinder", pose, radius=0.01, length=0.3),
                  SceneObject(f"k{j}", "bar", "capsule", pose, radius=0.02, length=0.2),
                  SceneObject(f"s{j}", "ball", "sphere", pose, radius=0.05)):
            m, p = o.view_mesh(10), o.picture_mesh(10)
            np.testing.assert_array_equal(p.vertices, m.vertices, err_msg=o.id)
            np.testing.assert_array_equal(p.faces, m.faces, err_msg=o.id)


def test_mesh_objects_keep_their_triangles():
    m = trimesh.creation.icosphere(subdivisions=1)
    o = SceneObject("m", "mesh", "mesh", mesh=m)
    p = o.picture_mesh()
    np.testing.assert_array_equal(p.vertices, m.vertices)
    np.testing.assert_array_equal(p.faces, m.faces)
