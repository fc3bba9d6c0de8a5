"""Planning with a statics robot (issue 16; planner/core/shape_map.py, docs/statics.md §7).

The round trip: plan in shape space, invert the statics model per knot to commanded lengths,
round to counts, predict the shape from the counts as written, and compare with the plan.
References independent of the planner's path: the CasADi unrolled-Newton equilibrium
(``StaticsModel.equilibrium``, not the NumPy batch the acceptance check uses), the forward
tension formula ``StaticsModel.tensions`` and equilibrium condition ``residual``, the
robot file's motor order, and the closed-form axial balance of a straight robot. SI.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import tomli_w

from planner.cli.main import main
from planner.core.acceptance import accept_schedule
from planner.core.evaluation import AllowedContacts
from planner.core.plan_types import Context, PlanRequest
from planner.core.schedule import read_schedule_csv
from planner.core.shape_map import lengths_for_shapes, shapes_for_lengths
from scenes.loaders import load_scene
from tendril_model import TendrilModel, load_default_robot, parse_robot
from tendril_model.statics import StaticsModel

ROBOT = Path(__file__).parent / "data" / "statics_robot.toml"
RACKS = ["builtin:iss-rack?seed=0", "builtin:iss-rack?seed=1", "builtin:iss-rack?seed=2"]
ROUND_TRIP_M = 1e-4          # the 0.1 mm, at every knot
# through whole counts: the floor at 38.2 counts/mm (0.19 mm on these plans, docs/statics.md §8)
# with a margin; the 0.1 mm needs about 76 counts/mm
ROUND_TRIP_COUNTS_M = 2.5e-4


def robot_with(**statics) -> object:
    """The statics test robot with [statics] values replaced (file units)."""
    doc = tomllib.loads(ROBOT.read_text())
    for key, value in statics.items():
        section, _, name = key.partition("__")
        (doc["statics"][section] if name else doc["statics"])[name or key] = value
    return parse_robot(doc, source="<statics plan test robot>")


def _plan(out: Path, scene: str, *extra: str, robot: Path = ROBOT) -> int:
    return main(["plan", "--scene", scene, "--robot", str(robot), "--out", str(out), "--no-report", "--quiet",
                 *extra])


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("statics_plans")
    out = {}
    for i, scene in enumerate(RACKS):
        out[scene] = base / f"attach{i}"
        assert _plan(out[scene], scene, "--task", "attach") == 0, scene
    out["circumnutate"] = base / "circ"
    assert _plan(out["circumnutate"], RACKS[0], "--task", "circumnutate") == 0
    return out


@pytest.fixture(scope="module")
def sm() -> StaticsModel:
    return StaticsModel(TendrilModel(robot_with()))


def _context(robot, scene: str = RACKS[0]) -> Context:
    return Context(PlanRequest(scene=load_scene(scene), robot=robot, task="attach", method="optimal"))


def _dense(fn: ca.Function) -> ca.Function:
    x = ca.SX.sym("x", fn.size1_in(0))
    return ca.Function(f"{fn.name()}_dense", [x], [ca.densify(fn(x))])


def _planned_q(plan: dict) -> np.ndarray:
    sq = np.array(plan["section_q"])
    sq[:, :, 0] *= 1e-3
    return sq.reshape(len(sq), 9)


@pytest.mark.parametrize("name", [*RACKS, "circumnutate"])
def test_round_trip_plan_invert_counts_predict(folders, sm, name):
    """Plan -> inverse -> commanded lengths -> counts -> the statics shape, at every knot.

    Exactly, the commanded lengths give back the planned backbone to far below 0.1 mm
    (1e-5 m: plan.json's 1 um backbone). Through the counts, the shape predicted from the
    counts as written (the CasADi solve) is compared with the planned shape directly. The
    issue's 0.1 mm at every knot is not reachable at 38.2 counts/mm: the best integer count
    vector near each knot (docs/statics.md §8, ``bench/bench_rounding.py``: every floor/ceil
    vector solved, and every vector within one count) still leaves up to 0.19 mm on these
    plans, because one count of a middle tendon bends the middle by a step that no distal
    motor can undo along the middle itself. So the bound asserted is that floor with a
    margin, ROUND_TRIP_COUNTS_M, and at every knot the counts are at least as close as nearest
    rounding (computed here independently), which moves the backbone by up to 0.67 mm.
    """
    folder = folders[name]
    plan = json.loads((folder / "plan.json").read_text())
    sched = read_schedule_csv(folder / "schedule.csv")
    ctx = _context(sm.model.robot, plan["scene"]["source"])
    planned = np.array(plan["backbone_m"])
    Qp, Lp = _planned_q(plan), np.array(plan["tendon_length_mm"]) * 1e-3

    def backbone_error(L: np.ndarray, reference: np.ndarray) -> np.ndarray:
        q, _, res = (np.asarray(a) for a in sm.model.evaluate(sm.equilibrium, L))   # the CasADi solve
        assert res.max() < 1e-8
        return np.linalg.norm(ctx.rw.backbone(q) - reference, axis=-1).max(axis=1)   # per knot

    exact = backbone_error(Lp, planned)
    assert exact.max() < 1e-5, f"worst knot {int(exact.argmax())}: {exact.max() * 1e3:.4f} mm"
    L = ctx.act.lengths_from_counts(sched.counts)
    err = backbone_error(L, planned)
    assert err.max() < ROUND_TRIP_COUNTS_M, f"worst knot {int(err.argmax())}: {err.max() * 1e3:.4f} mm"
    # nearest rounding of the same lengths, by hand: half up, from the straight zero reference
    x = (Lp - sm.model.evaluate(sm.model.tendon_lengths, sm.model.q_reference())[0]) * 38.2e3
    nearest = ctx.act.lengths_from_counts(np.floor(x + 0.5).astype(np.int64)[:, ctx.act.tendon_of_motor])
    err_nearest = backbone_error(nearest, planned)
    assert np.all(err <= err_nearest + 2e-6), "plan.json's 1 um lengths and backbone: 2 um"
    assert err_nearest.max() > 2 * err.max()
    # the counts' shape is the plan moved by the rounding to first order (the IFT Jacobian)
    J = sm.model.evaluate(_dense(sm.equilibrium_jacobian), Lp)[0]                        # (K, 9, 9)
    np.testing.assert_allclose(J[3], np.array(sm.equilibrium_jacobian(Lp[3])), atol=1e-12)
    moved = ctx.rw.backbone(Qp + np.einsum("kij,kj->ki", J, L - Lp))
    assert backbone_error(L, moved).max() < 1e-5
    # the equilibrium condition holds at the plan itself with the commanded lengths
    assert np.abs(sm.model.evaluate(sm.residual, Qp, Lp)[0]).max() < 1e-6
    # the kinematic model would put these lengths elsewhere: the statics layer matters here
    q_kin = sm.model.evaluate(sm.model.q_from_lengths, Lp)[0]
    assert np.linalg.norm(ctx.rw.backbone(q_kin) - planned, axis=-1).max() > 10 * ROUND_TRIP_M


def test_round_trip_within_a_tenth_of_a_mm_where_the_encoders_resolve_it(tmp_path):
    """The issue's 0.1 mm at every knot, through the counts as written, on a rack scene: it holds
    once the encoders resolve it. The same statics robot with 100 counts/mm (the floor falls as
    1 / counts per mm: 0.19 mm at 38.2, about 0.07 mm here; docs/statics.md §8) and the same
    pay-out speed (rate limits scaled with it)."""
    doc = tomllib.loads(ROBOT.read_text())
    scale = 100.0 / 38.2
    doc["motors"]["counts_per_mm"] = [100.0] * 9
    doc["motors"]["rate_limit_counts_per_s"] = [round(r * scale, 3) for r in doc["motors"]["rate_limit_counts_per_s"]]
    fine = tmp_path / "fine_encoders.toml"
    fine.write_bytes(tomli_w.dumps(doc).encode())
    out = tmp_path / "plan"
    assert _plan(out, RACKS[0], "--task", "attach", robot=fine) == 0
    plan = json.loads((out / "plan.json").read_text())
    robot = parse_robot(doc, source=str(fine))
    sm_fine = StaticsModel(TendrilModel(robot))
    ctx = _context(robot, plan["scene"]["source"])
    sched = read_schedule_csv(out / "schedule.csv")
    q, _, res = (np.asarray(a) for a in sm_fine.model.evaluate(sm_fine.equilibrium,
                                                               ctx.act.lengths_from_counts(sched.counts)))
    assert res.max() < 1e-8
    err = np.linalg.norm(ctx.rw.backbone(q) - np.array(plan["backbone_m"]), axis=-1).max(axis=1)
    assert err.max() < ROUND_TRIP_M, f"worst knot {int(err.argmax())}: {err.max() * 1e3:.4f} mm"


def test_tensions_are_recorded_in_plan_and_schedule(folders, sm):
    folder = folders[RACKS[0]]
    plan = json.loads((folder / "plan.json").read_text())
    meta = json.loads((folder / "schedule.json").read_text())
    Qp, Lp = _planned_q(plan), np.array(plan["tendon_length_mm"]) * 1e-3
    T_plan = np.array(plan["tension_n"])
    assert T_plan.shape == (len(plan["t_s"]), 9)
    # the forward tension formula at the planned shapes and commanded lengths (tendon order)
    np.testing.assert_allclose(sm.model.evaluate(sm.tensions, Qp, Lp)[0], T_plan, atol=1e-5)
    assert T_plan[:, 3:].min() > 0 and T_plan.max() <= plan["robot"]["statics"]["tension_max_n"]
    # schedule.json: per row and motor, predicted from the counts as written
    sched = read_schedule_csv(folder / "schedule.csv")
    L = _context(sm.model.robot).act.lengths_from_counts(sched.counts)
    T_counts = np.asarray(sm.model.evaluate(sm.equilibrium, L)[1])
    motors = [m for s in tomllib.loads(ROBOT.read_text())["sections"] for m in s["motors"]]
    by_motor = np.empty_like(T_counts)
    by_motor[:, motors] = T_counts
    assert meta["tension_model"] == "statics" and meta["tension_max_n"] == 40.0
    np.testing.assert_allclose(np.array(meta["tension_n"]), by_motor, atol=1e-4)
    assert "N" in meta["units"]["tension_n"]
    # rounding to counts moves a tension by about a count's stretch, EA / l x 1/38.2 mm
    assert np.abs(T_counts - T_plan).max() < 0.05
    facts = plan["details"]["acceptance"]
    assert facts["shape_model"] == "statics" and facts["slack_configurations"] == 0
    assert facts["max_tension_n"] == pytest.approx(T_counts.max(), abs=0.01)


def test_verify_passes_and_rechecks_the_recorded_tensions(folders, tmp_path, capsys):
    import shutil

    d = tmp_path / "p"
    shutil.copytree(folders[RACKS[0]], d)
    assert main(["verify", str(d)]) == 0
    assert "shape_model: statics" in capsys.readouterr().out
    meta = json.loads((d / "schedule.json").read_text())
    meta["tension_n"][5][4] += 0.5
    (d / "schedule.json").write_text(json.dumps(meta))
    assert main(["verify", str(d)]) == 1
    assert "schedule.json tension_n row 5 motor_4" in capsys.readouterr().out


def test_a_tendon_that_would_push_makes_the_plan_infeasible_with_the_reason(tmp_path, capsys):
    """The default robot's stack pushes (middle 2.44 N < tip 4.51 N): the tip's tendons
    overpower the middle's springs, so holding the planned shapes needs the middle's tendons
    to push. The plan is refused with the tendon, the time and the value; no schedule."""
    text = ROBOT.read_text()
    for old, new in (("spring_preload_n = 10.0", "spring_preload_n = 2.44"),
                     ("spring_preload_n = 5.0 ", "spring_preload_n = 4.51")):
        assert old in text
        text = text.replace(old, new)
    robot = tmp_path / "pushing.toml"
    robot.write_text(text)
    out = tmp_path / "p"
    assert _plan(out, RACKS[0], "--task", "attach", robot=robot) == 1
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "infeasible"
    assert "not reachable by the statics model: tendon 3 (middle, motor 3) would have to push at t = 0.000 s" \
        in plan["message"]
    assert not (out / "schedule.csv").exists()
    # the inverse's tensions say the same, independently: at the straight zero reference the
    # tip's tendons carry its stack push and the middle's its push less the tip's (the axial
    # balance; the smooth solid stop adds hinge_width / 2 = 0.5 mN per section)
    T0 = np.array(plan["tension_n"][0])
    assert T0[6:9].sum() == pytest.approx(4.51, abs=2e-3)
    assert T0[3:6].sum() == pytest.approx(2.44 - 4.51, abs=2e-3)
    capsys.readouterr()


def test_straight_tip_beyond_its_springs_free_length_is_not_reachable(sm):
    """A straight robot: the tip's three tendons share its stack push F0 - c (s - s_min) (the
    axial balance, closed form); beyond the push's zero they would have to push."""
    ctx = _context(sm.model.robot)
    st = sm.model.robot.statics
    F0, c = st.spring_preload_n[2], st.spring_rate_n_per_m[2]
    s_min = sm.model.robot.sections[2].length_min_m
    ds = np.array([0.02, F0 / c + 0.01])              # 20 mm out, and 10 mm past the push's zero
    Q = np.tile(sm.model.q_reference(), (2, 1))
    Q[:, 6] = s_min + ds
    Q[:, 3] = 0.35
    L, T, problems = lengths_for_shapes(ctx, Q, np.array([0.0, 1.0]))
    np.testing.assert_allclose(T[:, 6:9], np.repeat(((F0 - c * ds) / 3)[:, None], 3, axis=1), atol=1e-9)
    assert len(problems) == 3 and all("would have to push at t = 1.000 s (knot 1)" in p for p in problems)
    assert "tendon 6 (tip, motor 6)" in problems[0]
    # a reachable knot goes there and back through the model to 1e-9 m
    back = shapes_for_lengths(ctx, L[:1])
    np.testing.assert_allclose(back.Q[0], Q[0], atol=1e-9)


