"""Bad inputs and rejected results of ``tendril plan`` (exit 2 / exit 1, interfaces.md)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from planner.cli.main import main
from planner.core.errors import PlanInputError

BASE = ["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
        "--scene", "builtin:iss-rack", "--quiet", "--no-report"]


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _with(args: list[str], flag: str, value: str) -> list[str]:
    out = list(args)
    out[out.index(flag) + 1] = value
    return out


def test_unknown_task(tmp_path, capsys):
    assert main([*_with(BASE, "--task", "dance"), "--out", str(tmp_path / "p")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--task" in line and "dance" in line and "circumnutate" in line
    assert not (tmp_path / "p").exists()


def test_unknown_method(tmp_path, capsys):
    assert main([*_with(BASE, "--method", "magic"), "--out", str(tmp_path / "p")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--method" in line and "magic" in line
    assert not (tmp_path / "p").exists()


def test_bad_input_leaves_nothing_behind(tmp_path, capsys):
    """A failed run leaves no partial output: not even the parent folders of --out."""
    out = tmp_path / "a" / "b" / "p"
    assert main([*_with(BASE, "--task", "dance"), "--out", str(out)]) == 2
    _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option,value", [("--sections", "elbow"), ("--variant", "wobbly"),
                                           ("--direction", "up"), ("--cycles", "0")])
def test_bad_heuristic_options(tmp_path, capsys, option, value):
    args = [*BASE, "--out", str(tmp_path / "p")]
    args = _with(args, option, value) if option in args else [*args, option, value]
    assert main(args) == 2
    _one_line(capsys.readouterr().err)
    assert not (tmp_path / "p").exists()


def test_out_parent_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main([*BASE, "--out", str(f / "p")]) == 2
    assert "--out" in _one_line(capsys.readouterr().err)
    assert f.read_text() == "x"


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main([*BASE, "--out", str(f)]) == 2
    assert "--out" in _one_line(capsys.readouterr().err)
    assert f.read_text() == "x"


def test_out_unwritable(tmp_path, capsys):
    """A folder nobody can create (not even root): under /proc. As non-root, a read-only
    folder is used as well."""
    targets = [Path("/proc/1/tendril-plan")]
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    if os.geteuid() != 0:
        targets.append(ro / "p")
    try:
        for out in targets:
            assert main([*BASE, "--out", str(out)]) == 2
            assert "--out" in _one_line(capsys.readouterr().err)
            assert not out.exists()
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("with_plan_json", [False, True])
def test_existing_user_folder_untouched(tmp_path, capsys, with_plan_json):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    (d / "sub").mkdir()
    (d / "sub" / "data.csv").write_text("1,2\n")
    if with_plan_json:                      # plan.json among user files is still not a plan folder
        (d / "plan.json").write_text("{}")
    before = sorted(str(p.relative_to(d)) for p in d.rglob("*"))
    assert main([*BASE, "--out", str(d)]) == 2
    assert "--out" in _one_line(capsys.readouterr().err)
    assert sorted(str(p.relative_to(d)) for p in d.rglob("*")) == before
    assert (d / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_attach_without_attachable_feature(tmp_path, capsys):
    scene = tmp_path / "plain.toml"
    scene.write_text("""format = "tendril-scene/1"
units = "m"

