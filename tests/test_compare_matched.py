"""``tendril compare`` at matched size (issue 12): both methods on the same robot file,
the heuristic's step scaled so its last cycle sweeps as wide as the optimal loop's last loop,
comparison.json's match record and per-cycle metrics, the figure's panels; and the optimal
circumnutation widening by the chosen amount, measured from plan.json's own tip_m."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from planner.cli.main import main
from planner.core.cycles import cycle_metrics, period_bounds
from planner.optimal.params import TaskSettings
from planner.optimal.references import nominal_cycle_radii

DATA = Path(__file__).resolve().parent / "data"
CALIBRATED = str(DATA / "robot_calibrated_gain_0p2.toml")


def _plan_cycles(plan: dict, period_s: float) -> dict:
    t = np.asarray(plan["t_s"])
    return cycle_metrics(t, np.asarray(plan["tip_m"]), np.asarray(plan["entry_direction"]),
                         period_bounds(period_s, float(t[-1])))


def test_optimal_circumnutation_widens_by_the_chosen_amount(tmp_path):
    out = tmp_path / "plan"
    code = main(["plan", "--method", "optimal", "--task", "circumnutate", "--scene", str(DATA / "optimal_open.toml"),
                 "--out", str(out), "--quiet", "--no-report", "--knots", "80", "--amplitude-mm", "20",
                 "--amplitude-growth-mm", "12", "--loop-cycles", "3"])
    assert code == 0
    plan = json.loads((out / "plan.json").read_text())
    radii = _plan_cycles(plan, 20.0)["cycle_sweep_radius_m"]
    assert len(radii) == 3
    nominal = nominal_cycle_radii(TaskSettings(amplitude_m=0.02, amplitude_growth_per_cycle_m=0.012, cycles=3.0))
    # from loop to loop by the chosen 12 mm (the first loop holds the ramp as well)
    assert radii[2] - radii[1] == pytest.approx(0.012, rel=0.15)
    assert radii[2] - radii[0] == pytest.approx(nominal[2] - nominal[0], rel=0.15)
    assert plan["metrics"]["cycle_sweep_radius_m"] == pytest.approx(radii, rel=1e-6)  # the plan's own metric


@pytest.mark.parametrize(("seed", "robot"), [(0, None), (1, CALIBRATED)], ids=["seed0-nominal", "seed1-calibrated"])
def test_compare_runs_both_methods_at_matched_size(tmp_path, capsys, seed, robot):
    out = tmp_path / "cmp"
    args = ["compare", "--task", "circumnutate", "--scene", f"builtin:iss-rack?seed={seed}", "--out", str(out),
            "--quiet", "--no-report", "--knots", "60"] + (["--robot", robot] if robot else [])
    main(args)
    table = json.loads((out / "comparison.json").read_text())
    plans = {m: json.loads((out / m / "plan.json").read_text()) for m in ("optimal", "heuristic")}
    assert set(table["status"]) == {"optimal", "heuristic"}
    match = table["match"]
    assert match["rule"] == "optimal" and match["given"]["heuristic_step_mm"] == 5.1
    target = match["optimal"]["nominal_cycle_sweep_radius_m"][-1]
    heuristic_sweep = plans["heuristic"]["metrics"]["sweep_radius_m"]
    assert heuristic_sweep == pytest.approx(target, rel=0.2)
    assert heuristic_sweep == pytest.approx(plans["optimal"]["metrics"]["sweep_radius_m"], rel=0.2)
    step = match["heuristic"]["step_mm"]
    assert table["matched_runs"]["heuristic"]["options"]["step_mm"] == step
    assert (step > 5.1) == (robot is not None)  # the calibrated robot bends less: a longer step
    assert plans["heuristic"]["robot"]["name"] == plans["optimal"]["robot"]["name"]
    clear = table["metrics"]["min_clearance_m"]
    assert clear["ratio_optimal_over_heuristic"] is None
    assert clear["difference_optimal_minus_heuristic"] == pytest.approx(clear["optimal"] - clear["heuristic"])
    for m in ("optimal", "heuristic"):
        cyc = table["per_cycle"][m]
        assert len(cyc["cycle_sweep_radius_m"]) == len(cyc["cycle_growth_m"]) == len(cyc["cycle_explored_area_m2"]) > 0


def test_comparison_figure_labels_values_and_drops_empty_panels():
    from planner.output.compare_figure import comparison_figure

    def plan(method, jerk, clearance):
        t = np.linspace(0.0, 20.0, 81)
        tip = np.column_stack([0.03 * np.cos(t / 3), 0.03 * np.sin(t / 3), 1.0 + 0.001 * t])
        return {"method": method, "status": "ok", "t_s": t.tolist(), "tip_m": tip.tolist(),
                "base_pose": {"position_m": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]},
                "entry_direction": [0, 0, 1],
                "metrics": {"mean_squared_jerk": jerk, "min_clearance_m": clearance, "time_to_contact_s": None,
                            "cycle_start_s": [0.0], "cycle_duration_s": [20.0], "cycle_sweep_radius_m": [0.03]}}

    fig = comparison_figure({"optimal": plan("optimal", 0.706, 0.012), "heuristic": plan("heuristic", 0.00607, -0.004)})
    titles = [ax.get_title() for ax in fig.axes]
    assert not any("time to contact" in t for t in titles)
    assert any("mean sq. jerk" in t for t in titles) and any("min clearance" in t for t in titles)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert "7.06e-01" in texts and "6.07e-03" in texts and "12.0" in texts and "-4.0" in texts
