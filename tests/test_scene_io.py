"""Scene files: TOML round trip, exports, MotionBenchMaker loaders, bad input, CLI."""

import argparse
import glob
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from planner.cli import scene as cli_scene
from scenes import (
    CollisionWorld,
    SceneInputError,
    SceneUnitsWarning,
    build_iss_rack,
    export_scene,
    format_scene_info,
    load_scene,
    parse_base_pose,
    scene_to_toml_bytes,
)
from scenes.geometry import quat_to_matrix

MBM = Path(__file__).resolve().parent / "data" / "shared" / "external" / "motion_bench_maker"
YAMLS = sorted(glob.glob(str(MBM / "*" / "*.yaml")))


def test_toml_round_trip_and_exports(tmp_path):
    s = build_iss_rack(5)
    p = tmp_path / "rack.toml"
    export_scene(s, p)
    assert p.read_bytes() == scene_to_toml_bytes(s)
    s2 = load_scene(str(p))
    assert scene_to_toml_bytes(s2) == p.read_bytes()
    assert len(s2.objects) == len(s.objects)
    np.testing.assert_allclose(s2.base_pose.position_m, s.base_pose.position_m, atol=1e-9)
    assert [f.id for f in s2.attachable_features()] == [f.id for f in s.attachable_features()]
    for ext in (".glb", ".stl", ".obj"):
        export_scene(s, tmp_path / f"rack{ext}")
    g = trimesh.load(str(tmp_path / "rack.glb"))
    assert "entry_bar" in set(g.graph.nodes_geometry)
    m = load_scene(str(tmp_path / "rack.stl"))
    np.testing.assert_allclose(m.bounds(), s.bounds(), atol=1e-6)
    assert not list(tmp_path.glob(".rack*"))  # no temp files left


def test_toml_mm_capsule_chain_and_mesh(tmp_path):
    trimesh.creation.box(extents=[100, 100, 100]).export(str(tmp_path / "cube.stl"))
    (tmp_path / "s.toml").write_text(
        'format = "tendril-scene/1"\nunits = "mm"\nframe = "world"\nseed = 0\n'
        "[base_pose]\nposition = [0, 0, -500]\nquaternion_xyzw = [0, 0, 0, 1]\n"
        '[[objects]]\nid = "c"\nkind = "cable"\nshape = "capsule_chain"\nradius = 5\n'
        "points = [[0, 0, 0], [0, 0, 100], [100, 0, 100]]\n"
        '[[objects]]\nid = "m"\nkind = "mesh"\nshape = "mesh"\nfile = "cube.stl"\nscale = 1.0\nsolid = true\n'
        '[[objects]]\nid = "bar"\nkind = "bar"\nshape = "cylinder"\nradius = 6\nlength = 300\n'
        "position = [0, 300, 0]\nquaternion_xyzw = [0, 0, 0, 1]\nattachable = true\ndiameter = 12\n"
    )
    s = load_scene(str(tmp_path / "s.toml"))
    assert [o.id for o in s.objects] == ["c.0", "c.1", "m", "bar"]
    assert s.objects[0].radius == pytest.approx(0.005) and s.objects[1].length == pytest.approx(0.1)
    np.testing.assert_allclose(s.object("m").mesh.extents, [0.1, 0.1, 0.1])
    assert s.base_pose.position_m[2] == pytest.approx(-0.5)
    f = s.attachable_features()
    assert len(f) == 1 and f[0].diameter_m == pytest.approx(0.012)
    np.testing.assert_allclose(f[0].p0, [0, 0.3, -0.15])
    out = tmp_path / "again.toml"
    export_scene(s, out)
    assert scene_to_toml_bytes(load_scene(str(out))) == out.read_bytes()


def _yaml_expected(path):
    d = yaml.safe_load(open(path))
    n = 0
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for co in d["world"]["collision_objects"]:
        for pr, po in zip(co["primitives"], co["primitive_poses"], strict=True):
            n += 1
            R = quat_to_matrix(po["orientation"])
            if pr["type"] == "box":
                m = trimesh.creation.box(extents=pr["dimensions"])
            else:
                m = trimesh.creation.cylinder(radius=pr["dimensions"][1], height=pr["dimensions"][0], sections=256)
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = po["position"]
            m.apply_transform(T)
            lo, hi = np.minimum(lo, m.bounds[0]), np.maximum(hi, m.bounds[1])
    return n, np.array([lo, hi])


