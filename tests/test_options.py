"""planner.options: the one option schema, its converters and precedence, and the Python API
that does what ``tendril plan`` does with the same names."""

from __future__ import annotations

import pytest

from planner.cli.arguments import option_values as cli_values
from planner.cli.main import build_parser
from planner.cli.plan import prepare
from planner.core.errors import PlanInputError
from planner.options import (
    BY_NAME,
    OPTIONS,
    find_option,
    heuristic_options,
    optimal_options,
    option_values,
    parse_values,
    plan_request,
    resolve,
)


def test_names_carry_their_units_and_flags_are_unique():
    """One name per thing: an option in mm or s says so in its name, and the reverse."""
    for opt in OPTIONS:
        if opt.name.endswith("_mm"):
            assert opt.unit == "mm", opt.name
        if opt.name.endswith("_s"):
            assert opt.unit == "s", opt.name
        if opt.unit in ("mm", "s") and opt.name != "dt":
            assert opt.name.endswith("_" + opt.unit), opt.name
        assert opt.help and opt.default_help().startswith("default: ")
    flags = [f for o in OPTIONS for f in (o.flag, *o.aliases)]
    assert len(flags) == len(set(flags))


def test_method_options_have_distinct_names():
    for a, b in (("heuristic_cycles", "loop_cycles"), ("heuristic_direction", "loop_direction"),
                 ("heuristic_sections", "bend_sections")):
        assert BY_NAME[a].methods == ("heuristic",) and BY_NAME[b].methods == ("optimal",)
    assert find_option("--opt-cycles") == (BY_NAME["loop_cycles"], find_option("opt_cycles")[1])
    assert find_option("cycles")[0] is BY_NAME["heuristic_cycles"] and "deprecated" in find_option("cycles")[1]
    assert find_option("amplitude-mm") == (BY_NAME["amplitude_mm"], None)
    with pytest.raises(KeyError):
        find_option("amplitude")


@pytest.mark.parametrize("name,value,expected", [
    ("knots", "3", "10 to 2000"), ("knots", 2.5, "integer"), ("period_s", "nan", "positive number in s"),
    ("amplitude_mm", -1, "positive number in mm"), ("growth_per_cycle_mm", "-1", "non-negative"),
    ("bend_sections", "middle,elbow", "'elbow' is not one"), ("heuristic_sections", "", "sections among"),
    ("loop_direction", "up", "ccw, cw"), ("base_pose", "1,2", "3 or 7"), ("base_pose", "1,2,inf", "finite"),
    ("order", ["tip=6,x,8"], "SECTION=m,m,m"), ("compensate", "maybe", "true or false"),
    ("task", "dance", "circumnutate"), ("seed", "-1", "at least 0")])
def test_bad_values_name_the_flag_and_what_was_expected(name, value, expected):
    with pytest.raises(PlanInputError) as err:
        parse_values({name: value})
    text = str(err.value)
    assert text.startswith(BY_NAME[name].flag + ": ") and expected in text and "got" in text


def test_converters_take_text_and_python_values_alike():
    text = parse_values({"knots": "40", "bend-sections": "middle,tip", "order": ["tip=8,7,6"], "compensate": "true",
                         "base_pose": "-1,0,0.5", "expand": "false"})
    typed = parse_values({"knots": 40, "bend_sections": ("middle", "tip"), "order": {"tip": (8, 7, 6)},
                          "compensate": True, "base_pose": "-1,0,0.5", "expand": False})
    assert text == typed
    assert parse_values({"base_pose": (-1, 0, 0.5)})["base_pose"] == "-1.0,0.0,0.5"


def test_command_line_then_file_then_defaults():
    values = resolve({"knots": 60}, {"knots": 50, "period_s": 12.0})
    assert (values["knots"], values["period_s"], values["amplitude_mm"]) == (60, 12.0, 30.0)
    assert set(values) == set(BY_NAME)


def test_builders_convert_to_si():
    v = option_values(task="circumnutate", amplitude_mm=25, d_safe_mm=6, growth_per_cycle_mm=0, loop_cycles=1.5,
                      loop_direction="cw", heuristic_cycles=2, step_mm=4.0, order=["tip=6,8,7"])
    opt = optimal_options(v)
    assert opt.task.amplitude_m == pytest.approx(0.025) and opt.solver.d_safe_m == pytest.approx(0.006)
    assert (opt.task.cycles, opt.task.direction, opt.task.growth_per_cycle_m, opt.problem.expand) == (1.5, "cw", 0.0,
                                                                                                        False)
    assert optimal_options(v, expand_default=True).problem.expand is True
    assert optimal_options({**v, "expand": True}, expand_default=False).problem.expand is True
    assert optimal_options({**v, "expand": False}, expand_default=True).problem.expand is False
    heur = heuristic_options(v)
    assert (heur.cycles, heur.step_mm, heur.orders, heur.sections) == (2, 4.0, {"tip": (6, 8, 7)}, ("tip",))


def test_python_api_builds_the_request_the_cli_builds():
    argv = ["plan", "--scene", "builtin:iss-rack?seed=2", "--task", "attach", "--method", "optimal", "--out", "x",
            "--knots", "40", "--amplitude-mm", "25", "--loop-cycles", "1", "--heuristic-cycles", "3", "--quiet"]
    ns = build_parser().parse_args(argv)
    cli = prepare(ns, cli_values(ns), ["optimal"])["optimal"]
    api = plan_request(scene="builtin:iss-rack?seed=2", task="attach", method="optimal", knots=40, amplitude_mm=25,
                       loop_cycles=1, heuristic_cycles=3, expand_default=False)
    for field in ("task", "method", "seed", "dt", "feature", "engage_mm", "heuristic", "optimal"):
        assert getattr(api, field) == getattr(cli, field), field
    assert api.scene.sha256 == cli.scene.sha256 and api.robot.sha256() == cli.robot.sha256()


def test_python_api_refuses_bad_values_before_loading_anything():
    with pytest.raises(PlanInputError, match="--knots: expected an integer, 10 to 2000"):
        plan_request(scene="no/such/file.toml", task="attach", knots=3)
    with pytest.raises(PlanInputError, match="--task: required"):
        plan_request(scene="builtin:iss-rack")
    with pytest.raises(PlanInputError, match="'amplitude': not a plan option"):
        plan_request(scene="builtin:iss-rack", task="attach", amplitude=3)
