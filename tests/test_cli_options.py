"""The command line as people expect it (issue 15): defaults with units in --help, a negative
first number in --base-pose, the default scene and the default base pose announced, bad
values refused before any progress line, deprecated spellings still working, an options
file below the command line; and parsing imports no solver, mesh or plotting library."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli.arguments import deprecation_lines, join_negative_values, option_values
from planner.cli.main import build_parser, main
from planner.options import OPTIONS

ROOT = Path(__file__).resolve().parents[1]
ONE_BAR = ROOT / "tests" / "data" / "optimal_one_bar.toml"
QUICK = ["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
         "--heuristic-cycles", "1", "--no-report"]
POSE = "-1.1,0.3875,0.3,0,0.7071068,0,0.7071068"  # docs/scenes.md
NO_POSE_SCENE = """format = "tendril-scene/1"
units = "m"

[[objects]]
id = "wall"
kind = "panel"
shape = "box"
size = [1.0, 1.0, 0.01]
position = [0.0, 0.0, 3.0]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]
"""


def _help(capsys, *command: str) -> str:
    assert main([*command, "--help"]) == 0
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines


def _lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip()]


def test_help_shows_every_default_with_its_unit(capsys):
    text = _help(capsys, "plan")
    for opt in OPTIONS:
        if opt.group == "compare":  # --match sizes two methods against each other: compare and batch only
            assert opt.flag not in text
            continue
        assert opt.flag in text
        assert " ".join(opt.default_help().split()) in text, opt.name
    for shown in ("default: 30 mm", "default: 20 s", "default: 8 mm", "default: 5.1 mm", "default: 200",
                  "default: middle,tip", "default: builtin:iss-rack"):
        assert shown in text
    batch = _help(capsys, "batch")
    assert "default: 30 mm" in batch and "default: optimal,heuristic" in batch
    for command in ("compare", "batch"):
        assert "--match optimal|heuristic|none" in " ".join(_help(capsys, command).split())


def test_schedule_export_help_describes_its_options(capsys):
    text = _help(capsys, "schedule", "export")
    for described in ("DIR plan folder", "--format {c-header} output format (default: c-header)",
                      "--out FILE header file to write (default: DIR/schedule.h)",
                      "--name PREFIX C identifier prefix"):
        assert described in text, described
    assert "C header for the motor controller" in text


def test_base_pose_with_a_negative_first_number(tmp_path, capsys):
    scene = tmp_path / "plain.toml"
    scene.write_text(NO_POSE_SCENE)
    assert main(["scene", "info", str(scene), "--base-pose", POSE]) == 0
    out = capsys.readouterr().out
    assert "base_pose: position_m [-1.1000, 0.3875, 0.3000] quaternion_xyzw [0.0000, 0.7071" in out, out
    args = build_parser().parse_args(join_negative_values(["plan", "--task", "attach", "--out", "x",
                                                           "--base-pose", POSE]))
    values = option_values(args)
    assert values["base_pose"] == POSE
    assert join_negative_values(["verify", "d", "--base-pose", "-1,0,0"]) == ["verify", "d", "--base-pose=-1,0,0"]
    assert join_negative_values(["x", "--", "--base-pose", "-1,0,0"]) == ["x", "--", "--base-pose", "-1,0,0"]


def test_default_scene_is_announced_on_the_first_line(tmp_path, capsys):
    assert main([*QUICK, "--quiet", "--out", str(tmp_path / "p")]) in (0, 1)
    first = _lines(capsys.readouterr().err)[0]
    assert "no --scene given" in first and "builtin:iss-rack" in first


def test_scene_without_base_pose_warns_where_the_robot_is(tmp_path, capsys):
    scene = tmp_path / "plain.toml"
    scene.write_text(NO_POSE_SCENE)
    assert main([*QUICK, "--quiet", "--scene", str(scene), "--out", str(tmp_path / "p")]) in (0, 1)
    warned = [ln for ln in _lines(capsys.readouterr().err) if "base pose" in ln]
    assert len(warned) == 1 and warned[0].startswith("tendril: warning:")
    assert "plain.toml" in warned[0] and "world origin" in warned[0] and "0,0,0 m" in warned[0]
    assert main([*QUICK, "--quiet", "--scene", str(scene), "--base-pose", "0,0,0.01",
                 "--out", str(tmp_path / "q")]) in (0, 1)
    assert "base pose" not in capsys.readouterr().err


@pytest.mark.parametrize("extra,shown", [(["--variant", "wobbly"], "--variant"),
                                         (["--heuristic-sections", "base"], "section base is not extensible"),
                                         (["--order", "tip=6,7,9"], "--order"), (["--dt", "0"], "--dt")])
def test_bad_value_is_refused_before_any_progress_line(tmp_path, capsys, extra, shown):
    """Without --quiet: the error is the only line (the old CLI printed 'planning ...' first)."""
    out = tmp_path / "p"
    assert main([*QUICK, "--scene", "builtin:iss-rack", "--out", str(out), *extra]) == 2
    lines = _lines(capsys.readouterr().err)
    assert len(lines) == 1 and lines[0].startswith("tendril: error: "), lines
    assert shown in lines[0]
    assert not out.exists()


def test_bad_feature_is_refused_before_any_progress_line(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["plan", "--method", "heuristic", "--task", "attach", "--scene", str(ONE_BAR), "--feature", "nope",
                 "--out", str(out)]) == 2
    lines = _lines(capsys.readouterr().err)
    assert len(lines) == 1 and "--feature" in lines[0] and "'nope'" in lines[0] and "bar" in lines[0]


def test_deprecated_spellings_still_work_with_a_line_each(tmp_path, capsys):
    args = build_parser().parse_args(["plan", "--task", "circumnutate", "--out", "x", "--sections", "tip",
                                      "--cycles", "2", "--direction", "cw", "--opt-cycles", "1.5",
                                      "--opt-direction", "cw"])
    values = option_values(args)
    assert (values["heuristic_sections"], values["heuristic_cycles"], values["heuristic_direction"]) == (
        ("tip",), 2, "cw")
    assert (values["loop_cycles"], values["loop_direction"]) == (1.5, "cw")
    lines = deprecation_lines(args)
    assert len(lines) == 5 and all("deprecated" in ln for ln in lines)
    assert any("--opt-cycles" in ln and "--loop-cycles" in ln for ln in lines)
    # on a run: one line per old spelling on stderr; an error names the spelling typed
    assert main([*QUICK[:5], "--sections", "tip", "--cycles", "1", "--scene", "builtin:iss-rack", "--quiet",
                 "--no-report", "--out", str(tmp_path / "p")]) in (0, 1)
    err = capsys.readouterr().err
    assert "--sections is deprecated" in err and "use --heuristic-sections" in err
    assert main([*QUICK, "--direction", "up", "--out", str(tmp_path / "q")]) == 2
    (line,) = _lines(capsys.readouterr().err)
    assert "--direction" in line and "--heuristic-direction" in line and "'up'" in line


def test_options_file_sits_between_the_command_line_and_the_defaults(tmp_path, capsys):
    opts = tmp_path / "opts.toml"
    opts.write_text('knots = 50\nperiod-s = 12\nbend_sections = "middle,tip"\n')
    base = ["plan", "--task", "circumnutate", "--out", "x", "--options", str(opts)]
    values = option_values(build_parser().parse_args([*base, "--knots", "60"]))
    assert (values["knots"], values["period_s"], values["bend_sections"], values["amplitude_mm"]) == (
        60, 12.0, ("middle", "tip"), 30.0)
    opts.write_text("knots = 3\n")
    assert main([*base, "--quiet"]) == 2
    (line,) = _lines(capsys.readouterr().err)
    assert "opts.toml" in line and "'knots'" in line and "10 to 2000" in line
    opts.write_text("wobble = 3\n")
    assert main([*base, "--quiet"]) == 2
    (line,) = _lines(capsys.readouterr().err)
    assert "opts.toml" in line and "wobble" in line and "not a plan option" in line


HEAVY = ("casadi", "trimesh", "fcl", "matplotlib", "plotly", "dask", "distributed", "scipy")


@pytest.mark.parametrize("argv", [["--help"], ["plan", "--help"], ["batch", "--help"], ["plan", "--knots", "x"]])
def test_parsing_imports_no_solver_mesh_or_plotting_module(argv):
    code = (f"import sys\nfrom planner.cli.main import main\nmain({argv!r})\n"
            f"print('LOADED', sorted(m for m in {HEAVY!r} if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    loaded = [ln for ln in proc.stdout.splitlines() if ln.startswith("LOADED")]
    assert loaded == ["LOADED []"], proc.stdout[-500:] + proc.stderr[-500:]


def test_batch_sweeps_name_schema_options(capsys):
    from planner.batch.tasks import parse_sweeps, sweep_notes

    (loop,) = parse_sweeps(["opt-cycles=1,2.5"])
    assert (loop.name, loop.dest, loop.values) == ("loop-cycles", "loop_cycles", (1.0, 2.5))
    assert sweep_notes(["opt-cycles=1,2.5"]) == [
        "--opt-cycles is deprecated and will be removed in the next release; use --loop-cycles"]
    (secs,) = parse_sweeps(["bend_sections=tip;middle,tip"])
    assert secs.values == ("tip", "middle,tip")
    out = Path("unused")
    assert main(["batch", "--scenes", "iss-rack:0", "--task", "attach", "--out", str(out), "--sweep",
                 "knots=30,3"]) == 2
    (line,) = _lines(capsys.readouterr().err)
    assert "--knots" in line and "'3'" in line and "10 to 2000" in line
    assert main(["batch", "--scenes", "iss-rack:0", "--task", "attach", "--out", str(out), "--sweep",
                 "order=tip=6,7,8"]) == 2
    assert "not a sweepable plan option" in capsys.readouterr().err


def test_batch_json_records_the_options_by_their_names():
    from planner.cli.batch import batch_from_args

    args = build_parser().parse_args(["batch", "--scenes", "iss-rack:0", "--task", "circumnutate", "--methods",
                                      "heuristic", "--out", "unused", "--heuristic-cycles", "1"])
    spec = batch_from_args(args).spec
    assert spec["plan_options"]["heuristic_cycles"] == 1
    assert spec["plan_options"]["bend_sections"] == "tip"
    json.dumps(spec)  # all of it is JSON