def test_tension_above_the_maximum_is_refused_by_inverse_and_acceptance(folders):
    folder = folders[RACKS[0]]
    plan = json.loads((folder / "plan.json").read_text())
    sched = read_schedule_csv(folder / "schedule.csv")
    limit = 2.0                                         # below the plan's largest tension (about 2.5 N)
    ctx = _context(robot_with(tension_max_n=limit))
    _, T, problems = lengths_for_shapes(ctx, _planned_q(plan), np.array(plan["t_s"]))
    worst = np.unravel_index(np.argmax(T), T.shape)
    assert T.max() > limit and any(f"tendon {worst[1]} " in p and "above tension_max_n 2 N" in p
                                   for p in problems)
    ac = plan["allowed_contacts"]
    verdict = accept_schedule(ctx, sched, AllowedContacts([tuple(p) for p in ac["pairs"]], ac["start_knot"]))
    assert not verdict.ok
    assert any(p.startswith("tension: ") and "above tension_max_n 2 N" in p for p in verdict.problems)
    assert verdict.tension["max_tension_n"] > limit


def test_a_paid_out_tip_goes_slack_and_acceptance_reports_it(sm):
    """Paying the tip's tendons out past the stack's free extension leaves them slack (the
    tip stops where its push is zero): reported, not refused for the tension."""
    ctx = _context(sm.model.robot)
    t = np.array([0.0, 30.0, 60.0])
    L0, _, _ = lengths_for_shapes(ctx, sm.model.q_reference()[None, :])
    L = np.repeat(L0, 3, axis=0)
    L[2, 6:9] += 0.12                                   # 120 mm: beyond F0 / c = 87 mm
    from planner.core.schedule import Schedule

    sched = Schedule(t, ctx.act.counts_from_lengths(L))
    verdict = accept_schedule(ctx, sched, AllowedContacts())
    facts = verdict.facts()
    assert facts["slack_configurations"] > 0 and facts["first_slack"].startswith("tendon 6 (tip, motor 6)")
    assert not any(p.startswith("tension") for p in verdict.problems)
    st = sm.model.robot.statics
    s_free = sm.model.robot.sections[2].length_min_m + st.spring_preload_n[2] / st.spring_rate_n_per_m[2]
    tip_len = shapes_for_lengths(ctx, ctx.act.lengths_from_counts(sched.counts[2:])).Q[0, 6]
    assert tip_len == pytest.approx(s_free, abs=1e-5)