@pytest.mark.parametrize("path", YAMLS, ids=[Path(p).name for p in YAMLS])
def test_motion_bench_maker_yaml(path):
    n, b = _yaml_expected(path)
    s = load_scene(path)
    assert len(s.objects) == n
    np.testing.assert_allclose(s.bounds(), b, atol=1e-4)
    assert len(s.sha256) == 64
    CollisionWorld(s)


def test_motion_bench_maker_urdf_table_bars():
    comps = []
    for name in ("shelves", "left_bars", "right_bars"):
        m = trimesh.load(str(MBM / "table_bars" / "meshes" / f"{name}.stl"))
        comps += m.split(only_watertight=False)
    lo = np.min([c.bounds[0] for c in comps], axis=0)
    hi = np.max([c.bounds[1] for c in comps], axis=0)
    s = load_scene(str(MBM / "table_bars" / "table_bars.urdf"))
    assert len(s.objects) == len(comps)
    np.testing.assert_allclose(s.bounds(), [lo, hi], atol=1e-6)
    # the four bars are 72 mm thick: outside the 8-30 mm range a prickle can hook (issue 3),
    # so none is attachable, while a thin cylinder in the same kind of file would be
    assert s.attachable_features() == []
    thin = trimesh.creation.cylinder(radius=0.01, height=0.6)
    from scenes.meshes import detect_cylinder_feature
    assert detect_cylinder_feature(thin) is not None
    # every mesh component became convex pieces for collision
    assert all(o.convex_pieces for o in s.objects)


def test_table_bars_documented_base_pose():
    """The base pose documented in docs/scenes.md: straight robot clear, bars within reach."""
    bp = parse_base_pose("-1.1,0.3875,0.3,0,0.7071068,0,0.7071068")
    s = load_scene(str(MBM / "table_bars" / "table_bars.urdf"), base_pose=bp)
    e = s.entry_direction
    np.testing.assert_allclose(e, [1, 0, 0], atol=1e-6)
    o = s.base_pose.position_m
    w = CollisionWorld(s)
    assert w.min_distance(o[None, None], (o + 1.004 * e)[None, None], 0.008)[0] > 0.02
    # the left bars' axes (x, y) = (0.017, 0.345) and (0.145, 0.43), from the STL
    bars = [np.array([0.017, 0.345, o[2]]), np.array([0.145, 0.43, o[2]])]
    reach = [np.linalg.norm(b - o) for b in bars]
    assert all(1.0 <= r <= 1.33 for r in reach)


def _toml(tmp_path, body, units='units = "m"\n'):
    p = tmp_path / "bad.toml"
    p.write_text('format = "tendril-scene/1"\n' + units + body)
    return str(p)


BOX = '[[objects]]\nid = "a"\nkind = "locker"\nshape = "box"\n'


@pytest.mark.parametrize(
    "body,units,field",
    [
        (BOX + "size = [1, 1, 1]\nquaternion_xyzw = [0, 0, 1]\n", None, "quaternion_xyzw"),
        (BOX + "size = [1, 1, 1]\nquaternion_xyzw = [0, 0, 0, 0]\n", None, "quaternion_xyzw"),
        (BOX + "size = [1, -1, 1]\n", None, "size[1]"),
        (BOX + 'size = [1, "a", 1]\n', None, "size[1]"),
        ('[[objects]]\nid = "a"\nkind = "x"\nshape = "sphere"\nradius = "big"\n', None, "radius"),
        (BOX + "size = [1, 1, 1]\n" + BOX + "size = [1, 1, 1]\n", None, "a"),
        (BOX + "size = [1, 1, 1]\n", 'units = "ft"\n', "units"),
        (BOX + "size = [1, 1, 1]\n", "", "units"),
        ('[[objects]]\nid = "a"\nkind = "x"\nshape = "blob"\n', None, "shape"),
    ],
)
def test_bad_toml_inputs(tmp_path, body, units, field):
    path = _toml(tmp_path, body, 'units = "m"\n' if units is None else units)
    with pytest.raises(SceneInputError) as ei:
        load_scene(path)
    msg = str(ei.value)
    assert "\n" not in msg and "bad.toml" in msg and field in msg


