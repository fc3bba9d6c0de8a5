"""Robot description files: validation messages and the ``tendril robot show`` command."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from planner.cli.main import main
from tendril_model import RobotInputError, describe_robot, load_default_robot, load_robot, parse_robot


def write(tmp_path: Path, doc: dict[str, Any], name: str = "robot.toml") -> Path:
    p = tmp_path / name
    p.write_text(tomli_w.dumps(doc))
    return p


def negative_length(d: dict[str, Any]) -> None:
    d["sections"][1]["length_min_mm"] = -5.0


def min_above_max(d: dict[str, Any]) -> None:
    d["sections"][2]["length_min_mm"] = 300.0


def missing_section(d: dict[str, Any]) -> None:
    del d["sections"][1]


def wrong_tendon_count(d: dict[str, Any]) -> None:
    d["sections"][1]["tendon_angles_deg"] = [0.0, 90.0, 180.0, 270.0]


def motor_twice(d: dict[str, Any]) -> None:
    d["sections"][2]["motors"] = [6, 7, 3]


def bend_too_large(d: dict[str, Any]) -> None:
    # tip: R = 3.25 mm, s_min = 98 mm: R * bend >= s_min needs bend >= 30.15 rad
    d["sections"][2]["bend_max_deg"] = 1800.0


def missing_field(d: dict[str, Any]) -> None:
    del d["sections"][0]["tendon_radius_mm"]


BAD: list[tuple[Callable[[dict[str, Any]], None], str]] = [
    (negative_length, r"sections\[1\]\.middle\.length_min_mm: expected a positive number, got -5\.0"),
    (min_above_max, r"sections\[2\]\.tip\.length_min_mm: expected <= length_max_mm"),
    (missing_section, r"sections: expected a section named 'middle' \(missing section\)"),
    (wrong_tendon_count, r"sections\[1\]\.middle\.tendon_angles_deg: .*wrong tendon count"),
    (motor_twice,
     r"sections\[2\]\.tip\.motors: expected each motor used once \(motor 3 is also used by middle\)"),
    (bend_too_large, r"sections\[2\]\.tip\.bend_max_deg: .*R kappa < 1"),
    (missing_field, r"sections\[0\]\.base\.tendon_radius_mm: expected a value \(missing\)"),
]


@pytest.mark.parametrize(("edit", "pattern"), BAD, ids=[e.__name__ for e, _ in BAD])
def test_bad_documents_rejected(edit: Callable, pattern: str, default_doc: dict[str, Any],
                                tmp_path: Path) -> None:
    edit(default_doc)
    with pytest.raises(RobotInputError, match=pattern) as info:
        parse_robot(default_doc, source="bad.toml")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("bad.toml: ")
    # the same through a file: the message names the file
    path = write(tmp_path, default_doc)
    with pytest.raises(RobotInputError, match=pattern) as info:
        load_robot(path)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


def test_bend_limit_boundary(default_doc: dict[str, Any]) -> None:
    """R kappa < 1 at max bend on the shortest length: R * bend < s_min (tip: 98 / 3.25 rad)."""
    import math

    limit_deg = math.degrees(98.0 / 3.25)
    default_doc["sections"][2]["bend_max_deg"] = limit_deg * (1 - 1e-6)
    parse_robot(default_doc)
    default_doc["sections"][2]["bend_max_deg"] = limit_deg * (1 + 1e-6)
    with pytest.raises(RobotInputError, match=r"bend_max_deg"):
        parse_robot(default_doc)


def test_not_toml(tmp_path: Path) -> None:
    p = tmp_path / "robot.toml"
    p.write_text("this is = = not toml [\n")
    with pytest.raises(RobotInputError, match=r"robot\.toml: not valid TOML") as info:
        load_robot(p)
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    p = tmp_path / "nope.toml"
    with pytest.raises(RobotInputError, match=r"nope\.toml: file not found") as info:
        load_robot(p)
    assert "\n" not in str(info.value)


def test_default_round_trips_through_a_file(default_doc: dict[str, Any], tmp_path: Path) -> None:
    r = load_robot(write(tmp_path, default_doc))
    d = load_default_robot()
    assert r.sections == d.sections and r.motors == d.motors and r.prickles == d.prickles
    assert r.sha256() == d.sha256()
    assert load_robot(None).sections == d.sections
    text = describe_robot(d)
    assert "section middle:" in text and "length_max_mm = 502 mm" in text


@pytest.mark.parametrize("edit", [negative_length, motor_twice, missing_section], ids=lambda e: e.__name__)
def test_cli_bad_robot_one_line(edit: Callable, default_doc: dict[str, Any], tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    edit(default_doc)
    bad = write(tmp_path, default_doc, "bad.toml")
    assert main(["robot", "show", "--robot", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "Traceback" not in err


def test_cli_not_toml_and_missing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "x.toml"
    p.write_text("[[[")
    for path in (p, tmp_path / "missing.toml"):
        assert main(["robot", "show", "--robot", str(path)]) == 2
        _, err = capsys.readouterr()
        assert len(err.splitlines()) == 1 and str(path) in err


def test_cli_show_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "show", "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert json.loads(out) == load_default_robot().to_json_dict()


def test_cli_show_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "show"]) == 0
    out, _ = capsys.readouterr()
    assert out.strip() == describe_robot(load_default_robot())
