"""``tendril robot show`` prints every value with its own unit and marks the ASSUMED ones;
schedule.json names which of its numbers come from ASSUMED robot values (issue 11, part 4).
The robot TOML's ``# ASSUMED`` comments are the source."""

from __future__ import annotations

import json
import re

from planner.cli.main import main
from planner.core.schedule import metadata
from tendril_model import load_robot, parse_robot
from tendril_model.assumed import assumed_in_text, assumed_values
from tendril_model.description import default_robot_text


def _show(capsys, *extra: str) -> dict[str, str]:
    assert main(["robot", "show", *extra]) == 0
    lines = capsys.readouterr().out.splitlines()
    headers: list[tuple[int, str]] = []  # (indent, name) of the enclosing "name:" lines
    out = {}
    for ln in lines:
        indent = len(ln) - len(ln.lstrip())
        headers = [(i, h) for i, h in headers if i < indent]
        m = re.match(r"^\s*(?:section )?(\w+):$", ln)
        if m:
            headers.append((indent, m.group(1)))
        elif "=" in ln:
            key, _, rest = ln.strip().partition(" = ")
            # a key is named by its section ("middle.rate_n_per_mm", sub-tables left out) or,
            # in the statics table, by "statics" and its section; other tables are left out
            names = [h for _, h in headers]
            sections = [h for h in names if h in ("base", "middle", "tip")][:1]
            prefix = ["statics", *sections] if names[:1] == ["statics"] else sections
            out[".".join([*prefix, key])] = rest
    return out


def test_every_value_has_its_own_unit_and_the_assumed_ones_say_so(capsys):
    shown = _show(capsys)
    assert shown["counts_per_mm"].startswith("[38.2, ") and "] counts/mm  [ASSUMED: 1200/" in shown["counts_per_mm"]
    assert shown["middle.rate_n_per_mm"] == "0.175 N/mm"
    assert shown["middle.free_length_mm"] == "38.1 mm"
    assert shown["rate_limit_counts_per_s"].split("]")[1].strip().startswith("counts/s  [ASSUMED")
    assert shown["strain_rate_max_per_s"].startswith("0.02 1/s  [ASSUMED")
    assert shown["base.bend_max_deg"] == "90 deg  [ASSUMED: no value in the sources]"
    assert shown["base.length_min_mm"] == "616 mm"  # from the paper: no mark
    assert shown["tip.count"] == "7  [ASSUMED]"
    marked = {k for k, v in shown.items() if "[ASSUMED" in v}
    # every line of the file marked ASSUMED (counted with a plain text search) shows as such
    n_marked_lines = sum("# ASSUMED" in line for line in default_robot_text().splitlines())
    assert len(marked) == len(assumed_in_text(default_robot_text())) == n_marked_lines


def test_marks_come_from_the_users_robot_file(tmp_path, capsys):
    text = default_robot_text().replace("# ASSUMED: 1200/(2 pi 5 mm)", "# measured: 1200/(2 pi 5 mm)")
    text = text.replace("zero_length_mm = 98.0", "zero_length_mm = 98.0  # ASSUMED: not measured yet")
    path = tmp_path / "mine.toml"
    path.write_text(text)
    shown = _show(capsys, "--robot", str(path))
    assert "ASSUMED" not in shown["counts_per_mm"] and "ASSUMED" in shown["rate_limit_counts_per_s"]
    assert shown["tip.zero_length_mm"] == "98 mm  [ASSUMED: not measured yet]"
    meta = metadata(load_robot(path), b"")["assumed_values"]
    assert sorted(meta) == ["count_sign", "rate_limit_counts_per_s", "zero_reference.section_length_mm.tip"]
    assert meta["zero_reference.section_length_mm.tip"] == {
        "robot_key": "sections.tip.calibration.zero_length_mm", "note": "ASSUMED: not measured yet"}


def test_without_the_file_the_marks_are_unknown_not_invented(capsys, default_doc):
    default_doc["motors"]["count_sign"] = -1
    robot = parse_robot(default_doc, source="plan.json:robot")  # no file, not the built-in robot
    assert assumed_values(robot) is None
    assert metadata(robot, b"")["assumed_values"] is None
    # the built-in robot carried in plan.json (no comments there) is still recognised
    builtin = parse_robot(json.loads(json.dumps(load_robot(None).to_json_dict())), source="plan.json:robot")
    assert "motors.counts_per_mm" in assumed_values(builtin)
