"""End to end: ``tendril plan`` (heuristic) -> plan folder -> ``verify`` / ``schedule export``.

The plan folders are written once per module (tip circumnutation on the builtin rack,
collision-free) and copied where a test edits files.
"""

from __future__ import annotations

import csv
import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from planner.cli.main import main
from tendril_model import Actuation, TendrilModel, load_default_robot, parse_robot

HEADER = ["step", "t_s"] + [f"motor_{m}" for m in range(9)]
PLAN_ARGS = ["plan", "--method", "heuristic", "--task", "circumnutate", "--sections", "tip",
             "--scene", "builtin:iss-rack", "--cycles", "3", "--quiet"]
PNGS = ("tip_trace_top.png", "tip_trace_3d.png", "backbone_stopmotion.png", "tendon_lengths.png",
        "clearance.png")


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "p"
    assert main([*PLAN_ARGS, "--out", str(out), "--plots", "wait"]) == 0  # the PNGs are checked: drawn first
    return out


@pytest.fixture(scope="module")
def plan_dir_again(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan2") / "p"
    assert main([*PLAN_ARGS, "--out", str(out), "--no-report"]) == 0
    return out


@pytest.fixture(scope="module")
def plan(plan_dir) -> dict:
    return json.loads((plan_dir / "plan.json").read_text())


@pytest.fixture(scope="module")
def csv_rows(plan_dir) -> tuple[list[str], list[list[str]]]:
    with open(plan_dir / "schedule.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


@pytest.fixture(scope="module")
def act() -> Actuation:
    return Actuation(TendrilModel(load_default_robot()))


def _copy(src: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(src, dst)
    return dst


def _read_counts(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(folder / "schedule.csv", newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    return np.array([float(r[1]) for r in rows]), np.array([[int(x) for x in r[2:]] for r in rows])


def _write_counts(folder: Path, t: np.ndarray, counts: np.ndarray) -> None:
    lines = [",".join(HEADER)]
    lines += [",".join([str(k), f"{t[k]:.6f}", *map(str, counts[k])]) for k in range(len(t))]
    (folder / "schedule.csv").write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------------------
# 6. schedule round trip


def test_schedule_csv_format(csv_rows):
    header, rows = csv_rows
    assert header == HEADER
    assert len(rows) > 10
    for k, r in enumerate(rows):
        assert len(r) == 11
        assert int(r[0]) == k
        float(r[1])
        for x in r[2:]:
            assert re.fullmatch(r"-?\d+", x), f"step {k}: {x!r} is not an integer count"
    assert [int(x) for x in rows[0][2:]] == [0] * 9            # row 0: the start pose (zero reference)
    assert float(rows[0][1]) == 0.0


def test_schedule_counts_match_plan_lengths(plan, plan_dir, act):
    t, counts = _read_counts(plan_dir)
    L_plan = np.array(plan["tendon_length_mm"])
    assert counts.shape == L_plan.shape
    np.testing.assert_allclose(t, plan["t_s"], atol=1e-6)
    L_counts = act.lengths_from_counts(counts) * 1e3
    count_mm = 1.0 / np.array(load_default_robot().motors.counts_per_mm)
    # plan.json lengths are tendon order; counts are motor order (identical in the default robot).
    # The count-aware rule (planner/core/rounding.py) takes each motor's floor or ceil count:
    # within one count, and within half a count where it keeps nearest rounding
    err = np.abs(L_counts - L_plan)
    assert np.all(err < count_mm[act.motor_of_tendon] + 2e-6)
    assert np.mean(err <= 0.5 * count_mm[act.motor_of_tendon] + 2e-6) > 0.5
    # hand: counts = 38.2 x (L - L_zero) in mm, rounded half up
    L0 = L_plan[0]
    hand = np.floor((L_plan - L0) * 38.2 + 0.5).astype(int)
    assert np.max(np.abs(hand - counts)) <= 1                   # plan.json rounding to 1e-6 mm


def test_schedule_within_rate_limit(plan_dir):
    t, counts = _read_counts(plan_dir)
    rate = np.array(load_default_robot().motors.rate_limit_counts_per_s)
    dt = np.diff(t)
    assert np.all(dt > 0)
    assert np.all(np.abs(np.diff(counts, axis=0)) <= rate * dt[:, None] + 1e-9)
    assert np.any(np.abs(np.diff(counts, axis=0)) > 0)


def test_schedule_json(plan_dir, plan):
    meta = json.loads((plan_dir / "schedule.json").read_text())
    robot = load_default_robot()
    for key in ("format", "counts_per_mm", "zero_reference", "rate_limit_counts_per_s", "robot_sha256",
                "plan_sha256"):
        assert key in meta, key
    assert meta["format"] == "tendril-schedule/1"
    assert meta["counts_per_mm"] == list(robot.motors.counts_per_mm) and len(meta["counts_per_mm"]) == 9
    assert meta["rate_limit_counts_per_s"] == list(robot.motors.rate_limit_counts_per_s)
    assert len(meta["rate_limit_counts_per_s"]) == 9
    assert meta["robot_sha256"] == robot.sha256() == parse_robot(plan["robot"]).sha256()
    # plan_sha256 hashes plan.json with the wall-clock figures nulled (the solve time and the
    # timing table) and without ``outputs`` (how the files were written); independently
    # recomputed here from the file as written
    plan = json.loads((plan_dir / "plan.json").read_text())
    plan["metrics"]["solve_time_s"] = None
    assert set(plan["timing"]) >= {"acceptance_s", "plan_s", "scene_load_s"}
    plan["timing"] = None
    assert plan.pop("outputs")["plots"]["state"] == "written"
    canonical = (json.dumps(plan, indent=1, allow_nan=False) + "\n").encode()
    assert meta["plan_sha256"] == hashlib.sha256(canonical).hexdigest()
    assert meta["zero_reference"]


# --------------------------------------------------------------------------------------
# 8. plan folder contract


def test_plan_json_keys_and_shapes(plan, csv_rows):
    for key in ("format", "method", "task", "status", "message", "robot", "scene", "base_pose", "t_s",
                "tendon_length_mm", "section_q", "tip_m", "metrics", "attachment"):
        assert key in plan, key
    assert plan["format"] == "tendril-plan/1"
    assert (plan["method"], plan["task"], plan["status"]) == ("heuristic", "circumnutate", "ok")
    assert set(plan["scene"]) >= {"source", "sha256", "units"}
    assert plan["scene"]["source"] == "builtin:iss-rack" and plan["scene"]["units"] == "m"
    assert re.fullmatch(r"[0-9a-f]{64}", plan["scene"]["sha256"])
    assert len(plan["base_pose"]["position_m"]) == 3 and len(plan["base_pose"]["quaternion_xyzw"]) == 4
    K = len(plan["t_s"])
    assert K == len(csv_rows[1])
    assert np.array(plan["tendon_length_mm"]).shape == (K, 9)
    assert np.array(plan["section_q"]).shape == (K, 3, 3)
    assert np.array(plan["tip_m"]).shape == (K, 3)
    assert set(plan["metrics"]) >= {"solve_time_s", "min_clearance_m", "collision_free", "tip_path_length_m",
                                    "mean_squared_jerk", "max_strain_rate_per_s", "attached",
                                    "time_to_contact_s", "explored_area_m2"}
    assert plan["metrics"]["collision_free"] is True and plan["metrics"]["attached"] is False
    assert plan["metrics"]["time_to_contact_s"] is None or plan["metrics"]["time_to_contact_s"] >= 0
    assert plan["attachment"] is None
    assert plan["robot"] == load_default_robot().to_json_dict()


def test_plan_json_consistent_with_itself(plan):
    """section_q from the lengths (model), tip_m at the start from the base pose by hand,
    and metrics recomputed from tip_m."""
    model = TendrilModel(parse_robot(plan["robot"]))
    L = np.array(plan["tendon_length_mm"]) * 1e-3
    Q = model.evaluate(model.q_from_lengths, L)[0].reshape(-1, 3, 3)
    Q[:, :, 0] *= 1e3
    np.testing.assert_allclose(np.array(plan["section_q"]), Q, atol=2e-6)
    tip = np.array(plan["tip_m"])
    # row 0 is straight at the zero reference: base + entry * (616 + 290 + 98) mm
    p = np.array(plan["base_pose"]["position_m"])
    x, y, z, w = plan["base_pose"]["quaternion_xyzw"]
    ez = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    np.testing.assert_allclose(tip[0], p + ez * 1.004, atol=1e-6)
    seg = np.linalg.norm(np.diff(tip, axis=0), axis=1).sum()
    assert plan["metrics"]["tip_path_length_m"] == pytest.approx(seg, rel=1e-6)
    assert plan["metrics"]["min_clearance_m"] > 0
    t = np.array(plan["t_s"])
    np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-9)


def test_plan_folder_files(plan_dir):
    for name in ("plan.json", "schedule.csv", "schedule.json", "report.html", *PNGS):
        assert (plan_dir / name).is_file(), name
    for name in PNGS:
        assert (plan_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    html = (plan_dir / "report.html").read_text()
    assert "<html" in html.lower()
    # self-contained: nothing fetched from the network
    # (links inside the embedded plotting library are not fetches; tags that load are)
    assert not re.search(r"""<(script|img|link|iframe|source)\b[^>]*\b(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert not re.search(r"""@import\s+(url\()?["']?https?:""", html)
    leftovers = [p.name for p in plan_dir.parent.iterdir() if p.name != plan_dir.name]
    assert leftovers == []                                      # no temporary folders left behind


def test_no_report_skips_visuals(plan_dir_again):
    names = {p.name for p in plan_dir_again.iterdir()}
    assert names == {"plan.json", "schedule.csv", "schedule.json"}


def test_replan_into_plan_folder_replaces_it(plan_dir_again, tmp_path):
    d = _copy(plan_dir_again, tmp_path)
    assert main([*PLAN_ARGS, "--out", str(d), "--no-report"]) == 0
    assert (d / "schedule.csv").read_bytes() == (plan_dir_again / "schedule.csv").read_bytes()


# --------------------------------------------------------------------------------------
# 9. determinism


def test_schedule_csv_deterministic(plan_dir, plan_dir_again):
    assert (plan_dir / "schedule.csv").read_bytes() == (plan_dir_again / "schedule.csv").read_bytes()


def test_plan_json_deterministic_apart_from_solve_time(plan_dir, plan_dir_again):
    a = json.loads((plan_dir / "plan.json").read_text())
    b = json.loads((plan_dir_again / "plan.json").read_text())
    for p in (a, b):
        p["metrics"].pop("solve_time_s")
        p.pop("timing")  # wall-clock seconds of each step
        p.pop("outputs")  # which files were written (report and plots here, none there)
    assert a == b


def test_schedule_json_deterministic_apart_from_plan_sha(plan_dir, plan_dir_again):
    a = json.loads((plan_dir / "schedule.json").read_text())
    b = json.loads((plan_dir_again / "schedule.json").read_text())
    a.pop("plan_sha256")
    b.pop("plan_sha256")
    assert a == b


def test_schedule_json_byte_identical(plan_dir, plan_dir_again):
    """Same inputs, same schedule metadata (plan_sha256 leaves out the wall-clock solve time)."""
    assert (plan_dir / "schedule.json").read_bytes() == (plan_dir_again / "schedule.json").read_bytes()


# --------------------------------------------------------------------------------------
# 7. verify


def test_verify_passes_untouched(plan_dir, capsys):
    assert main(["verify", str(plan_dir)]) == 0
    assert "PASS" in capsys.readouterr().out


def test_verify_rate_jump(plan_dir, tmp_path, capsys):
    d = _copy(plan_dir, tmp_path)
    t, c = _read_counts(d)
    k = len(t) // 2
    c[k, 7] += 30                    # 30 counts in 0.1 s; the limit allows 20
    _write_counts(d, t, c)
    assert main(["verify", str(d)]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out
    assert re.search(rf"motor_7 step {k}\b.*rate limit", out), out


def test_verify_position_limit(plan_dir, tmp_path, capsys, act):
    d = _copy(plan_dir, tmp_path)
    t, c = _read_counts(d)
    _, hi = act.position_limits()
    # ramp base motor 0 within the rate limit (19 counts per 0.1 s) until past its upper limit
    ramp = np.minimum(19 * np.arange(len(t)), hi[0] + 40)
    assert ramp[-1] > hi[0]
    c[:, 0] = ramp
    _write_counts(d, t, c)
    assert main(["verify", str(d)]) == 1
    out = capsys.readouterr().out
    k = int(np.nonzero(ramp > hi[0])[0][0])
    assert re.search(rf"motor_0 step {k}\b.*position limits", out), out
    assert "rate limit" not in out


def test_verify_collision_with_scene_override(plan_dir, tmp_path, capsys):
    plan = json.loads((plan_dir / "plan.json").read_text())
    x, y, z = plan["base_pose"]["position_m"]
    scene = tmp_path / "box.toml"
    # a box around the base section, 0.3 m along the entry direction (+y) from the base
    scene.write_text(f"""format = "tendril-scene/1"
units = "m"

[base_pose]
position = [{x}, {y}, {z}]
quaternion_xyzw = {plan["base_pose"]["quaternion_xyzw"]}

[[objects]]
id = "blocker"
kind = "box"
shape = "box"
size = [0.05, 0.05, 0.05]
position = [{x}, {y + 0.3}, {z}]
quaternion_xyzw = [0.0, 0.0, 0.0, 1.0]
""")
    assert main(["verify", str(plan_dir), "--scene", str(scene)]) == 1
    out = capsys.readouterr().out
    assert re.search(r"collision at t = .* penetrates blocker", out), out


def test_verify_bend_into_rack(plan_dir, tmp_path, capsys):
    """Hand edit: from a third of the way on, the base bends 45 degrees (zero-mean pull of its
    tendon 1, ramped within the rate limit) and the robot swings into the rack."""
    d = _copy(plan_dir, tmp_path)
    t, c = _read_counts(d)
    k0 = len(t) // 3
    ramp = np.clip(np.arange(len(t)) - k0, 0, 10)
    c[:, 0] -= 18 * ramp                      # -4.7 mm: with +2.35 mm on 1 and 2, a pure 45 deg bend
    c[:, 1] += 9 * ramp
    c[:, 2] += 9 * ramp
    _write_counts(d, t, c)
    assert main(["verify", str(d)]) == 1
    out = capsys.readouterr().out
    assert re.search(r"collision at t = .* penetrates", out), out
    assert "rate limit" not in out and "position limits" not in out


def test_fine_check_refines_only_where_the_robot_moves():
    """One fast row among still ones: the still intervals need only the base 4x check.
    (Uniform refinement multiplies every interval by the worst one's factor, up to 8**6:
    ``verify`` of a long schedule with one hand-edited jump then runs out of memory.)"""
    from planner.core.acceptance import fine_configurations
    from planner.core.plan_types import Context, PlanRequest
    from scenes.loaders import load_scene

    robot = load_default_robot()
    ctx = Context(PlanRequest(scene=load_scene("builtin:iss-rack"), robot=robot, task="circumnutate",
                              method="heuristic"))
    t = 0.1 * np.arange(6)
    payout = np.zeros((6, 9))
    payout[3:, [7, 8]] = 15e-3                # the tip swings between knots 2 and 3
    L = ctx.act.lengths_from_payout(payout)
    tf, fine = fine_configurations(ctx, t, L)
    Qf = fine.Q
    assert len(Qf) == len(tf) and set(t) <= set(tf)
    still = np.sum((tf > t[0] + 1e-9) & (tf < t[2] - 1e-9))   # inside the two still intervals 0-1, 1-2
    assert still <= 2 * 4 + 1, f"{still} configurations checked where nothing moves"


def test_verify_detects_edited_plan_json(plan_dir, tmp_path, capsys):
    d = _copy(plan_dir, tmp_path)
    p = json.loads((d / "plan.json").read_text())
    p["message"] = "edited"
    (d / "plan.json").write_text(json.dumps(p))
    assert main(["verify", str(d)]) == 1
    assert "plan_sha256" in capsys.readouterr().out


@pytest.mark.parametrize("corrupt", ["header", "count", "columns", "step", "plan_json"])
def test_verify_corrupted_file_exit_2(plan_dir, tmp_path, capsys, corrupt):
    d = _copy(plan_dir, tmp_path)
    lines = (d / "schedule.csv").read_text().splitlines()
    if corrupt == "header":
        lines[0] = lines[0].replace("motor_8", "motor_9")
    elif corrupt == "count":
        lines[5] = lines[5].rsplit(",", 1)[0] + ",12.5"
    elif corrupt == "columns":
        lines[5] = lines[5] + ",3"
    elif corrupt == "step":
        lines[5] = "17" + lines[5][1:]
    if corrupt == "plan_json":
        (d / "plan.json").write_text('{"format": "tendril-plan/1", ')
    else:
        (d / "schedule.csv").write_text("\n".join(lines) + "\n")
    assert main(["verify", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert ("schedule.csv" in err) or ("plan.json" in err)


def test_verify_not_a_folder(tmp_path, capsys):
    assert main(["verify", str(tmp_path / "nothing")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


# --------------------------------------------------------------------------------------
# 12. C header export


def test_c_header_export_compiles_and_matches(plan_dir, tmp_path):
    d = _copy(plan_dir, tmp_path)
    assert main(["schedule", "export", str(d)]) == 0
    header = (d / "schedule.h").read_text()
    t, counts = _read_counts(d)
    K = len(t)
    assert re.search(r"const int32_t tendril_schedule_counts\[TENDRIL_SCHEDULE_STEPS\]"
                     r"\[TENDRIL_SCHEDULE_MOTORS\]", header)
    assert f"#define TENDRIL_SCHEDULE_STEPS {K}" in header
    # the array rows, parsed as text, are the CSV rows
    body = header.split("tendril_schedule_counts[", 1)[1]
    parsed = [[int(v) for v in m.split(",")] for m in re.findall(r"\{([-\d, ]+)\}", body)]
    np.testing.assert_array_equal(np.array(parsed), counts)
    # a C compiler is a stated requirement (README), so its absence fails here, not skips
    assert shutil.which("gcc") is not None, "gcc is required to check the C header"
    prog = tmp_path / "main.c"
    prog.write_text("""#include <stdio.h>
#include <inttypes.h>
#include "schedule.h"
int main(void) {
  int64_t sum = 0, wsum = 0;
  for (int k = 0; k < TENDRIL_SCHEDULE_STEPS; ++k)
    for (int m = 0; m < TENDRIL_SCHEDULE_MOTORS; ++m) {
      sum += tendril_schedule_counts[k][m];
      wsum += (int64_t)(k + 1) * (m + 1) * tendril_schedule_counts[k][m];
    }
  printf("%d %" PRId64 " %" PRId64 " %u\\n", TENDRIL_SCHEDULE_STEPS, sum, wsum,
         (unsigned)tendril_schedule_t_ms[TENDRIL_SCHEDULE_STEPS - 1]);
  return 0;
}
""")
    exe = tmp_path / "sum"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-I", str(d), str(prog), "-o", str(exe)],
                   check=True, capture_output=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    w = np.outer(np.arange(1, K + 1), np.arange(1, 10))
    assert out == [str(K), str(int(counts.sum())), str(int((w * counts).sum())), str(int(round(t[-1] * 1000)))]
