"""The pictures agree with the numbers (issue 22): clearance.png draws the acceptance rule and
the optimiser's target as two labelled lines and labels the minimum ``tendril verify`` prints;
tendon_lengths.png says it shows path lengths; the report's default view holds the scene."""

import json
import re

import numpy as np
import pytest

from planner.cli.main import main
from planner.output.plots import plot_clearance, plot_tendon_lengths
from planner.output.report import figure_spec
from scenes import build_iss_rack
from scenes.model import picture_meshes


@pytest.fixture(scope="module")
def attach_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("agree") / "attach"
    assert main(["plan", "--scene", "builtin:iss-rack?seed=7", "--task", "attach", "--plots", "none", "--quiet",
                 "--out", str(out)]) == 0
    return out


def _legend(fig) -> dict[str, object]:
    ax = fig.axes[0]
    return {t.get_text(): h for h, t in zip(ax.get_legend().legend_handles, ax.get_legend().get_texts(),
                                             strict=True)}


def test_clearance_lines_and_minimum_match_verify(attach_folder, capsys):
    plan = json.loads((attach_folder / "plan.json").read_text())
    capsys.readouterr()
    assert main(["verify", str(attach_folder)]) == 0
    printed = float(re.search(r"min_clearance_mm: (-?[0-9.]+)", capsys.readouterr().out).group(1))
    fig = plot_clearance(plan)
    labels = _legend(fig)
    rule = plan["clearance_rule"]["d_safe_m"] * 1e3
    target = plan["options"]["solver"]["d_safe_m"] * 1e3
    assert rule != target  # two different lines: what is accepted, what the optimiser aims for
    ys = {round(float(ln.get_ydata()[0]), 6) for ln in fig.axes[0].get_lines() if len(set(ln.get_ydata())) == 1}
    assert {0.0, round(rule, 6), round(target, 6)} <= ys
    assert any(k.startswith(f"acceptance: {rule:.1f} mm") for k in labels)
    assert any(k.startswith(f"optimiser's target: {target:.1f} mm") for k in labels)
    mins = [k for k in labels if k.startswith("min ") and "verify" in k]
    assert mins == [f"min {printed:.3f} mm (as tendril verify), near "
                    f"{np.asarray(plan['t_s'])[int(np.argmin(plan['clearance_m']))]:.2f} s"]
    # the minimum marker sits at verify's value, below (or at) every knot's clearance
    marker = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "v"][0]
    assert float(marker.get_ydata()[0]) == pytest.approx(printed, abs=5e-4)
    assert printed <= min(plan["clearance_m"]) * 1e3 + 5e-4


def test_tendon_length_labels_say_path_length(attach_folder):
    plan = json.loads((attach_folder / "plan.json").read_text())
    fig = plot_tendon_lengths(plan)
    want = [f"{s} tendons:\npath length (mm)" for s in ("base", "middle", "tip")]
    assert [ax.get_ylabel() for ax in fig.axes] == want
    # the values plotted are the cumulative path lengths of plan.json (not a section's length)
    np.testing.assert_allclose(fig.axes[1].get_lines()[0].get_ydata(), np.asarray(plan["tendon_length_mm"])[:, 3])


def test_default_view_holds_the_scene_and_no_view_is_a_sliver(attach_folder):
    plan = json.loads((attach_folder / "plan.json").read_text())
    s = build_iss_rack(7)
    feats = [{"id": f.id, "p0": f.p0, "p1": f.p1, "diameter_m": f.diameter_m} for f in s.attachable_features()]
    spec = figure_spec(plan, picture_meshes(s), feats)
    near = [t for t in spec["data"] if t.get("meta") == "scene-near"]
    assert near and near[0].get("visible", True) and len(near[0]["i"]) > 0
    box = spec["views"]["workspace"]
    v = np.column_stack([near[0]["x"], near[0]["y"], near[0]["z"]])
    lo, hi = np.array([box[a][0] for a in "xyz"]), np.array([box[a][1] for a in "xyz"])
    assert np.all((v >= lo) & (v <= hi), axis=1).any()  # some scene vertex lies inside the default view
    tip = np.asarray(plan["tip_m"])
    assert np.all(tip >= lo) and np.all(tip <= hi)  # and the tip's whole path too
    for name, view in spec["views"].items():
        spans = np.array([view[a][1] - view[a][0] for a in "xyz"])
        assert spans.min() >= 0.35 * spans.max() - 1e-3, (name, spans)
