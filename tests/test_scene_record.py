"""plan.json's scene load record (scenes/record.py): every file a scene is built from is
listed with its role and sha256 (a URDF's meshes, an overlay and what it includes, a TOML's
``file =`` meshes), a changed or missing one is named, and the scene reloads from the
record with the recorded units and base pose. Metres inside."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import tamper_cases as tc

from scenes.loaders import load_scene
from scenes.record import SceneRecordMismatch, file_changes, load_recorded_scene, scene_record

URDF = Path(__file__).parent / "data/shared/external/motion_bench_maker/table_bars"


def _flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[-3] ^= 0x01
    path.write_bytes(bytes(data))


def _plan(scene, units: str = "m", origin: str = "default") -> dict:
    rec = scene_record(scene, units=units, units_from="default" if units == "m" else "command-line",
                       base_pose_from=origin)
    p = scene.base_pose
    return {"scene": rec, "base_pose": {"position_m": list(p.position_m), "quaternion_xyzw": list(p.quaternion_xyzw)}}


def test_a_urdf_records_its_meshes_and_a_changed_one_is_named(tmp_path) -> None:
    d = tmp_path / "table_bars"
    shutil.copytree(URDF, d)
    scene = load_scene(str(d / "table_bars.urdf"))
    files = scene.metadata["files"]
    assert files[0]["role"] == "scene" and files[0]["path"].endswith("table_bars.urdf")
    meshes = [f for f in files if f["role"] == "urdf-mesh"]
    assert len(meshes) == 3
    assert file_changes(files) == []
    _flip(Path(meshes[1]["path"]))
    changed = file_changes(files)
    assert [(c.path, c.role, c.what) for c in changed] == [(meshes[1]["path"], "urdf-mesh", "changed")]
    with pytest.raises(SceneRecordMismatch, match="urdf-mesh"):
        load_recorded_scene(_plan(scene, origin="default"))


def test_an_overlay_records_itself_what_it_includes_and_its_mesh(tmp_path) -> None:
    tc.write_scene_files(tmp_path)
    (tmp_path / "overlay.toml").write_text('format = "tendril-scene/1"\nunits = "m"\ninclude = "wall.toml"\n')
    scene = load_scene(str(tmp_path / "overlay.toml"))
    roles = [(f["role"], Path(f["path"]).name) for f in scene.metadata["files"]]
    assert roles == [("overlay", "overlay.toml"), ("scene", "wall.toml"), ("mesh", "wall_mm.stl")]
    rec = scene_record(scene)
    assert rec["overlays"] == [{"source": str(tmp_path / "overlay.toml"), "include": "wall.toml", "attachable": []}]
    (tmp_path / "wall_mm.stl").unlink()
    assert [c.what for c in file_changes(rec["files"])] == ["missing"]


def test_a_mm_mesh_reloads_in_mm_from_the_record(tmp_path) -> None:
    tc.write_scene_files(tmp_path)
    scene = load_scene(str(tmp_path / "wall_mm.stl"), units="mm")
    again = load_recorded_scene(_plan(scene, units="mm"))
    lo, hi = again.bounds()
    np.testing.assert_allclose(lo, [0.055, -0.2, 0.0], atol=1e-9)
    np.testing.assert_allclose(hi, [0.065, 0.2, 0.7], atol=1e-9)
    with pytest.raises(SceneRecordMismatch, match="did you mean --units mm"):
        load_recorded_scene(_plan(scene, units="m"))
