"""Our own GLB exports read without trimesh (scenes.meshes.read_own_glb) give exactly the
objects the trimesh reader gives: ids, kinds, features, and every mesh and convex piece
vertex for vertex; any other GLB is left to trimesh."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from scenes import build_iss_rack
from scenes.export import export_scene
from scenes.meshes import _body_count, read_own_glb
from scenes.tessellate import TriangleMesh
from scenes.toml_io import CONVEX_SHAPES, mesh_objects


def _objects(path, own: bool):
    return mesh_objects(path, 1.0, str(path), path.stem, file_ref=path.name, scale=1.0, names_from_file=True,
                        own_glb=own)


@pytest.mark.parametrize("seed", [0, 2])
def test_own_reader_gives_the_trimesh_objects(tmp_path, seed):
    p = export_scene(build_iss_rack(seed), tmp_path / f"rack{seed}.glb")
    new, old = _objects(p, True), _objects(p, False)
    assert all(isinstance(o.mesh, TriangleMesh) for o in new)
    assert all(isinstance(o.mesh, trimesh.Trimesh) for o in old)
    assert [o.id for o in new] == [o.id for o in old]
    for a, b in zip(new, old, strict=True):
        assert (a.kind, a.shape, a.solid, a.attachable, a.mesh_file, a.mesh_component) == \
            (b.kind, b.shape, b.solid, b.attachable, b.mesh_file, b.mesh_component)
        for x, y in [(a.mesh, b.mesh), *zip(a.convex_pieces, b.convex_pieces, strict=True)]:
            np.testing.assert_array_equal(x.vertices, y.vertices)
            assert x.vertices.dtype == y.vertices.dtype
            np.testing.assert_array_equal(x.faces, y.faces)
            np.testing.assert_array_equal(x.bounds, y.bounds)
        for f in ("diameter_m", "axis", "feature_p0", "feature_p1"):
            np.testing.assert_array_equal(np.asarray(getattr(a, f), float), np.asarray(getattr(b, f), float))
        np.testing.assert_array_equal(a.view_mesh().vertices, b.view_mesh().vertices)
    assert sum(o.attachable for o in new) >= 5


def test_other_files_are_left_to_trimesh(tmp_path):
    rack = build_iss_rack(0)
    bare = export_scene(rack, tmp_path / "bare.glb", extras=False)  # no extras: not ours
    assert read_own_glb(bare, 1.0, CONVEX_SHAPES) is None
    ours = export_scene(rack, tmp_path / "rack.glb")
    assert read_own_glb(ours, 1.0, CONVEX_SHAPES - {"capsule"}) is None  # a shape not known convex
    two = trimesh.util.concatenate([trimesh.creation.box(), trimesh.creation.box(transform=np.diag([1, 1, 1, 1.0])
                                                                                  + np.eye(4, k=3) * 3)])
    two.metadata = {"tendril": {"id": "two", "kind": "panel", "shape": "box", "attachable": False}}
    sc = trimesh.Scene()
    sc.add_geometry(two, node_name="two", geom_name="two")
    (tmp_path / "two.glb").write_bytes(sc.export(file_type="glb"))
    assert read_own_glb(tmp_path / "two.glb", 1.0, CONVEX_SHAPES) is None  # two bodies
    (tmp_path / "junk.glb").write_bytes(b"glTF" + bytes(40))
    assert read_own_glb(tmp_path / "junk.glb", 1.0, CONVEX_SHAPES) is None


@pytest.mark.parametrize("n", [1, 2, 5])
def test_body_count_is_trimesh_body_count(n):
    rng = np.random.default_rng(n)
    parts = [trimesh.creation.icosphere(subdivisions=2).apply_translation(rng.normal(size=3) * 5) for _ in range(n)]
    m = trimesh.util.concatenate(parts)
    perm = rng.permutation(len(m.vertices))  # labels far from their component's order
    inv = np.argsort(perm)
    m = trimesh.Trimesh(m.vertices[perm], inv[m.faces], process=False)
    assert _body_count(np.asarray(m.faces), len(m.vertices)) == m.body_count == n
