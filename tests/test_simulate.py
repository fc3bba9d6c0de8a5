"""``tendril simulate`` (issue 25): the demo plan's schedule through the compiled firmware core
against the plant, each injected fault's documented outcome, the header checks, the serial
protocol's recovery, determinism. Counts, N, mm, s as simulation.json."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from planner.cli.main import main as tendril
from planner.core.verify import verify_folder
from planner.simulate import binding, build, setup
from planner.simulate.faults import EXPECTED, KINDS, parse_fault
from planner.simulate.run import simulate_folder


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "demo"
    args = ["plan", "--scene", "builtin:iss-rack", "--task", "attach", "--plots", "none", "--out", str(out)]
    assert tendril(args) == 0
    return out


@pytest.fixture(scope="module")
def inputs(demo) -> setup.Inputs:
    return setup.load_inputs(demo, verify_folder(demo))


def _run(inputs: setup.Inputs, header: str | None = None, fault: str | None = None, **cfg_fields):
    lib = build.build_host_library(header or inputs.header)
    cfg, _, _ = setup.config(inputs, parse_fault(fault) if fault else None, 0)
    for k, v in cfg_fields.items():
        setattr(cfg, k, v)
    return binding.run(lib, cfg, len(inputs.sched.t_s), float(inputs.sched.t_s[-1]))


def test_demo_simulates_inside_what_verify_accepted(demo, capsys) -> None:
    assert tendril(["simulate", str(demo)]) == 0
    printed = capsys.readouterr().out
    assert "tracking error max" in printed and "tip deviation" in printed
    doc = json.loads((demo / "simulation.json").read_text())
    assert (demo / "simulation.png").stat().st_size > 10_000
    assert doc["final_state"] == "done" and doc["rows_reached"] == doc["rows"] and doc["faults"] == []
    assert doc["limits_exceeded"] == [] and doc["problems"] == []
    assert all(0 <= e <= tol for e, tol in zip(doc["tracking_error_counts_max"], doc["tracking_tolerance_counts"],
                                               strict=True))
    band = doc["tension_band"]
    assert min(doc["tension_n_min"]) > band["tension_min_n"] and max(doc["tension_n_max"]) < band["tension_max_n"]
    assert 0.0 <= doc["tip_deviation_mm_median"] <= doc["tip_deviation_mm_max"] < 5.0
    # the moving motors really moved (a controller that never left row 0 would pass the checks above)
    assert max(doc["position_counts_max"]) > 1000


def test_achieved_rows_match_the_schedule_and_the_tip_follows(inputs) -> None:
    """Independent of the controller's own bookkeeping: the plant's shaft counts at each row time
    are within a few counts of the row, and the tip of those counts (forward kinematics) is within
    the reported deviation of the planned tip."""
    out = _run(inputs)
    assert out.row_reached.all()
    err = np.abs(out.row_counts - inputs.sched.counts)
    assert err.max() < 6.0
    from planner.simulate.outcome import tip_deviation_mm, tips_mm
    dev = tip_deviation_mm(inputs, out)
    planned = tips_mm(inputs, inputs.sched.counts)
    assert np.linalg.norm(planned[-1] - planned[0]) > 50.0          # the tip travels; deviation is small against it
    assert dev.max() < 0.05 * np.linalg.norm(planned[-1] - planned[0])


@pytest.mark.parametrize("kind", KINDS)
def test_each_fault_ends_in_its_documented_state(demo, kind) -> None:
    sim = simulate_folder(demo, fault=parse_fault(kind), plot=False)
    doc = sim.doc
    out = doc["fault_outcome"]
    assert out["as_documented"], out
    assert doc["final_state"] == EXPECTED[kind].state
    assert sim.problems                                  # a fault is motion verify did not accept: exit 1
    assert not [p for p in doc["limits_exceeded"] if "position" in p]   # no motor past its position limits
    assert doc["log_dropped"] == 0
    # nothing lost from the log: every state change is there, in order, chained from ok
    states = ["ok"] + [e["to"] for e in doc["log"]]
    assert all(e["from"] == states[i] for i, e in enumerate(doc["log"]))
    assert states[-1] == doc["final_state"]
    if kind in ("stall", "encoder-loss", "snap", "jam"):
        stop = next(e for e in doc["log"] if e["to"] in ("controlled-stop", "e-stop"))
        assert stop["motor"] == doc["injected_fault"]["motor"]


def test_fault_on_the_command_line(demo, capsys) -> None:
    assert tendril(["simulate", str(demo), "--no-plot", "--fault", "snap:motor=7,t=20"]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1].startswith("simulate: the executed motion leaves what verify accepted: slack at t = ")
    assert "motor_7" in lines[-1]
    assert tendril(["simulate", str(demo), "--fault", "melt"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_header_refusals(inputs) -> None:
    refused = _run(inputs, header=inputs.header.replace('VERIFY_VERDICT "PASS"', 'VERIFY_VERDICT "FAIL"'))
    assert binding.STATES[refused.result.final_state] == "refused" and refused.result.header_error == 4
    assert np.abs(refused.samples[:, 2 + 27:2 + 36]).max() == 0.0          # never drove
    older = inputs.header.replace("_HEADER_FORMAT 2", "_HEADER_FORMAT 1")
    assert older != inputs.header
    with pytest.raises(RuntimeError, match="HEADER_FORMAT"):               # another format does not compile in
        build.build_host_library(older)


def test_corrupted_frames_are_sent_again(inputs) -> None:
    out = _run(inputs, corrupt_every=5)
    r = out.result
    assert binding.STATES[r.final_state] == "done" and r.crc_errors > 10 and r.naks >= r.crc_errors
    assert out.row_reached.all()


def test_same_inputs_same_file(demo) -> None:
    a = simulate_folder(demo, plot=False).doc
    b = simulate_folder(demo, plot=False).doc
    for d in (a, b):
        d.pop("timing"), d.pop("control_tick_us_max")
    assert json.dumps(a) == json.dumps(b)
    c = simulate_folder(demo, seed=1, plot=False).doc
    assert c["tension_n_min"] == a["tension_n_min"] or c["tracking_error_counts_max"] != a["tracking_error_counts_max"]


def test_a_statics_plan_is_supervised_against_its_own_per_row_bands(tmp_path) -> None:
    out = tmp_path / "statics"
    robot = Path(__file__).resolve().parent / "data" / "statics_robot.toml"
    assert tendril(["plan", "--robot", str(robot), "--scene", "builtin:iss-rack", "--task", "attach", "--plots",
                    "none", "--out", str(out)]) == 0
    inp = setup.load_inputs(out, verify_folder(out))
    assert "#define TENDRIL_SCHEDULE_HAS_ROW_TENSION_BANDS 1" in inp.header
    assert inp.statics_tension_n is not None and np.allclose(inp.t0_n, inp.statics_tension_n)
    sim = simulate_folder(out, plot=False)
    doc = sim.doc
    assert doc["tension_band"]["kind"].startswith("per-row") and not sim.problems, sim.problems
    assert min(doc["tension_margin_low_n"]) > 0.0 and min(doc["tension_margin_high_n"]) > 0.0
    # the bands follow the plan's own tensions, row by row (not one fixed band)
    from planner.simulate.header import bands
    b = bands(inp.robot, inp.statics_tension_n)
    T = inp.statics_tension_n
    assert np.all(b["row_tension_min_n"] <= T) and np.all(T <= b["row_tension_max_n"])
    assert np.ptp(b["row_tension_min_n"], axis=0).max() > 0.1 and b["row_tension_min_n"].max() > 0.1


def test_the_exported_header_builds_the_firmware(inputs, demo, tmp_path) -> None:
    """``python -m planner.simulate.export`` writes the header the simulation compiles, and the
    firmware's own Makefile builds the host library with it unchanged."""
    import subprocess
    import sys

    out = tmp_path / "schedule.h"
    subprocess.run([sys.executable, "-m", "planner.simulate.export", str(demo), str(out)], check=True)
    assert out.read_text() == inputs.header
    firmware = Path(__file__).resolve().parents[1] / "firmware"
    run = subprocess.run(["make", "-C", str(firmware), "host", f"SCHEDULE={out}", f"B={tmp_path / 'build'}"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "build" / "host" / "libtendril_fw.so").stat().st_size > 10_000


# --- streamed mode: schedules longer than flash (firmware/README.md "Streamed mode") ---

@pytest.fixture(scope="module")
def streamed_inputs(demo) -> setup.Inputs:
    return setup.load_inputs(demo, verify_folder(demo), streamed=True)


def _independent_block_crcs(sched, block_rows: int) -> list[int]:
    """The block CRCs from a numpy structured array and binascii (not the writer's struct/zlib path)."""
    import binascii

    rows = np.zeros(len(sched.t_s), dtype=[("k", "<u4"), ("t", "<u4"), ("c", "<i4", (9,))])
    rows["k"] = np.arange(len(sched.t_s))
    rows["t"] = np.round(np.asarray(sched.t_s) * 1000.0).astype(np.uint32)
    rows["c"] = np.asarray(sched.counts)
    return [binascii.crc32(rows[i:i + block_rows].tobytes()) for i in range(0, len(rows), block_rows)]


def test_the_streamed_header_has_no_rows_and_the_block_table(inputs, streamed_inputs) -> None:
    from planner.core.schedule import STREAM_BLOCK_ROWS

    flash, streamed = inputs.header, streamed_inputs.header
    assert "_STREAMED" not in flash and "tendril_schedule_counts[" in flash
    assert "#define TENDRIL_SCHEDULE_STREAMED 1" in streamed
    assert "tendril_schedule_counts[" not in streamed and "tendril_schedule_t_ms[" not in streamed
    # every other format-2 constant is the flash header's, line for line
    keep = [ln for ln in flash.splitlines() if "_t_ms[" not in ln and "_counts[" not in ln]
    head = keep[:keep.index("#define TENDRIL_SCHEDULE_HAS_TENSION_BANDS 1") + 3]
    assert streamed.splitlines()[:len(head)] == head
    crcs = [int(x.strip().rstrip("u"), 16) for x in streamed.split("block_crc32[TENDRIL_SCHEDULE_BLOCKS] = {")[1]
            .split("}")[0].split(",")]
    assert crcs == _independent_block_crcs(inputs.sched, STREAM_BLOCK_ROWS)
    assert f"#define TENDRIL_SCHEDULE_BLOCKS {-(-len(inputs.sched.t_s) // STREAM_BLOCK_ROWS)}" in streamed


def test_export_streamed_on_the_command_line(demo, tmp_path, streamed_inputs) -> None:
    out = tmp_path / "streamed.h"
    assert tendril(["schedule", "export", str(demo), "--streamed", "--out", str(out)]) == 0
    assert out.read_text() == streamed_inputs.header


def test_a_schedule_longer_than_the_flash_budget_runs_streamed(demo, capsys) -> None:
    """The demo's 201 rows need 8040 bytes of row arrays; with a 4000-byte flash budget the flash
    header is refused (exit 2, one line), the streamed one plays every row to done."""
    from planner.simulate import flash

    assert flash.row_table_bytes(201, False) == 8040 > 4000
    assert tendril(["simulate", str(demo), "--no-plot", "--flash-budget", "4000"]) == 2
    assert "more than the budget of 4000 bytes" in capsys.readouterr().err
    assert tendril(["simulate", str(demo), "--no-plot", "--flash-budget", "4000", "--streamed"]) == 0
    assert "streamed" in capsys.readouterr().out
    doc = json.loads((demo / "simulation.json").read_text())
    assert doc["streamed"] and doc["final_state"] == "done" and doc["rows_reached"] == doc["rows"] == 201
    assert doc["serial"]["blocks_rejected"] == 0 and doc["problems"] == []
    assert max(doc["position_counts_max"]) > 1000


def test_streamed_serial_loss_and_corrupted_frames(demo, streamed_inputs) -> None:
    sim = simulate_folder(demo, fault=parse_fault("serial-loss"), plot=False, streamed=True)
    f = sim.doc["fault_outcome"]
    assert f["final_state"] == "controlled-stop" and f["as_documented"] and "hold-timeout" in f["causes"]
    out = _run(streamed_inputs, corrupt_every=4)
    r = out.result
    assert binding.STATES[r.final_state] == "done" and r.crc_errors > 10 and r.blocks_rejected == 0
    assert out.row_reached.all()


def test_a_streamed_block_unlike_the_table_is_never_played(streamed_inputs) -> None:
    """The host streams row 40 with one count changed by 1 (inside every limit; each frame's
    CRC-16 good): block 2 (rows 32..47) fails its CRC-32 as soon as it is in (the host streams
    ahead, so while the robot is still in block 0), and the robot stops; no row of it is played."""
    import ctypes as C

    from planner.core.schedule import STREAM_BLOCK_ROWS

    inp = streamed_inputs
    still = [m for m in range(9) if np.ptp(inp.rows_counts[:, m]) == 0]
    assert still, "a motor that does not move"
    rows = inp.rows_counts.copy()
    rows[40, still[0]] += 1
    lib = build.build_host_library(inp.header)
    cfg, _, _ = setup.config(inp, None, 0)
    cfg.rows_counts = rows.ctypes.data_as(C.POINTER(C.c_int32))
    out = binding.run(lib, cfg, len(inp.sched.t_s), float(inp.sched.t_s[-1]))
    first = 40 // STREAM_BLOCK_ROWS * STREAM_BLOCK_ROWS
    assert binding.STATES[out.result.final_state] == "controlled-stop" and out.result.blocks_rejected >= 1
    bad = [e for e in out.log if e["event"] == "block-invalid"]
    assert len(bad) == 1 and bad[0]["row"] == first and bad[0]["to"] == "controlled-stop"
    assert out.row_reached[0] and not out.row_reached[first:].any()
    assert bad[0]["t_s"] < float(inp.sched.t_s[first])


def _long_schedule(sched, repeats: int):
    """The demo's rows there and back ``repeats`` times (continuous; times increasing)."""
    from planner.core.schedule import Schedule

    t, c = np.asarray(sched.t_s), np.asarray(sched.counts)
    period = float(t[-1] - t[0]) + float(t[1] - t[0])
    ts = [t + i * period for i in range(repeats)]
    cs = [c if i % 2 == 0 else c[::-1] for i in range(repeats)]
    return Schedule(np.concatenate(ts), np.concatenate(cs))


def _arm_flash_bytes(header: str, tmp: Path) -> int:
    import re
    import subprocess

    (tmp / "schedule.h").write_text(header)
    firmware = Path(__file__).resolve().parents[1] / "firmware"
    run = subprocess.run(["make", "-C", str(firmware), "arm", f"SCHEDULE={tmp / 'schedule.h'}", f"B={tmp / 'b'}"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    return int(re.search(r"flash: (\d+) bytes", run.stdout).group(1))


def test_the_streamed_image_grows_by_the_block_table_only(demo, streamed_inputs, tmp_path) -> None:
    """Cortex-M3 images of the streamed demo header (201 rows) and of a 40-times longer schedule
    (8040 rows, whose flash header would need 321600 bytes of rows): the flash differs by the
    block table's 8 bytes per 16 rows and nothing else."""
    import dataclasses
    import shutil

    from planner.core.schedule import c_header_text
    from planner.simulate import flash

    if shutil.which("arm-none-eabi-gcc") is None:
        # as the browser test: CI (.ci/run installs the toolchain) must run it; a developer
        # machine without the Cortex-M3 toolchain says so instead of failing `make test`
        if os.environ.get("TENDRIL_REQUIRE_ARM") == "1":
            pytest.fail("arm-none-eabi-gcc is not installed but TENDRIL_REQUIRE_ARM=1")
        pytest.skip("no arm-none-eabi-gcc (Debian's gcc-arm-none-eabi; .ci/run installs it)")
    verdict = verify_folder(demo)
    long = _long_schedule(verdict.schedule, 40)
    check = dataclasses.replace(verdict.check, tension_min_n=(0.1,) * 9, tension_max_n=(40.0,) * 9)
    long_header = c_header_text(long, verdict.robot, check=check, streamed_block_rows=16)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    short = _arm_flash_bytes(streamed_inputs.header, tmp_path / "a")
    longer = _arm_flash_bytes(long_header, tmp_path / "b")
    assert len(long.t_s) == 8040 and flash.row_table_bytes(8040, False) == 321600
    grow = flash.block_table_bytes(8040) - flash.block_table_bytes(201)
    assert grow == 8 * (503 - 13) and abs((longer - short) - grow) <= 8, (short, longer)
