"""The issue's units case, through the independent check: a plan against a millimetre mesh
(a 10 x 400 x 700 mm wall whose near face is 55 mm from the entry axis, planned with
``--units mm``) passes only when plan.json's record says "mm" (as the plan writes it); a record edited to
"m" reloads a 700 m wall, which the record's reload refuses. Units: mm in
the mesh file, m in the scene."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from planner.cli.main import main as tendril
from planner.independent.check import check_folder


def _set_units(folder: Path, units: str) -> None:
    plan = json.loads((folder / "plan.json").read_text())
    plan["scene"]["units"] = units
    (folder / "plan.json").write_text(json.dumps(plan))


@pytest.mark.slow
def test_a_millimetre_mesh_passes_only_in_millimetres(tmp_path: Path) -> None:
    import trimesh

    wall = trimesh.creation.box(extents=[10.0, 400.0, 700.0])
    wall.apply_translation([60.0, 0.0, 700.0])
    stl = tmp_path / "wall_mm.stl"
    wall.export(stl)
    out = tmp_path / "plan"
    assert tendril(["plan", "--scene", str(stl), "--units", "mm", "--task", "circumnutate", "--method", "optimal",
                    "--plots", "none", "--out", str(out)]) == 0
    assert json.loads((out / "plan.json").read_text())["scene"]["units"] == "mm"   # the record
    ok = check_folder(out)
    assert ok.ok, ok.text()
    assert 0.0 < ok.figures["min_clearance_mm"] < 55.0
    _set_units(out, "m")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # the loader's "extent 700 m; did you mean --units mm?"
        wrong = check_folder(out)
    # reloaded in metres the wall is 700 m tall: the record's reload refuses it, naming the units
    assert not wrong.ok
    assert any('recorded units "m"' in p and "did you mean --units mm" in p for p in wrong.problems), wrong.text()