def test_kinematic_robot_goes_through_the_same_maps_unchanged():
    """The default robot (model = "kinematic"): lengths are the shape's path lengths, shapes
    the kinematic q(L), no tensions, and no tension keys in the outputs."""
    ctx = _context(load_default_robot())
    assert ctx.statics is None
    Q = np.tile(ctx.model.q_reference(), (2, 1))
    Q[1, [3, 4, 7]] = [0.33, 0.05, -0.2]
    L, T, problems = lengths_for_shapes(ctx, Q)
    assert T is None and problems == []
    np.testing.assert_array_equal(L, ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0])
    back = shapes_for_lengths(ctx, L)
    assert back.tension_n is None and back.x is None
    np.testing.assert_allclose(back.Q, Q, atol=1e-12)
    given = L + 1e-3
    assert lengths_for_shapes(ctx, Q, kinematic_lengths=given)[0] is given


def test_kinematic_plan_folder_has_no_tension_keys(tmp_path):
    out = tmp_path / "k"
    assert main(["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
                 "--heuristic-cycles", "1", "--scene", RACKS[0], "--out", str(out), "--no-report", "--quiet"]) == 0
    plan = json.loads((out / "plan.json").read_text())
    meta = json.loads((out / "schedule.json").read_text())
    assert "tension_n" not in plan and "tension_n" not in meta and "tension_n" not in meta["units"]
    assert "shape_model" not in plan["details"]["acceptance"]
