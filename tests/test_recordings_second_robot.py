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

What it proves: on a robot whose lengths, servo order, section turns and tracker frame all
differ from the v4's, the pipeline finds the mapping (which column pulls which section's
tendon, in which counter-clockwise order, with which sign) and predicts held-out rows within a
few tenths of a millimetre of the tracker noise, so nothing in it is tuned to the v4. What it
does not prove: anything about a real robot's mechanics (friction, hysteresis, creep, timing,
tendons that wrap or stretch unevenly, the marker wobble): the simulator shares tendril's
``slack`` model's main assumptions (elastic backbone, parallel tendons that can only pull,
stretchy tendons), so the error here is far below a real robot's (v4: 5.66 mm). Nor robots
whose sections' tendons point within a few degrees of each other (turned about 0 or 60 deg):
the direction split of docs/calibration.md cannot tell those sections apart.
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


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("second_robot")
    robot = d / "robot.toml"
    code, out = _main(["robot", "init", "--out", str(robot),
                       "--section-lengths-mm", ",".join(f"{x:g}" for x in TRUTH["section_lengths_mm"]),
                       "--tendon-radius-mm", f"{TRUTH['tendon_radius_mm']:g}",
                       "--outer-diameter-mm", f"{TRUTH['outer_diameter_mm']:g}"])
    assert code == 0, out
    report = d / "report.json"
    code, out = _main(["calibrate", "--robot", str(robot), "--data", str(DATA / "train.csv"), "--validate",
                       str(DATA / "val.csv"), "--pull", str(DATA / "tendon_pull.csv"), "--out",
                       str(d / "fitted.toml"), "--report", str(report)])
    assert code == 0, out
    return json.loads(report.read_text()), out


def _cycle(columns: list[str]) -> tuple[str, ...]:
    """A section's columns in counter-clockwise order, started at the smallest (tendon 0 is a
    numbering convention: tendril's is the base's first file column, then the nearest angle)."""
    i = columns.index(min(columns))
    return tuple(columns[i:] + columns[:i])


def test_the_mapping_is_the_truth(run):
    r, out = run
    for section in ("base", "middle", "tip"):
        truth = sorted((m for m in TRUTH["mapping"] if m["section"] == section), key=lambda m: m["mujoco_tendon"])
        found = [t for t in r["mapping"]["tendons"] if t["section"] == section]
        assert _cycle([t["column"] for t in found]) == _cycle([m["column"] for m in truth]), (section, out)
        assert [t["sign"] for t in found] == [m["sign"] for m in truth]


def test_held_out_rows_are_predicted_near_the_tracker_noise(run):
    r, out = run
    v = r["validation"]
    assert v["rows"] == TRUTH["stats"]["val"]["rows"]
    assert v["mean_error_mm"] < MEAN_ERROR_MAX_MM, out
    assert r["chosen_model"] == "slack"
