"""The report's vendored plotly.js bundle and the figure JSON that report.js draws (no browser)."""

from __future__ import annotations

import fnmatch
import hashlib
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from planner.output.plots import frame_indices
from planner.output.report import (
    MAX_FRAMES,
    PLOTLY_JS,
    REPORT_JS,
    figure_spec,
    plotly_js,
    plotly_js_version,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def plan(report_synth) -> dict:
    return report_synth.make_plan(K=400, attach=True)


@pytest.fixture(scope="module")
def spec(plan: dict, report_synth) -> dict:
    return figure_spec(plan, report_synth.scene_meshes_world(), report_synth.features_world())


def test_vendored_bundle_is_the_pinned_gl3d_one() -> None:
    readme = (PLOTLY_JS.parent / "README.md").read_text()
    pinned = re.search(r"sha256: ([0-9a-f]{64})", readme).group(1)
    assert hashlib.sha256(PLOTLY_JS.read_bytes()).hexdigest() == pinned
    assert re.fullmatch(r"\d+\.\d+\.\d+", plotly_js_version())
    text = plotly_js()
    for trace in ("scatter3d", "mesh3d"):
        assert f'"{trace}"' in text, trace
    assert "</script" not in text.lower()  # safe to inline
    licence = (PLOTLY_JS.parent / "LICENSE.plotly.txt").read_text()
    assert "MIT License" in licence and "Plotly" in licence


def test_package_data_ships_the_bundle_and_the_script() -> None:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    patterns = data["planner.output"]
    pkg = ROOT / "planner" / "output"
    for f in (PLOTLY_JS, PLOTLY_JS.parent / "LICENSE.plotly.txt", REPORT_JS):
        rel = f.relative_to(pkg).as_posix()
        assert any(fnmatch.fnmatch(rel, p) for p in patterns), rel


def test_scene_merged_by_colour_and_few_traces(spec: dict, report_synth) -> None:
    meshes = report_synth.scene_meshes_world()
    data = spec["data"]
    mesh_traces = [t for t in data if t["type"] == "mesh3d"]
    assert 1 <= len(mesh_traces) <= 3 < len(meshes) + 2
    assert len({t["color"] for t in mesh_traces}) == 2  # grey scene, orange features
    assert len(data) <= 10  # independent of the number of frames
    for t in mesh_traces:
        n = len(t["x"])
        assert len(t["text"]) == n and max(max(t["i"]), max(t["j"]), max(t["k"])) < n
    everything = next(t for t in mesh_traces if t["meta"] == "scene-all")
    assert everything["visible"] is False  # only in the wider views


def test_animation_arrays(spec: dict, plan: dict) -> None:
    anim = spec["animation"]
    K = len(plan["t_s"])
    idx = frame_indices(K, MAX_FRAMES)
    assert anim["knots"] == idx.tolist() and len(anim["t"]) == len(anim["backbone"]) == MAX_FRAMES
    assert np.allclose(anim["t"], np.asarray(plan["t_s"])[idx])
    assert anim["traces"] == [len(spec["data"]) - 3, len(spec["data"]) - 2, len(spec["data"]) - 1]
    assert [spec["data"][i]["name"] for i in anim["traces"]] == ["backbone", "tip trace (so far)", "tip"]
    base = plan["base_pose"]["position_m"]
    last = anim["backbone"][-1]
    assert np.allclose([last["x"][0], last["y"][0], last["z"][0]], base, atol=1e-5)
    assert np.allclose([last["x"][-1], last["y"][-1], last["z"][-1]], plan["backbone_m"][-1][-1], atol=1e-5)
    duration = plan["t_s"][-1] - plan["t_s"][0]
    assert anim["frame_ms"] == int(np.clip(1000 * duration / MAX_FRAMES / 4, 30, 200))
    assert spec["config"]["plotGlPixelRatio"] == 1


def _box(view: dict) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([view["x"][0], view["y"][0], view["z"][0]]), np.array([view["x"][1], view["y"][1], view["z"][1]]))


def test_views_frame_the_workspace_and_keep_the_scene_one_click_away(spec: dict, plan: dict, report_synth) -> None:
    views = spec["views"]
    assert spec["layout"]["scene"]["xaxis"]["range"] == views["workspace"]["x"]  # the default camera
    tip = np.asarray(plan["tip_m"])
    lo, hi = _box(views["workspace"])
    assert np.all(tip >= lo) and np.all(tip <= hi)
    rlo, rhi = _box(views["robot"])
    bb = np.asarray(plan["backbone_m"]).reshape(-1, 3)
    assert np.all(bb >= rlo) and np.all(bb <= rhi)
    slo, shi = _box(views["scene"])
    verts = np.concatenate([m.vertices for _i, _k, m in report_synth.scene_meshes_world()])
    assert np.all(verts >= slo - 1e-4) and np.all(verts <= shi + 1e-4)
    assert np.prod(hi - lo) < np.prod(shi - slo)
    for v in views.values():
        assert max(v["aspect"].values()) == 1.0


def test_failed_plan_spec(report_synth) -> None:
    spec = figure_spec(report_synth.make_failed_plan())
    assert spec["animation"] is None
    assert all(t["type"] == "scatter3d" for t in spec["data"])