[[objects]]
id = "wall"
kind = "panel"
shape = "box"
size = [1.0, 1.0, 0.01]
position = [0.0, 0.0, 3.0]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]
""")
    out = tmp_path / "p"
    args = _with(_with(BASE, "--task", "attach"), "--scene", str(scene))
    assert main([*args, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "no attachable feature" in err and "plain.toml" in err
    assert "Traceback" not in err
    assert not out.exists()


@pytest.fixture(scope="module")
def colliding(tmp_path_factory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("collide") / "p"
    # middle and tip together (not the paper's Table 3 default, the tip alone) bend ~100 deg into the rack
    rc = main(["plan", "--method", "heuristic", "--task", "circumnutate", "--scene", "builtin:iss-rack",
               "--heuristic-sections", "middle,tip", "--quiet", "--no-report", "--out", str(out)])
    return rc, out


def test_colliding_heuristic_is_infeasible(colliding):
    rc, out = colliding
    assert rc == 1
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "infeasible"
    assert "collision" in plan["message"]
    assert plan["metrics"]["collision_free"] is False
    assert not (out / "schedule.csv").exists()
    assert not (out / "schedule.json").exists()
    assert sorted(p.name for p in out.iterdir()) == ["plan.json"]


def test_verify_of_infeasible_plan_fails(colliding, capsys):
    _, out = colliding
    assert main(["verify", str(out)]) == 1
    assert "no schedule.csv" in capsys.readouterr().out


# --------------------------------------------------------------------------------------
# time steps the motors cannot follow: refused before planning (2 counts per step at every
# motor's rate limit; the default robot's 200 counts/s needs a step of at least 0.01 s)

OPTIMAL = ["plan", "--task", "circumnutate", "--scene", "builtin:iss-rack", "--quiet", "--no-report"]


def test_more_knots_than_the_planner_handles_are_refused(tmp_path, capsys):
    """Issue 22: 5000 knots ran 4.5 min at 940 MB and failed; the bound (planner.options.MAX_KNOTS)
    refuses it at once, saying why."""
    from planner.options import MAX_KNOTS

    assert main([*OPTIMAL, "--knots", str(MAX_KNOTS + 1), "--out", str(tmp_path / "p")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"tendril: error: --knots: expected an integer, 10 to {MAX_KNOTS} knots (")
    assert "5000 ran 4.5 min" in line and list(tmp_path.iterdir()) == []


def test_too_many_knots_are_refused_at_once(tmp_path, capsys, monkeypatch):
    import planner.optimal.problem

    def not_built(*_a, **_k):
        raise AssertionError("the OCP was built before the knots were checked")

    monkeypatch.setattr(planner.optimal.problem.OCProblem, "__init__", not_built)  # refused before the build
    assert main([*OPTIMAL, "--knots", "1001", "--loop-cycles", "1", "--period-s", "8",
                 "--out", str(tmp_path / "p")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--knots 1001" in line and "0.0080 s" in line and "at most 801 knots" in line and "0.01 s" in line
    assert list(tmp_path.iterdir()) == []


def test_the_knot_limit_is_exactly_where_the_replay_speed_fails():
    from planner.heuristic.replay import replay_speed_m_per_s
    from planner.options import plan_request
    from tendril_model import Actuation, TendrilModel, load_default_robot

    # 2 loops of 4 s: 8 s / 800 = 0.01 s: accepted
    plan_request(scene="builtin:iss-rack", task="circumnutate", knots=801, period_s=4)
    with pytest.raises(PlanInputError, match="at most 801 knots"):
        plan_request(scene="builtin:iss-rack", task="circumnutate", knots=802, period_s=4)
    plan_request(scene="builtin:iss-rack", task="circumnutate", knots=802, period_s=4.1)  # a longer loop
    act = Actuation(TendrilModel(load_default_robot()))
    replay_speed_m_per_s(act, 40 / 4000)
    with pytest.raises(PlanInputError, match="too short"):  # bad input (exit 2), not an internal error
        replay_speed_m_per_s(act, 40 / 4001)


@pytest.mark.parametrize("dt,ok", [("0.005", False), ("0.0099", False), ("0.01", True)])
def test_heuristic_dt_against_the_rate_limits(tmp_path, capsys, dt, ok):
    from planner.options import plan_request

    if ok:
        plan_request(scene="builtin:iss-rack", task="circumnutate", method="heuristic", dt=float(dt))
        return
    assert main([*BASE, "--dt", dt, "--out", str(tmp_path / "p")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"--dt {dt}" in line and "rate limits" in line and "0.01 s" in line
    assert list(tmp_path.iterdir()) == []


def test_a_knot_sweep_point_the_motors_cannot_follow_is_refused(tmp_path, capsys):
    assert main(["batch", "--scenes", "iss-rack:0", "--task", "circumnutate", "--methods", "optimal",
                 "--period-s", "2", "--sweep", "knots=100,1001", "--scheduler", "tcp://127.0.0.1:1",
                 "--out", str(tmp_path / "b")]) == 2
    assert "--knots 1001" in _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []
