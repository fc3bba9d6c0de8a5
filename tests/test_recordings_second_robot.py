"""``tendril calibrate`` on recordings of a second robot of the FTDCR class, run as a user would
(``robot init`` with its lengths, then ``calibrate --data --validate --pull``).

The data (tests/data/mujoco_second_robot, written by docs/study/mujoco_second_robot.py) come
from a different model than tendril's: the other lab's MuJoCo simulator (opencr-mujoco commit
17fff8b125dbb702c8688e1d8ffd723050c284c1, its generator's rigid-link discretisation of the
backbone, 5 mm links with two bending joints each, spatial tendons through sites, position
servos in series with the tendons, tendons that can only pull), replaying the FTDCR v4's
recorded tendon commands quasi-statically on sections of 80, 55 and 70 mm (v4: 60, 62.5, 64),
tendons at 5 mm, each section turned -40 deg from the one below (v4: +29 deg; ``robot init``
assumes +40 deg), servo columns in another order (sorted by servo id: middle and tip listed
clockwise), another tracker frame, a marker off the backbone's end and 0.3 mm of Gaussian
tracker noise (truth.json).

A third data set (tests/data/mujoco_second_robot_turn0, the same robot and script with
``--seg-offsets-deg 30,30,30``: all three sections turned alike, so each of the base's tendons
points within a few degrees of one of the middle's and one of the tip's) checks the case where
the pull directions alone cannot split the columns into sections (docs/calibration.md, "The
mapping").

What it proves: on a robot whose lengths, servo order, section turns and tracker frame all
differ from the v4's, the pipeline finds the mapping (which column pulls which section's
tendon, in which counter-clockwise order, with which sign) and predicts held-out rows within a
few tenths of a millimetre of the tracker noise, so nothing in it is tuned to the v4. What it
does not prove: anything about a real robot's mechanics (friction, hysteresis, creep, timing,
tendons that wrap or stretch unevenly, the marker wobble): the simulator shares tendril's
``slack`` model's main assumptions (elastic backbone, parallel tendons that can only pull,
stretchy tendons), so the error here is far below a real robot's (v4: 5.66 mm).
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from planner.cli.main import main

DATA = Path(__file__).resolve().parent / "data" / "mujoco_second_robot"
TRUTH = json.loads((DATA / "truth.json").read_text())
TURN0 = Path(__file__).resolve().parent / "data" / "mujoco_second_robot_turn0"
# Measured (docs/calibration.md): validation mean tip error 0.63 mm; the tracker noise alone
# gives 0.48 mm (the mean length of a 3-D Gaussian of 0.3 mm per axis, 0.3 * 2 sqrt(2 / pi)).
# A robot file with the v4's section lengths (60, 62.5, 64 mm) gives 0.94 mm; the mapping found
# before the sections were turned (base and tip swapped) 5.55 mm. 0.80 mm: half-way between the
# right robot file and the wrong lengths.
MEAN_ERROR_MAX_MM = 0.80


def _main(args: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(args)
    return code, buf.getvalue()


def _calibrate(d: Path, data: Path, truth: dict) -> tuple[dict, str]:
    robot = d / "robot.toml"
    code, out = _main(["robot", "init", "--out", str(robot),
                       "--section-lengths-mm", ",".join(f"{x:g}" for x in truth["section_lengths_mm"]),
                       "--tendon-radius-mm", f"{truth['tendon_radius_mm']:g}",
                       "--outer-diameter-mm", f"{truth['outer_diameter_mm']:g}"])
    assert code == 0, out
    report = d / "report.json"
    code, out = _main(["calibrate", "--robot", str(robot), "--data", str(data / "train.csv"), "--validate",
                       str(data / "val.csv"), "--pull", str(data / "tendon_pull.csv"), "--out",
                       str(d / "fitted.toml"), "--report", str(report)])
    assert code == 0, out
    return json.loads(report.read_text()), out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return _calibrate(tmp_path_factory.mktemp("second_robot"), DATA, TRUTH)


def _cycle(columns: list[str]) -> tuple[str, ...]:
    """A section's columns in counter-clockwise order, started at the smallest (tendon 0 is a
    numbering convention: tendril's is the base's first file column, then the nearest angle)."""
    i = columns.index(min(columns))
    return tuple(columns[i:] + columns[:i])


def _assert_mapping_is(truth_mapping: list[dict], r: dict, out: str) -> None:
    for section in ("base", "middle", "tip"):
        truth = sorted((m for m in truth_mapping if m["section"] == section), key=lambda m: m["mujoco_tendon"])
        found = [t for t in r["mapping"]["tendons"] if t["section"] == section]
        assert _cycle([t["column"] for t in found]) == _cycle([m["column"] for m in truth]), (section, out)
        assert [t["sign"] for t in found] == [m["sign"] for m in truth]


def test_the_mapping_is_the_truth(run):
    r, out = run
    _assert_mapping_is(TRUTH["mapping"], r, out)
    assert len(r["mapping"]["split_candidates"]["splits"]) == 1      # the directions leave no doubt here


def test_held_out_rows_are_predicted_near_the_tracker_noise(run):
    r, out = run
    v = r["validation"]
    assert v["rows"] == TRUTH["stats"]["val"]["rows"]
    assert v["mean_error_mm"] < MEAN_ERROR_MAX_MM, out
    assert r["chosen_model"] == "slack"


# Measured (docs/calibration.md): with the sections turned alike the validation mean tip error is
# 0.62 mm with the right mapping, 6.52 mm with the split by directions alone (base, middle and
# tip tendons mixed); the tracker noise alone gives 0.48 mm. 0.80 mm as above.
TURN0_MEAN_ERROR_MAX_MM = 0.80


@pytest.fixture(scope="module")
def run_turn0(tmp_path_factory):
    return _calibrate(tmp_path_factory.mktemp("second_robot_turn0"), TURN0,
                      json.loads((TURN0 / "truth.json").read_text()))


def test_sections_turned_alike_get_the_true_mapping_from_the_mechanics(run_turn0):
    """The best split by direction alone is a wrong one (it mixes sections whose tendons point
    alike); the candidates' section-order fits choose the true one, far better than the others."""
    r, out = run_turn0
    truth = json.loads((TURN0 / "truth.json").read_text())
    _assert_mapping_is(truth["mapping"], r, out)
    cand = r["mapping"]["split_candidates"]
    chosen = cand["splits"][cand["chosen"]]
    assert chosen["spacing_error_deg"] > min(s["spacing_error_deg"] for s in cand["splits"]), out
    best_other = min(v for i, s in enumerate(cand["splits"]) if i != cand["chosen"]
                     for v in s["section_order_fit_rms_mm"].values())
    assert min(chosen["section_order_fit_rms_mm"].values()) < 0.5 * best_other, out
    v = r["validation"]
    assert v["rows"] == truth["stats"]["val"]["rows"]
    assert v["mean_error_mm"] < TURN0_MEAN_ERROR_MAX_MM, out
    assert r["chosen_model"] == "slack"
