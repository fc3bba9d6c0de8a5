"""Attachment is the truth of the schedule's last row, for both prickle designs and both
methods (issue 11, part 2).

Each plan is written as a plan folder and passes ``tendril verify``; then its final hook
state is re-derived from ``schedule.csv``'s own counts: counts -> tendon lengths (the file's
counts per mm and the zero reference) -> shape -> hook points, with the hook-to-bar distance
and facing angle computed here with plain numpy, not with the planner's contact code.
"""

from __future__ import annotations

import csv
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from attach_scenes import bar_beside_hook, write_bar_scene

from planner.cli.main import main as tendril
from planner.core.engage import engaging_hooks
from planner.core.plan_types import Context, PlanRequest
from planner.heuristic.method import heuristic_trajectory
from planner.heuristic.sequence import HeuristicOptions
from planner.methods import plan
from planner.optimal.cache import ProblemCache
from planner.optimal.params import OptimalOptions
from planner.output.plan_folder import write_plan_folder
from scenes.loaders import load_scene
from tendril_model import Actuation, TendrilModel, parse_robot
from tendril_model.description import default_robot_text

DATA = Path(__file__).resolve().parent / "data"
HEURISTIC = HeuristicOptions(sections=("tip",), cycles=3)
OPTIMAL = OptimalOptions()
CACHE = ProblemCache(size=2)


def robot(design: str):
    doc = tomllib.loads(default_robot_text())
    doc["prickles"]["design"] = design
    return parse_robot(doc, source=f"test:{design}")


def final_hooks_from_schedule(folder: Path, model: TendrilModel) -> tuple[np.ndarray, np.ndarray]:
    """Hook tips (H, 3) and facing directions (H, 3), robot frame = world frame here (base at
    the origin, no rotation), of the schedule's last row."""
    with open(folder / "schedule.csv") as f:
        last = list(csv.DictReader(f))[-1]
    counts = np.array([int(last[f"motor_{m}"]) for m in range(9)], float)
    meta = json.loads((folder / "schedule.json").read_text())
    act = Actuation(model)
    payout = counts / (np.array(meta["counts_per_mm"]) * 1e3 * meta["count_sign"])   # m, motor order
    lengths = payout[act.motor_of_tendon] + act.zero_lengths()
    q = np.asarray(model.q_from_lengths(lengths)).ravel()
    P, D = (np.asarray(a).T for a in model.prickles(q))
    return P, D


def hook_to_bar(P: np.ndarray, D: np.ndarray, bar: dict) -> tuple[np.ndarray, np.ndarray]:
    """Surface distance (m) and facing angle (deg) of each hook to a bar segment p0-p1."""
    p0, p1, r = np.array(bar["p0"]), np.array(bar["p1"]), 0.5 * bar["diameter_m"]
    u = np.clip((P - p0) @ (p1 - p0) / ((p1 - p0) @ (p1 - p0)), 0.0, 1.0)
    to_axis = p0 + u[:, None] * (p1 - p0) - P
    dist = np.linalg.norm(to_axis, axis=1)
    cosang = np.einsum("ij,ij->i", D, to_axis) / dist
    return dist - r, np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))


def check_folder(folder: Path, res, scene, release: bool) -> None:
    assert tendril(["verify", str(folder)]) == 0
    planned = json.loads((folder / "plan.json").read_text())
    att = planned["attachment"]
    bar = next(f for f in scene.attachable_features() if f.id == att["feature"])
    surface, facing = hook_to_bar(*final_hooks_from_schedule(folder, TendrilModel(res.request.robot)),
                                  {"p0": bar.p0, "p1": bar.p1, "diameter_m": bar.diameter_m})
    capture = res.request.robot.prickles.capture_distance_m
    holds = (surface <= capture) & (facing <= 60.0)
    names = TendrilModel(res.request.robot).prickle_names
    assert att["engaged"] == bool(holds.any()) == (not release)
    assert planned["metrics"]["attached"] == att["engaged"]
    assert att["released"] == release and (att["release_t_s"] is not None) == release
    if not release:
        h = names.index(att["prickle"])
        assert surface[h] == pytest.approx(att["hook_distance_m"], abs=1e-9)
        assert facing[h] == pytest.approx(att["facing_angle_deg"], abs=1e-6)
        assert sorted({n.rsplit("_hook", 1)[0] for n, held in zip(names, holds, strict=True) if held}) == \
            att["prickle_sets"]


def heuristic_bar_scene(tmp_path: Path, rob, releases: tuple[bool, ...]) -> Path:
    """A bar beside the engaging hook at a knot of the heuristic's sweep in the open scene,
    at the first of a few knots where the heuristic's attach, and its attach and release,
    are ok (the sweep may cross the bar's place earlier on, or the release swing into it;
    those scenes are skipped)."""
    ctx = Context(PlanRequest(scene=load_scene(str(DATA / "optimal_open.toml")), robot=rob,
                              task="circumnutate", method="heuristic"))
    ht = heuristic_trajectory(ctx, HEURISTIC, 0.1)
    Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, ctx.act.lengths_from_payout(ht.payout_m))[0]
    P, D = ctx.rw.prickles(Q)
    for frac in (0.7, 0.95, 0.9, 0.8, 0.6, 0.5):
        k = int(frac * (len(Q) - 1))
        backbone = ctx.rw.backbone(Q[k:k + 1])[0]
        for h in engaging_hooks(ctx.model)[:2]:
            near = backbone[np.argmin(np.linalg.norm(backbone - P[k, h], axis=1))]
            path = write_bar_scene(tmp_path / f"bar_{k}_{h}.toml", bar_beside_hook(P[k, h], D[k, h], near))
            if all(plan(PlanRequest(scene=load_scene(str(path)), robot=rob, task="attach", method="heuristic",
                                    heuristic=HEURISTIC, release=release)).ok for release in releases):
                return path
    pytest.fail("no knot of the heuristic's sweep gives a scene where its attach succeeds")


@pytest.mark.parametrize("design", ["ring", "opposed"])
@pytest.mark.parametrize("method", ["optimal", "heuristic"])
def test_final_attachment_from_the_schedule(tmp_path: Path, design: str, method: str) -> None:
    rob = robot(design)
    # Beside the bars placed on the heuristic's sweep, the release swings the bent tip into
    # the bar (ring) or carries the tip set onto it (opposed), so those check the attach alone.
    releases = (False,) if method == "heuristic" else (False, True)
    scene_path = DATA / "optimal_one_bar.toml" if method == "optimal" else heuristic_bar_scene(tmp_path, rob,
                                                                                                 releases)
    for release in releases:
        scene = load_scene(str(scene_path))
        res = plan(PlanRequest(scene=scene, robot=rob, task="attach", method=method, heuristic=HEURISTIC,
                               optimal=OPTIMAL, release=release), CACHE)
        assert res.ok, res.message
        folder = write_plan_folder(res, tmp_path / f"{method}-{design}-{release}", report=False)
        check_folder(folder, res, scene, release)
