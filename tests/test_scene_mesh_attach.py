"""Issue 13 part 2, end to end: ``attach`` on the exported rack mesh, with and without our glTF
extras, gives the same status and target feature as on ``builtin:iss-rack`` (seeds 0-4).

The only test of the scenes package that goes through the planner (public API
``planner.methods.plan`` with ``PlanRequest``); one problem cache serves every plan."""

import pytest

from planner.core.plan_types import PlanRequest  # noqa: E402
from planner.methods import plan  # noqa: E402
from planner.optimal.cache import ProblemCache  # noqa: E402
from planner.optimal.params import OptimalOptions  # noqa: E402
from scenes import build_iss_rack, export_scene, load_scene
from tendril_model import load_robot  # noqa: E402

CACHE = ProblemCache()


def _attach(scene):
    req = PlanRequest(scene=scene, robot=load_robot(None), task="attach", method="optimal",
                      optimal=OptimalOptions())
    res = plan(req, CACHE)
    return res.status, (res.attachment or {}).get("feature")


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_attach_on_exported_rack_matches_builtin(tmp_path, seed):
    rack = build_iss_rack(seed)
    ref = _attach(rack)
    assert ref[0] == "ok" and ref[1] is not None
    variants = [("bare", False)] + ([("extras", True)] if seed in (0, 4) else [])
    for name, extras in variants:
        p = export_scene(rack, tmp_path / f"{name}{seed}.glb", extras=extras)
        mesh = load_scene(str(p), base_pose=rack.base_pose)
        assert _attach(mesh) == ref, (name, seed)
