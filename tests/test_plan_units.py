"""Units sanity in ``tendril plan`` (issue 22): a scene whose size says its units were
mistaken is refused at once (exit 2, one line naming the file and field) instead of failing
slowly with a penetration; ``--units`` on a scene that states its own units is an error."""

from pathlib import Path

import trimesh

from planner.cli.main import main

MBM_BOX = str(Path(__file__).resolve().parent / "data/shared/external/motion_bench_maker/box/scene_box.yaml")


def _run(capsys, out, *args):
    code = main(["plan", *args, "--task", "circumnutate", "--plots", "none", "--quiet", "--out", str(out)])
    return code, capsys.readouterr().err.strip().splitlines()


def test_metre_mesh_read_as_mm_is_refused(tmp_path, capsys):
    p = tmp_path / "table.stl"
    trimesh.creation.box(extents=[1.2, 0.8, 0.75]).export(str(p))  # a table in metres
    code, err = _run(capsys, tmp_path / "out-never", "--scene", str(p), "--units", "mm")
    assert code == 2 and len(err) == 1
    assert err[0].startswith(f"tendril: error: {p}: field 'units': extent 1.2 mm") and "--units m?" in err[0]
    assert not (tmp_path / "out-never").exists()


def test_mm_mesh_read_as_metres_is_refused(tmp_path, capsys):
    p = tmp_path / "table_mm.stl"
    trimesh.creation.box(extents=[1200, 800, 750]).export(str(p))
    code, err = _run(capsys, tmp_path / "out-never", "--scene", str(p))
    assert code == 2 and len(err) == 1 and "extent 1200 m; did you mean --units mm?" in err[0]


def test_units_on_a_yaml_scene_is_an_error(tmp_path, capsys):
    code, err = _run(capsys, tmp_path / "out-never", "--scene", MBM_BOX, "--units", "mm")
    assert code == 2 and len(err) == 1
    assert "field '--units': applies to bare mesh files" in err[0] and "leave --units out" in err[0]
