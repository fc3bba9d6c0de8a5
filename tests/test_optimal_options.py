"""Bad optimal-planner options on the command line: exit 2, one line on stderr naming the
option and what was expected, no traceback, nothing written (interfaces.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from planner.cli.main import main

DATA = Path(__file__).resolve().parent / "data"
SCENE = str(DATA / "optimal_open.toml")


def _plan(out: Path, *extra: str, task: str = "circumnutate", scene: str = SCENE) -> list[str]:
    # --knots 10 first (a later --knots wins): an option that is wrongly accepted then
    # plans a tiny problem in seconds instead of the default 200 knots
    return ["plan", "--method", "optimal", "--task", task, "--scene", scene, "--out", str(out), "--quiet",
            "--no-report", "--knots", "10", *extra]


BAD = [
    (["--knots", "3"], ["--knots", "10"]),
    (["--knots", "-5"], ["--knots"]),
    (["--opt-direction", "sideways"], ["--opt-direction", "sideways"]),
    (["--initial-guess", "magic"], ["--initial-guess", "magic"]),
    (["--bend-sections", "base"], ["sections", "base"]),
    (["--grow-sections", "middle,elbow"], ["sections", "elbow"]),
    (["--period-s", "0"], ["--period-s"]),
    (["--period-s", "-20"], ["--period-s"]),
    (["--amplitude-mm", "-1"], ["--amplitude-mm"]),
    (["--opt-cycles", "0"], ["--opt-cycles"]),
    (["--knots", "many"], ["--knots"]),
    (["--period-s", "nan"], ["--period-s"]),
    (["--growth-per-cycle-mm", "-30"], ["--growth-per-cycle-mm"]),
    (["--d-safe-mm", "-8"], ["--d-safe-mm"]),
    (["--max-scp-iterations", "0"], ["--max-scp-iterations"]),
]


@pytest.mark.parametrize(("extra", "names"), BAD, ids=["=".join(e) for e, _ in BAD])
def test_bad_optimal_option_exits_2_with_one_line(tmp_path, capsys, extra, names):
    out = tmp_path / "plan"
    code = main(_plan(out, *extra))
    err = capsys.readouterr().err
    assert code == 2, f"exit {code} for {extra}; stderr: {err[-800:]}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in names:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"
    assert not out.exists(), "a rejected run must leave no output behind"


def test_bad_feature_id_exits_2(tmp_path, capsys):
    out = tmp_path / "plan"
    code = main(_plan(out, "--feature", "no_such_bar", task="attach", scene=str(DATA / "optimal_one_bar.toml")))
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--feature" in lines[0] and "no_such_bar" in lines[0] and "bar" in lines[0]
    assert not out.exists()


def test_option_accepted_at_the_minimum_knot_count():
    """--knots 10 is the documented minimum: it parses (the bound is inclusive)."""
    from planner.cli.arguments import option_values
    from planner.cli.main import build_parser
    from planner.options import optimal_options

    args = build_parser().parse_args(_plan(Path("unused"), "--knots", "10", "--opt-direction", "cw",
                                           "--amplitude-mm", "25", "--d-safe-mm", "6"))
    opt = optimal_options(option_values(args))
    assert opt.problem.knots == 10 and opt.task.direction == "cw"
    assert opt.task.amplitude_m == pytest.approx(0.025) and opt.solver.d_safe_m == pytest.approx(0.006)


def test_factory_defaults_names_and_errors() -> None:
    """The factory takes the flat user-facing names (SI or as named), fills the rest from the
    settings' defaults, and names the flag of a value out of range."""
    from planner.core.errors import PlanInputError
    from planner.optimal.params import OptimalOptions, optimal_options

    assert optimal_options({}) == OptimalOptions()
    opt = optimal_options({"knots": 31, "bend_sections": ["middle", "tip"], "grow_sections": "tip",
                           "period_s": 12.5, "amplitude_mm": 20, "growth_per_cycle_mm": 0, "cycles": 3,
                           "direction": "cw", "initial_guess": "straight", "d_safe_mm": 5,
                           "max_scp_iterations": 4, "expand": False})
    assert (opt.problem.knots, opt.problem.expand, opt.solver.max_iterations) == (31, False, 4)
    assert opt.task.bend_sections == ("middle", "tip") and opt.task.grow_sections == ("tip",)
    assert opt.task.amplitude_m == pytest.approx(0.02) and opt.solver.d_safe_m == pytest.approx(0.005)
    assert (opt.task.period_s, opt.task.cycles, opt.task.growth_per_cycle_m) == (12.5, 3.0, 0.0)
    for values, flag in [({"cycles": 0}, "--loop-cycles"), ({"direction": "up"}, "--loop-direction"),
                         ({"knots": 10.5}, "--knots"), ({"amplitude_mm": float("inf")}, "--amplitude-mm")]:
        with pytest.raises(PlanInputError, match=flag):
            optimal_options(values)
    with pytest.raises(ValueError, match="unknown"):
        optimal_options({"amplitude_m": 0.03})


def test_expand_defaults_per_command_and_the_flags_override_them() -> None:
    """plan/compare run one plan per process (no SX expansion: the build is ~20x faster);
    a batch worker runs many (expanded: each solve faster). --expand/--no-expand override."""
    from planner.batch.tasks import parse_sweeps
    from planner.cli.arguments import option_values
    from planner.cli.batch import batch_from_args
    from planner.cli.main import build_parser
    from planner.cli.plan import prepare

    parser = build_parser()

    def expand(args):
        ns = parser.parse_args(args)
        return prepare(ns, option_values(ns), ["optimal"])["optimal"].optimal.problem.expand

    base = ["plan", "--scene", SCENE, "--task", "circumnutate", "--out", "unused"]
    assert expand(base) is False
    assert expand([*base, "--expand"]) is True
    cmp_args = ["compare", "--scene", SCENE, "--task", "circumnutate", "--out", "unused"]
    assert expand(cmp_args) is False
    batch = ["batch", "--scenes", "iss-rack:0", "--task", "circumnutate", "--methods", "optimal", "--out", "unused"]
    def expands(*extra: str) -> list[bool]:
        return [t.optimal.problem.expand for t in batch_from_args(parser.parse_args([*batch, *extra])).tasks]

    assert expands() == [True]
    assert expands("--no-expand") == [False]
    (sweep,) = parse_sweeps(["expand=true,false"])
    assert sweep.dest == "expand" and sweep.values == (True, False)
    from planner.core.errors import PlanInputError

    with pytest.raises(PlanInputError, match="not a sweepable plan option"):
        parse_sweeps(["no-expand=true"])  # would read backwards


def test_plan_json_options_keep_the_earlier_target_distance_name():
    """plan.json ``options.solver`` keeps ``d_safe_target_m`` (docs/interfaces.md) beside
    ``d_safe_attachable_m``, with its value."""
    from planner.optimal.params import OptimalOptions, SolverSettings

    solver = OptimalOptions().to_json()["solver"]
    assert solver["d_safe_target_m"] == solver["d_safe_attachable_m"] == SolverSettings().d_safe_attachable_m
    custom = OptimalOptions(solver=SolverSettings(d_safe_attachable_m=0.001)).to_json()["solver"]
    assert custom["d_safe_target_m"] == 0.001
