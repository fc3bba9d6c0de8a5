"""Unit tests of the plan plots (planner.output.plots) and the HTML report (planner.output.report)."""

from __future__ import annotations

import hashlib
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.output.plots import PLOT_FILES, frame_indices, write_comparison_figure, write_plots
from planner.output.report import MAX_FRAMES, display_meshes, write_report


@pytest.fixture(scope="module")
def plan(report_synth) -> dict:
    return report_synth.make_plan(K=240, attach=True)


@pytest.fixture(scope="module")
def scene(report_synth) -> tuple[list, list]:
    s = report_synth
    return s.scene_meshes_world(), s.features_world()


class _Refs(HTMLParser):
    """Collects src/href attributes of script, link, img, iframe tags (script bodies are not parsed)."""

    def __init__(self) -> None:
        super().__init__()
        self.refs: list[tuple[str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for k, v in attrs:
            if k in ("src", "href") and v is not None:
                self.refs.append((tag, v))


def _page_spec(text: str) -> dict:
    """The figure JSON that report.js draws, read back from the page."""
    m = re.search(r'<script type="application/json" id="tendril-spec">(.*?)</script>', text, re.S)
    assert m is not None
    return json.loads(m.group(1).replace("<\\/", "</"))


def _md5(p: Path) -> str:
    return hashlib.md5(p.read_bytes()).hexdigest()


def test_write_plots_five_distinct_pngs(plan: dict, scene: tuple, tmp_path: Path) -> None:
    meshes, features = scene
    paths = write_plots(plan, tmp_path, meshes, features)
    assert [p.name for p in paths] == list(PLOT_FILES)
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, p
    assert len({_md5(p) for p in paths}) == 5
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted(PLOT_FILES)  # no temp files left


def test_write_plots_deterministic(plan: dict, tmp_path: Path) -> None:
    a = write_plots(plan, tmp_path / "a")
    b = write_plots(plan, tmp_path / "b")
    assert [_md5(p) for p in a] == [_md5(p) for p in b]


def test_plots_of_failed_plan(tmp_path: Path, report_synth) -> None:
    paths = write_plots(report_synth.make_failed_plan(), tmp_path)
    assert all(p.stat().st_size > 1000 for p in paths)
    assert len({_md5(p) for p in paths}) == 5


def test_comparison_figure(plan: dict, tmp_path: Path, report_synth) -> None:
    s = report_synth
    plans = {"optimal": plan, "heuristic": s.make_plan(K=120, method="heuristic"),
             "failed": s.make_failed_plan()}
    out = write_comparison_figure(plans, tmp_path / "comparison.png")
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 20_000
    assert [x.name for x in tmp_path.iterdir()] == ["comparison.png"]


def test_frame_indices() -> None:
    assert list(frame_indices(5, 150)) == [0, 1, 2, 3, 4]
    idx = frame_indices(1000, 150)
    assert len(idx) == 150 and idx[0] == 0 and idx[-1] == 999 and np.all(np.diff(idx) > 0)
    assert len(frame_indices(0, 150)) == 0


def test_report_content(plan: dict, scene: tuple, tmp_path: Path) -> None:
    meshes, features = scene
    pngs = write_plots(plan, tmp_path, meshes, features)
    out = write_report(plan, tmp_path / "report.html", meshes, features, pngs)
    text = out.read_text(encoding="utf-8")
    # self-contained: plotly.js inlined, no external src/href
    assert "plotly.js" in text.lower() or "Plotly.newPlot" in text
    parser = _Refs()
    parser.feed(text)
    external = [(t, v) for t, v in parser.refs if re.match(r"^(https?:)?//", v)]
    assert not external, external
    assert not re.search(r"<script[^>]*\bsrc=", text)
    # frames: the page's animation arrays and the recorded count agree with the subsampling
    n_expected = min(len(plan["t_s"]), MAX_FRAMES)
    assert f'data-frames="{n_expected}"' in text
    anim = _page_spec(text)["animation"]
    assert anim["knots"] == frame_indices(len(plan["t_s"]), MAX_FRAMES).tolist()
    assert len(anim["t"]) == len(anim["backbone"]) == n_expected
    # metrics, attachment, banner, embedded PNGs
    for key in plan["metrics"]:
        assert f"<td>{key}</td>" in text
    assert f"<td>{plan['metrics']['solve_time_s']:.6g}</td>" in text
    assert "handrail-1" in text and "tip-prickle-2" in text
    assert 'class="banner ok"' in text
    imgs = [v for t, v in parser.refs if t == "img" and v.startswith("data:image/png;base64,")]
    assert len(imgs) == 5
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted([*PLOT_FILES, "report.html"])


def test_report_frames_capped(tmp_path: Path, report_synth) -> None:
    plan = report_synth.make_plan(K=700)
    out = write_report(plan, tmp_path / "report.html")
    assert f'data-frames="{MAX_FRAMES}"' in out.read_text(encoding="utf-8")


def test_report_failed_plan_banner(tmp_path: Path, report_synth) -> None:
    failed = report_synth.make_failed_plan()
    out = write_report(failed, tmp_path / "report.html")
    text = out.read_text(encoding="utf-8")
    assert 'class="banner notok"' in text and 'data-status="failed"' in text
    assert "solver did not converge" in text
    assert 'data-frames="0"' in text
    assert [x.name for x in tmp_path.iterdir()] == ["report.html"]


def test_report_atomic_write_leaves_no_temp_on_error(plan: dict, tmp_path: Path, monkeypatch) -> None:
    import planner.output.atomic as atomic

    out = tmp_path / "report.html"
    out.write_text("old")

    def boom(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError):
        write_report(plan, out)
    assert out.read_text() == "old"
    assert [x.name for x in tmp_path.iterdir()] == ["report.html"]


def test_display_meshes_decimates_large_scenes() -> None:
    big = trimesh.creation.icosphere(subdivisions=6, radius=0.3)  # 81920 faces
    small = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    out = display_meshes([("sphere", "mesh", big), ("box", "box", small)], max_triangles=50_000)
    total = sum(len(f) for *_, f in out)
    assert 5_000 < total <= 50_000
    v = out[0][2]
    assert np.allclose(np.linalg.norm(v, axis=1), 0.3, atol=0.02)  # shape kept
    untouched = display_meshes([("box", "box", small)])
    assert len(untouched[0][3]) == 12


def test_the_clearance_plots_read_the_safety_distance_the_optimal_plan_writes():
    """plan.json's options are nested (task/problem/solver): the safety line must find d_safe."""
    from planner.optimal.params import OptimalOptions, SolverSettings
    from planner.output.plots import safety_distance_m

    assert safety_distance_m({"options": OptimalOptions().to_json()}) == SolverSettings().d_safe_m
    assert safety_distance_m({"options": {}}) is None
