"""Meshes keep what they are (issue 13 part 2): ids from the file's names, our glTF extras round
trip, attachable features from geometry (cylinder fits), overlays and reasons.  Metres."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenes import SceneInputError, build_iss_rack, export_scene, load_scene
from scenes.features import detect_bar, explain_feature, fit_cylinders, mark_attachable

MBM = Path("/work/shared/external/motion_bench_maker")


def _angle_deg(a, b):
    return float(np.degrees(np.arccos(min(1.0, abs(float(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b))))))


@pytest.mark.parametrize("seed", [0, 3])
def test_glb_round_trip_keeps_ids_kinds_and_features_exactly(tmp_path, seed):
    s = build_iss_rack(seed)
    p = export_scene(s, tmp_path / f"rack{seed}.glb")
    m = load_scene(str(p))
    assert sorted((o.id, o.kind) for o in m.objects) == sorted((o.id, o.kind) for o in s.objects)
    fb = {f.id: f for f in s.attachable_features()}
    fm = {f.id: f for f in m.attachable_features()}
    assert sorted(fb) == sorted(fm) and len(fb) >= 4
    for k, f in fb.items():
        g = fm[k]
        assert g.diameter_m == f.diameter_m and g.kind == f.kind
        assert np.array_equal(g.axis, f.axis) and np.array_equal(g.p0, f.p0) and np.array_equal(g.p1, f.p1)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_stripped_rack_features_found_by_geometry(tmp_path, seed):
    s = build_iss_rack(seed)
    p = export_scene(s, tmp_path / f"bare{seed}.glb", extras=False)
    raw = trimesh.load(str(p))
    assert not any(g.metadata.get("tendril") for g in raw.geometry.values())  # really stripped
    m = load_scene(str(p))
    fb = {f.id: f for f in s.attachable_features()}
    fm = {f.id: f for f in m.attachable_features()}
    assert sorted(fm) == sorted(fb)  # every built-in feature, nothing else
    for k, f in fb.items():
        g = fm[k]
        assert abs(g.diameter_m - f.diameter_m) <= 0.5e-3
        assert _angle_deg(g.axis, f.axis) <= 1.0
        # centre line: same segment (either direction), within 1 mm
        e = min(np.linalg.norm(g.p0 - f.p0) + np.linalg.norm(g.p1 - f.p1),
                np.linalg.norm(g.p0 - f.p1) + np.linalg.norm(g.p1 - f.p0))
        assert e <= 2e-3
    kinds = {o.id: o.kind for o in s.objects}
    assert not any(kinds[o.id] in ("panel", "post", "locker", "drawer") for o in m.objects if o.attachable)


def test_no_false_feature_on_panels_boxes_and_box_section_tracks():
    s = build_iss_rack(0)
    for o in s.objects:
        if o.shape == "box":
            mesh = trimesh.Trimesh(o.view_mesh().vertices, o.view_mesh().faces, process=True)
            assert fit_cylinders(mesh) == [], o.id
    # the 20 x 8 mm seat-track section that the old PCA test took for a 21.5 mm cylinder
    track = trimesh.creation.box(extents=[0.02, 0.008, 1.98])
    assert detect_bar(track) is None


def test_handrail_fused_with_standoffs_is_found():
    s = build_iss_rack(0)
    rail = s.object("handrail_left")
    parts = [rail.view_mesh(32)] + [s.object(f"handrail_left_standoff{j}").view_mesh() for j in (0, 1)]
    fused = trimesh.boolean.union(parts, engine="manifold")
    assert fused.body_count == 1
    f = detect_bar(fused)
    assert f is not None
    assert abs(f.diameter_m - 0.025) <= 0.5e-3
    assert _angle_deg(f.axis, rail.axis) <= 1.0
    assert abs(f.length_m - rail.length) <= 0.01


def test_cylinder_fit_against_analytic_random_pose():
    rng = np.random.default_rng(4)
    T = trimesh.transformations.random_rotation_matrix(rng.random(3))
    T[:3, 3] = rng.normal(size=3)
    cyl = trimesh.creation.cylinder(radius=0.0061, height=0.3, sections=48, transform=T)
    f = detect_bar(cyl)
    assert f is not None
    assert abs(f.diameter_m - 0.0122) < 1e-6 and _angle_deg(f.axis, T[:3, 2]) < 1e-4
    np.testing.assert_allclose(0.5 * (f.p0 + f.p1), T[:3, 3], atol=1e-6)
    assert abs(f.length_m - 0.3) < 1e-6


def test_obj_groups_name_the_objects(tmp_path):
    a = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    b = trimesh.creation.cylinder(radius=0.007, height=0.4, sections=32)
    b.apply_translation([0.5, 0, 0])
    lines = []
    off = 1
    for name, m in (("crate", a), ("rail", b)):
        lines.append(f"o {name}")
        lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in m.vertices]
        lines += [f"f {i + off} {j + off} {k + off}" for i, j, k in m.faces]
        off += len(m.vertices)
    p = tmp_path / "parts.obj"
    p.write_text("\n".join(lines) + "\n")
    s = load_scene(str(p))
    assert sorted(o.id for o in s.objects) == ["crate", "rail"]
    assert [f.id for f in s.attachable_features()] == ["rail"]


def test_overlay_marks_ids_and_explains_too_thick(tmp_path):
    s = build_iss_rack(0)
    export_scene(s, tmp_path / "bare.glb", extras=False)
    (tmp_path / "ov.toml").write_text('format = "tendril-scene/1"\nunits = "m"\ninclude = "bare.glb"\n'
                                      'attachable = ["cavity_cable_0.2"]\n')
    m = load_scene(str(tmp_path / "ov.toml"))
    ids = [f.id for f in m.attachable_features()]
    assert "cavity_cable_0.2" in ids and "entry_bar" in ids
    (tmp_path / "scene_tall.yaml").write_text((MBM / "bookshelf" / "scene_tall.yaml").read_text())
    (tmp_path / "bad.toml").write_text('format = "tendril-scene/1"\nunits = "m"\ninclude = "scene_tall.yaml"\n'
                                       'attachable = ["Can5"]\n')
    with pytest.raises(SceneInputError, match=r"bad.toml: field 'attachable': object 'Can5' is 60.0 mm thick.*8-30 mm"):
        load_scene(str(tmp_path / "bad.toml"))
    (tmp_path / "unknown.toml").write_text('format = "tendril-scene/1"\nunits = "m"\ninclude = "scene_tall.yaml"\n'
                                           'attachable = ["nope"]\n')
    with pytest.raises(SceneInputError, match="no object 'nope'"):
        load_scene(str(tmp_path / "unknown.toml"))


def test_mark_attachable_and_reasons_on_motion_bench_maker():
    t = load_scene(str(MBM / "bookshelf" / "scene_tall.yaml"))
    assert t.attachable_features() == []
    msg = explain_feature(t)
    assert "8-30 mm" in msg and "Can5 60.0 mm" in msg
    assert explain_feature(t, "Can5") == "'Can5' is 60.0 mm thick; the hookable range is 8-30 mm"
    assert "box" in explain_feature(t, "shelf_top")
    with pytest.raises(SceneInputError, match="'shelf_top' is a box"):
        mark_attachable(t, ["shelf_top"])
    with pytest.raises(SceneInputError, match="--attachable: field 'attachable': object 'Can5' is 60.0 mm"):
        mark_attachable(t, ["Can5"])