def test_bad_files(tmp_path):
    cases = []
    cases.append((str(tmp_path / "missing.toml"), "file"))
    (tmp_path / "dir.stl").mkdir()
    cases.append((str(tmp_path / "dir.stl"), "file"))
    (tmp_path / "x.xyz").write_text("1")
    cases.append((str(tmp_path / "x.xyz"), "extension"))
    (tmp_path / "empty.obj").write_text("# nothing\n")
    cases.append((str(tmp_path / "empty.obj"), "faces"))
    (tmp_path / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    cases.append((str(tmp_path / "nan.obj"), "vertices"))
    for spec, field in cases:
        with pytest.raises(SceneInputError) as ei:
            load_scene(spec)
        assert field in str(ei.value) and "\n" not in str(ei.value), (spec, str(ei.value))
    with pytest.raises(SceneInputError, match="units"):
        load_scene(str(tmp_path / "nan.obj"), units="inch")
    with pytest.raises(SceneInputError, match="base_pose"):
        parse_base_pose("1,2")
    with pytest.raises(SceneInputError, match="quaternion"):
        parse_base_pose("1,2,3,0,0,0,0")


def test_units_warning(tmp_path):
    path = _toml(tmp_path, BOX + "size = [1050, 860, 2000]\nposition = [0, 430, 1000]\n")
    with pytest.warns(SceneUnitsWarning, match="extent 2000 m; did you mean"):
        load_scene(path)
    trimesh.creation.box(extents=[1050, 860, 2000]).export(str(tmp_path / "rack_mm.stl"))
    with pytest.warns(SceneUnitsWarning, match="--units mm"):
        load_scene(str(tmp_path / "rack_mm.stl"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = load_scene(str(tmp_path / "rack_mm.stl"), units="mm")
    np.testing.assert_allclose(s.bounds()[1] - s.bounds()[0], [1.05, 0.86, 2.0])


def test_base_pose_precedence(tmp_path):
    p = parse_base_pose("0.1,0.2,0.3")
    np.testing.assert_allclose(p.quaternion_xyzw, [0, 0, 0, 1])
    s = load_scene(YAMLS[0])
    np.testing.assert_allclose(s.base_pose.position_m, 0)  # default
    s = load_scene(YAMLS[0], base_pose=p)
    np.testing.assert_allclose(s.base_pose.position_m, [0.1, 0.2, 0.3])
    r = load_scene("builtin:iss-rack?seed=1", base_pose=p)  # scene's own wins
    assert r.base_pose.position_m[1] < -0.49


def test_cli_build_and_info(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    cli_scene.register(parser.add_subparsers(dest="cmd"))
    for ext in (".toml", ".glb", ".stl", ".obj"):
        out = tmp_path / f"r{ext}"
        args = parser.parse_args(["scene", "build", "--preset", "iss-rack", "--seed", "2", "--out", str(out)])
        assert args.func(args) == 0 and out.is_file()
    assert (tmp_path / "r.toml").read_bytes() == scene_to_toml_bytes(build_iss_rack(2))
    args = parser.parse_args(["scene", "info", str(tmp_path / "r.toml")])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "entry_bar" in text and "attachable features" in text and "triangles:" in text
    args = parser.parse_args(["scene", "info", str(MBM / "box" / "scene_box.yaml"), "--base-pose", "0,0,0.5"])
    assert args.func(args) == 0
    args = parser.parse_args(["scene", "build", "--out", str(tmp_path / "r.txt")])
    with pytest.raises(SceneInputError, match="--out"):
        args.func(args)
    assert "base_pose" in format_scene_info(build_iss_rack(0))


def test_convex_decomposition_of_non_convex_mesh(tmp_path):
    a = trimesh.creation.box(extents=[0.4, 0.1, 0.1])
    b = trimesh.creation.box(extents=[0.1, 0.1, 0.4])
    b.apply_translation([0.15, 0, 0.15])
    L = trimesh.boolean.union([a, b], engine="manifold")
    L.export(str(tmp_path / "L.stl"))
    s = load_scene(str(tmp_path / "L.stl"))
    (o,) = s.objects
    assert len(o.convex_pieces) >= 2 and all(p.is_convex for p in o.convex_pieces)
    vol = sum(p.volume for p in o.convex_pieces)
    assert L.volume - 1e-9 <= vol <= 1.2 * L.volume
    w = CollisionWorld(s)
    # a capsule in the concave corner: clear of the L, though inside its convex hull
    p0 = np.array([[[0.05, 0.0, 0.12]]])
    d = w.min_distance(p0, p0 + [0, 0, 0.01], 0.01)[0]
    assert 0 < d < 0.06
