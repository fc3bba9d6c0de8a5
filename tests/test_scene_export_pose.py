"""Mesh exports keep what the scene says besides its triangles (scenes/sidecar.py): the base
pose, object ids, kinds and attachable features (GLB extras; an STL/OBJ sidecar), read back
by the loader, so a rack exported with ``tendril scene build`` plans as the built-in one.
Metres."""

import subprocess
import sys

import numpy as np
import pytest

from planner.methods import plan
from planner.options import plan_request
from scenes import SceneInputError, build_iss_rack, export_scene, load_scene
from scenes.sidecar import sidecar_path


def _same_objects(a, b):
    assert sorted((o.id, o.kind, bool(o.attachable)) for o in a.objects) == sorted(
        (o.id, o.kind, bool(o.attachable)) for o in b.objects)
    fa, fb = (sorted(s.attachable_features(), key=lambda f: f.id) for s in (a, b))
    for x, y in zip(fa, fb, strict=True):
        assert x.diameter_m == pytest.approx(y.diameter_m, abs=1e-9)
        np.testing.assert_allclose([x.p0, x.p1], [y.p0, y.p1], atol=1e-9)


@pytest.mark.parametrize("ext", [".glb", ".stl", ".obj"])
def test_export_keeps_base_pose_names_and_features(tmp_path, ext):
    s = build_iss_rack(7)
    p = export_scene(s, tmp_path / f"rack7{ext}")
    back = load_scene(str(p))
    assert back.base_pose_given
    np.testing.assert_allclose(back.base_pose.position_m, s.base_pose.position_m, atol=1e-12)
    np.testing.assert_allclose(back.base_pose.quaternion_xyzw, s.base_pose.quaternion_xyzw, atol=1e-12)
    _same_objects(s, back)
    assert sidecar_path(p).is_file() == (ext != ".glb")
    # the world box of each object is the primitive's (tessellation lies inside it)
    by_id = {q.id: q for q in back.objects}
    for o in s.objects:
        q = by_id[o.id]
        assert np.all(q.bounds()[0] >= o.bounds()[0] - 1e-6) and np.all(q.bounds()[1] <= o.bounds()[1] + 1e-6)


def test_sidecar_of_other_bytes_is_not_applied(tmp_path):
    p = export_scene(build_iss_rack(7), tmp_path / "rack7.stl")
    side = sidecar_path(p)
    export_scene(build_iss_rack(8), tmp_path / "other.stl")
    p.write_bytes((tmp_path / "other.stl").read_bytes())  # the mesh changed, its sidecar did not
    with pytest.warns(UserWarning, match="not applied"):
        back = load_scene(str(p))
    assert not back.base_pose_given and side.is_file()


def test_units_contradicting_the_file_are_refused(tmp_path):
    p = export_scene(build_iss_rack(7), tmp_path / "rack7.glb")
    with pytest.raises(SceneInputError, match="lengths are in m"):
        load_scene(str(p), units="mm")


def test_exported_rack_plans_as_the_builtin_one(tmp_path):
    """The issue's commands: build rack 7 as a GLB, plan attach on it; the plan is ok and the
    built-in rack's within the tessellation (32-gon cylinders: below 0.5 mm)."""
    out = tmp_path / "rack7.glb"
    cli = [sys.executable, "-c", "from planner.cli import main; raise SystemExit(main())"]
    r = subprocess.run([*cli, "scene", "build", "--preset", "iss-rack", "--seed", "7", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    builtin = plan(plan_request(scene="builtin:iss-rack?seed=7", task="attach"))
    exported = plan(plan_request(scene=str(out), task="attach"))
    assert builtin.status == exported.status == "ok"
    assert exported.attachment["feature"] == builtin.attachment["feature"] == "entry_bar"
    assert len(exported.t) == len(builtin.t) and exported.t[-1] == pytest.approx(builtin.t[-1], abs=1e-9)
    np.testing.assert_allclose(exported.lengths, builtin.lengths, atol=0.5e-3)
    np.testing.assert_allclose(exported.tip, builtin.tip, atol=0.5e-3)
