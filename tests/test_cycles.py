"""Per-cycle metrics (planner.core.cycles), the heuristic's widening sweep and the size matching
(planner.heuristic.sizing, planner.methods.match_options), checked by hand or against the
robot's own kinematics. SI units (m, s)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.core.cycles import cycle_metrics, period_bounds, sweep_metrics
from planner.heuristic.sequence import HeuristicOptions
from planner.heuristic.sizing import heuristic_sweep, match_step
from planner.methods import match_options
from planner.optimal.params import TaskSettings
from planner.optimal.references import loop_from_sweep, nominal_cycle_radii
from tendril_model import Actuation, TendrilModel, load_robot

CALIBRATED = Path(__file__).resolve().parent / "data" / "robot_calibrated_gain_0p2.toml"
ROBOTS = {"nominal": None, "calibrated": str(CALIBRATED)}


def test_a_widening_spiral_measured_by_hand():
    """r(t) = 0.01 + 0.002 t about the z axis through the start (0, 0, 0)... the tip starts on
    the axis, so the trace is shifted: start at the origin, spiral centred there."""
    t = np.linspace(0.0, 20.0, 4001)
    r = np.where(t > 0, 0.01 + 0.002 * t, 0.0)
    tip = np.column_stack([r * np.cos(2 * np.pi * t / 10), r * np.sin(2 * np.pi * t / 10), 0.003 * t])
    got = cycle_metrics(t, tip, np.array([0.0, 0.0, 1.0]), period_bounds(10.0, 20.0))
    # RMS of a + b t over [c T, (c + 1) T]: sqrt(mid^2 + (b T)^2 / 12)
    want = [np.sqrt((0.01 + 0.002 * (10 * c + 5)) ** 2 + (0.02) ** 2 / 12) for c in (0, 1)]
    assert got["cycle_sweep_radius_m"] == pytest.approx(want, rel=1e-4)
    assert got["cycle_growth_m"] == pytest.approx([0.03, 0.03])
    assert got["cycle_duration_s"] == [10.0, 10.0]
    # the hull of the second turn: the disc of its outer radius 0.05 m, less than the thin sliver
    assert np.pi * 0.03**2 < got["cycle_explored_area_m2"][1] < np.pi * 0.05**2
    whole = sweep_metrics(t, tip, np.array([0.0, 0.0, 1.0]), [0.0, 10.0, 20.0])
    assert whole["cycles"] == 2 and whole["sweep_radius_m"] == pytest.approx(want[1], rel=1e-4)
    assert period_bounds(20.0, 45.0) == [0.0, 20.0, 40.0]  # complete cycles only


def test_nominal_loop_widens_by_the_chosen_amount_from_the_second_loop_on():
    task = TaskSettings(amplitude_m=0.02, amplitude_growth_per_cycle_m=0.008, cycles=4.0)
    radii = nominal_cycle_radii(task)
    assert len(radii) == 4
    assert np.diff(radii[1:]) == pytest.approx([0.008, 0.008], rel=5e-3)  # RMS of a linear rise: ~g_A
    assert radii[0] < 0.02 + 0.004  # the ramp of the first half period


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_papers_sweep_widens_every_cycle(robot):
    """Table 3 on the tip: the bend stays (delta / R) while the section grows, so the tip's
    sweep radius rises from each cycle to the next, on the nominal and on a calibrated robot."""
    model = TendrilModel(load_robot(ROBOTS[robot]))
    sweep = heuristic_sweep(model, Actuation(model), HeuristicOptions(sections=("tip",)), 0.1)
    radii = sweep["cycle_sweep_radius_m"]
    assert sweep["cycles"] == 7
    assert np.all(np.diff(radii) > 1e-4), radii
    areas = sweep["cycle_explored_area_m2"]
    assert areas[-1] > areas[1]


@pytest.mark.parametrize("robot", ROBOTS)
def test_match_step_hits_the_target_sweep(robot):
    model = TendrilModel(load_robot(ROBOTS[robot]))
    act = Actuation(model)
    opt, record = match_step(model, act, HeuristicOptions(), 0.1, 0.04)
    assert record["reached"] and record["step_mm"]["given"] == 5.1
    assert heuristic_sweep(model, act, opt, 0.1)["sweep_radius_m"] == pytest.approx(0.04, rel=0.05)
    # the calibrated robot bends ~4x less: it needs a larger step for the same sweep
    assert (opt.step_mm > 5.1) == (robot == "calibrated")


def test_match_heuristic_sizes_the_loop_like_the_sweep():
    robot = load_robot(None)
    from planner.optimal.params import OptimalOptions

    h, o, record = match_options("heuristic", robot, HeuristicOptions(), OptimalOptions(), 0.1)
    measured = record["heuristic"]
    assert h.step_mm == 5.1
    assert nominal_cycle_radii(o.task)[-1] == pytest.approx(measured["sweep_radius_m"], rel=1e-6)
    assert o.task.period_s == pytest.approx(np.mean(measured["cycle_duration_s"]))
    assert o.task.growth_per_cycle_m == pytest.approx(np.median(measured["cycle_growth_m"]))
    assert o.task.amplitude_growth_per_cycle_m > 0
    with pytest.raises(ValueError):
        loop_from_sweep(TaskSettings(), [], [], [])
    _, same, none = match_options("none", robot, HeuristicOptions(), OptimalOptions(), 0.1)
    assert same == OptimalOptions() and none["rule"] == "none"
