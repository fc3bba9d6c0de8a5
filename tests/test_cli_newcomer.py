"""A new user's first commands (issue 22): ``tendril`` alone prints the usage and the
commands; ``--version``; ``scene build --help`` says what it writes; ``--variant`` is
explained; a YAML error names its line; ``--plots wait`` leaves ``plots.done`` as the
background writer does."""

import json
import re

from planner.cli.main import main


def test_bare_tendril_prints_usage_and_commands(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: tendril") and "plan a motion and write the plan folder" in err
    assert "the following arguments are required" not in err and "Start with: tendril plan" in err


def test_version(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:  # argparse's version action exits 0
        assert exc.code == 0
    out = capsys.readouterr().out.strip()
    assert re.fullmatch(r"tendril \d+\.\d+\.\d+", out), out


def test_scene_build_help_has_a_description(capsys):
    assert main(["scene", "build", "--help"]) == 0
    out = capsys.readouterr().out
    assert "Write a procedural scene to a file" in out and "sidecar" in out


def test_variant_is_explained(capsys):
    assert main(["plan", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "extensible (the paper's Table 3 staircase" in text and "literal (non-extensible" in text


def test_yaml_error_names_the_line(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("world:\n  collision_objects:\n    - id: a\n      primitives: [\n        {type: box\n")
    assert main(["scene", "info", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "line 6, column 1" in err and str(p) in err


def test_plots_wait_writes_plots_done(tmp_path, capsys):
    out = tmp_path / "h"
    assert main(["plan", "--scene", "builtin:iss-rack", "--task", "circumnutate", "--method", "heuristic",
                 "--heuristic-cycles", "1", "--plots", "wait", "--quiet", "--out", str(out)]) == 0
    done = json.loads((out / "plots.done").read_text())
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert done["format"] == "tendril-plots/1" and sorted(done["files"]) == pngs and len(pngs) >= 5
    plan = json.loads((out / "plan.json").read_text())
    assert plan["outputs"]["plots"]["state"] == "written" and plan["outputs"]["plots"]["done_marker"] == "plots.done"
