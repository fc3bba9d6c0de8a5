"""``tendril batch`` on Dask: the table, resume, worker death, failing tasks, bad input.

One LocalCluster of 2 single-threaded worker processes (``planner.batch.driver.open_client``, the
same helper the command uses, with ``retries=1``: a task is rerun after one worker death
and recorded as ``error`` after the second) serves every test; the command line reaches it
with ``--scheduler``. Tasks are small: the heuristic with one tip cycle (~0.4 s) and the
optimal planner at 30 knots. Runners that kill workers are defined here and shipped to the
workers by value (cloudpickle), so nothing test-only lives in the package.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import signal
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cloudpickle
import pytest

from planner.batch.driver import COLUMNS, RunSettings, open_client, parse_scenes, run_batch, run_task
from planner.cli.batch import batch_from_args
from planner.cli.main import build_parser, main

cloudpickle.register_pickle_by_value(sys.modules[__name__])

ROOT = Path(__file__).resolve().parents[1]
ONE_BAR = ROOT / "tests" / "data" / "optimal_one_bar.toml"
# a 30-knot attach: the widening loop (default 10 mm per loop) meets the one-bar scene's bar
# between knots at this resolution, so these batch mechanics tests keep the loop's radius
SMALL = ["--heuristic-sections", "tip", "--heuristic-cycles", "1", "--knots", "30", "--amplitude-growth-mm", "0",
         "--quiet"]


@pytest.fixture(scope="module")
def client():
    with open_client(None, workers=2, retries=1) as c:
        yield c


def _cli(client, out: Path, scenes: list[str], *extra: str, methods: str = "heuristic",
         task: str = "circumnutate") -> list[str]:
    return ["batch", "--scenes", *scenes, "--task", task, "--methods", methods, "--out", str(out),
            "--scheduler", client.scheduler.address, *SMALL, *extra]


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames) == COLUMNS
        return list(reader)


def _one_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("tendril:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ----------------------------------------------------------------------------- specification
def test_scene_ranges_and_sweeps_expand_and_ids_are_stable(tmp_path):
    assert parse_scenes(["iss-rack:0-3,7,10-12"]) == [f"builtin:iss-rack?seed={s}" for s in (0, 1, 2, 3, 7, 10, 11, 12)]
    listing = tmp_path / "scenes.txt"
    listing.write_text(f"# racks and a file\niss-rack:2\n{ONE_BAR.relative_to(ROOT)}\n")
    (tmp_path / "tests" / "data").mkdir(parents=True)
    (tmp_path / "tests" / "data" / ONE_BAR.name).write_bytes(ONE_BAR.read_bytes())
    assert parse_scenes([f"@{listing}", "iss-rack:2"]) == ["builtin:iss-rack?seed=2",
                                                           str(tmp_path / "tests" / "data" / ONE_BAR.name)]

    def tasks(*extra):
        args = build_parser().parse_args(["batch", "--scenes", "iss-rack:0-1", "--task", "circumnutate", "--out", "x",
                                          "--methods", "optimal,heuristic", *extra])
        return batch_from_args(args).tasks

    swept = tasks("--sweep", "period-s=10,20", "--sweep", "heuristic-sections=tip;middle,tip")
    assert len(swept) == 2 * 2 * 2 * 2
    opt = [t for t in swept if t.method == "optimal"]
    assert sorted({(t.optimal.task.period_s, t.heuristic.sections) for t in opt}) == [
        (10.0, ("middle", "tip")), (10.0, ("tip",)), (20.0, ("middle", "tip")), (20.0, ("tip",))]
    assert json.loads(opt[0].options) == {"period-s": opt[0].optimal.task.period_s,
                                          "heuristic-sections": ",".join(opt[0].heuristic.sections)}
    assert len({t.task_id for t in swept}) == len(swept)
    assert [t.task_id for t in tasks()] == [t.task_id for t in tasks()]  # stable across runs
    # an id changes with the options its method reads, and only with those
    changed, base = tasks("--knots", "31"), tasks()
    assert {t.task_id for t in base if t.method == "optimal"}.isdisjoint({t.task_id for t in changed})
    assert [t.task_id for t in base if t.method == "heuristic"] == [t.task_id for t in changed
                                                                    if t.method == "heuristic"]


# ----------------------------------------------------------------------------- the table
def test_two_workers_produce_the_table(client, tmp_path, capsys):
    from planner.core.plan_types import PlanRequest
    from planner.heuristic.sequence import HeuristicOptions
    from planner.methods import plan
    from scenes.loaders import load_scene
    from tendril_model import load_robot

    out = tmp_path / "b"
    code = main(_cli(client, out, ["iss-rack:0", str(ONE_BAR)], methods="optimal,heuristic", task="attach"))
    printed = capsys.readouterr().out
    assert code == 0
    assert not (out / ".batch.lock").exists()  # a finished batch leaves no lock file behind
    rows = _rows(out)
    assert len(rows) == 4 and len({r["task_id"] for r in rows}) == 4
    scenes = ["builtin:iss-rack?seed=0", str(ONE_BAR)]
    assert sorted((r["scene"], r["method"]) for r in rows) == sorted(
        (s, m) for s in scenes for m in ("optimal", "heuristic"))
    assert len({r["worker"] for r in rows}) == 2  # both workers ran tasks

    # the heuristic row holds what the planner measures, run here directly at the size the
    # batch matched it to (--match optimal, the default: the step against the optimal loop)
    heu = next(r for r in rows if r["scene"] == str(ONE_BAR) and r["method"] == "heuristic")
    from planner.methods import match_options
    from planner.optimal.params import optimal_options

    sized, _, _ = match_options("optimal", load_robot(None), HeuristicOptions(sections=("tip",), cycles=1),
                                optimal_options({"amplitude_growth_mm": 0}), 0.1)
    assert sized.step_mm != 5.1
    res = plan(PlanRequest(scene=load_scene(str(ONE_BAR)), robot=load_robot(None), task="attach", method="heuristic",
                           heuristic=sized))
    assert heu["status"] == res.status and heu["message"] == res.message
    for key in ("min_clearance_m", "tip_path_length_m", "mean_squared_jerk", "max_strain_rate_per_s",
                "explored_area_m2"):
        assert float(heu[key]) == pytest.approx(res.metrics[key], rel=1e-9), key
    assert heu["collision_free"] == str(res.metrics["collision_free"]).lower()
    opt = next(r for r in rows if r["scene"] == str(ONE_BAR) and r["method"] == "optimal")
    assert (opt["status"], opt["attached"], opt["attached_feature"]) == ("ok", "true", "bar")
    assert float(opt["time_to_contact_s"]) > 0

    summary = json.loads((out / "summary.json").read_text())
    for m in ("optimal", "heuristic"):
        mine = [r for r in rows if r["method"] == m]
        stats = summary["per_method"][m]
        assert stats["runs"] == 2
        assert stats["success_rate"] == pytest.approx(sum(r["status"] == "ok" for r in mine) / 2)
        assert stats["attach_rate"] == pytest.approx(sum(r["attached"] == "true" for r in mine) / 2)
        assert stats["median_solve_time_s"] == pytest.approx(statistics.median(float(r["solve_time_s"]) for r in mine))
    pair = summary["pairs"][0]
    assert (pair["a"], pair["b"], pair["pairs"]) == ("optimal", "heuristic", 2)
    by = {(r["scene"], r["method"]): r for r in rows}
    ratios = [float(by[s, "optimal"]["solve_time_s"]) / float(by[s, "heuristic"]["solve_time_s"]) for s in scenes]
    assert pair["ratios"]["solve_time_s"]["median"] == pytest.approx(statistics.median(ratios))
    assert pair["ratios"]["solve_time_s"]["n"] == 2
    jerk = [float(by[s, "optimal"]["mean_squared_jerk"]) / float(by[s, "heuristic"]["mean_squared_jerk"])
            for s in scenes]
    assert pair["ratios"]["mean_squared_jerk"]["median"] == pytest.approx(statistics.median(jerk))
    assert pair["ok"]["a_only"] == sum(by[s, "optimal"]["status"] == "ok" and by[s, "heuristic"]["status"] != "ok"
                                       for s in scenes)
    assert "paired optimal / heuristic: 2 pairs" in printed
    assert any(ln.startswith("optimal ") for ln in printed.splitlines())
    assert (out / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "batch.json").read_text())["n_tasks"] == 4


# ----------------------------------------------------------------------------- resume
def test_rerun_skips_finished_rows_and_repairs_a_torn_line(client, tmp_path, capsys):
    out = tmp_path / "b"
    args = _cli(client, out, ["iss-rack:0-2"])
    assert main(args) == 0
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    assert len(lines) == 4
    # a crash: one row made it, the second was half written
    (out / "results.csv").write_text("".join(lines[:2]) + lines[2][:40])
    capsys.readouterr()
    assert main(args) == 0
    assert "ran 2, skipped 1" in capsys.readouterr().out
    after = (out / "results.csv").read_text().splitlines(keepends=True)
    assert after[:2] == lines[:2]  # the finished row is untouched (not rerun)
    assert len(after) == 4 and all(ln.endswith("\n") for ln in after)
    rows = _rows(out)
    assert sorted(r["scene"] for r in rows) == [f"builtin:iss-rack?seed={s}" for s in range(3)]
    assert all(r["status"] == "ok" for r in rows)
    # everything finished: no scheduler is needed (nothing listens on port 1)
    snapshot = (out / "results.csv").read_bytes()
    dead = [a if a != client.scheduler.address else "tcp://127.0.0.1:1" for a in args]
    assert main(dead) == 0
    assert "ran 0, skipped 3" in capsys.readouterr().out
    assert (out / "results.csv").read_bytes() == snapshot
    # a different batch into the same folder is refused, nothing changes
    other = [a if a != "iss-rack:0-2" else "iss-rack:0-3" for a in args]
    assert main(other) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--out" in line and "different batch" in line and "scenes" in line
    assert (out / "results.csv").read_bytes() == snapshot


def test_a_busy_or_foreign_folder_is_refused(tmp_path, capsys):
    from planner.batch.driver import folder_lock

    args = ["batch", "--scenes", "iss-rack:0", "--task", "circumnutate", "--methods", "heuristic", *SMALL,
            "--scheduler", "tcp://127.0.0.1:1"]  # refused before any connection is tried
    busy = tmp_path / "busy"
    with folder_lock(busy):
        assert main([*args, "--out", str(busy)]) == 2
        assert [p.name for p in busy.iterdir()] == [".batch.lock"]
    assert "another tendril batch" in _one_line(capsys.readouterr().err)
    assert list(busy.iterdir()) == []  # the lock file goes with the lock
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine\n")
    assert main([*args, "--out", str(foreign)]) == 2
    assert "not a tendril batch folder" in _one_line(capsys.readouterr().err)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]


# ----------------------------------------------------------------------------- failures
def test_task_that_raises_is_an_error_row_and_the_rest_complete(client, tmp_path, capsys):
    broken = tmp_path / "broken.toml"
    broken.write_text("this is [not a scene\n")
    out = tmp_path / "b"
    args = _cli(client, out, ["iss-rack:0-1", str(broken)])
    assert main(args) == 0
    rows = {r["scene"]: r for r in _rows(out)}
    assert len(rows) == 3
    bad = rows[str(broken)]
    assert bad["status"] == "error" and "SceneInputError" in bad["message"] and str(broken) in bad["message"]
    assert bad["solve_time_s"] == ""
    assert bad["worker"].startswith("tcp://") and float(bad["wall_time_s"]) > 0  # caught on the worker
    for s in ("builtin:iss-rack?seed=0", "builtin:iss-rack?seed=1"):
        assert rows[s]["status"] == "ok" and float(rows[s]["tip_path_length_m"]) > 0
    assert json.loads((out / "summary.json").read_text())["per_method"]["heuristic"]["errors"] == 1
    capsys.readouterr()
    assert main(args) == 0  # error rows are kept and skipped by default ...
    assert "ran 0, skipped 3" in capsys.readouterr().out
    assert main([*args, "--retry-errors"]) == 0  # ... and rerun on request; the new row supersedes
    assert "ran 1, skipped 2" in capsys.readouterr().out
    rows = _rows(out)
    assert len(rows) == 4 and [r["scene"] for r in rows].count(str(broken)) == 2


def _tasks(scenes: str) -> tuple:
    args = build_parser().parse_args(["batch", "--scenes", scenes, "--task", "circumnutate", "--methods", "heuristic",
                                      "--out", "unused", *SMALL])
    return batch_from_args(args)


def _slow_first_attempt(marker: str, victim: str, task, settings: RunSettings):
    """Runner: the victim's first attempt announces its pid and hangs (to be killed)."""
    if task.scene == victim and not os.path.exists(marker):
        from distributed import get_worker

        with open(marker + ".tmp", "w") as fh:
            fh.write(f"{os.getpid()} {get_worker().address}")
        os.replace(marker + ".tmp", marker)
        time.sleep(120)
    return run_task(task, settings)


def _kills_its_worker(victim: str, task, settings: RunSettings):
    """Runner: the victim kills every worker that runs it."""
    if task.scene == victim:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_task(task, settings)


def test_worker_killed_mid_task_still_gives_every_row(client, tmp_path):
    batch = _tasks("iss-rack:0-3")
    victim = "builtin:iss-rack?seed=1"
    marker = str(tmp_path / "victim-started")
    runner = functools.partial(_slow_first_attempt, marker, victim)
    with ThreadPoolExecutor(1) as pool:
        job = pool.submit(run_batch, batch, tmp_path / "b", lambda: _Borrowed(client), runner=runner)
        deadline = time.monotonic() + 60
        while not os.path.exists(marker) and time.monotonic() < deadline and not job.done():
            time.sleep(0.05)
        pid, killed = Path(marker).read_text().split()
        os.kill(int(pid), signal.SIGKILL)
        outcome = job.result(timeout=120)
    assert outcome.missing == 0 and len(outcome.rows) == 4
    assert all(r["status"] == "ok" for r in outcome.rows)
    row = next(r for r in outcome.rows if r["scene"] == victim)
    assert row["worker"] != killed  # rerun on another (or the restarted) worker
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid), 0)
    assert len(_rows(tmp_path / "b")) == 4


def test_task_that_keeps_killing_workers_is_an_error_row(client, tmp_path):
    batch = _tasks("iss-rack:0-2")
    victim = "builtin:iss-rack?seed=0"
    outcome = run_batch(batch, tmp_path / "b", lambda: _Borrowed(client),
                        runner=functools.partial(_kills_its_worker, victim))
    rows = {r["scene"]: r for r in outcome.rows}
    assert outcome.missing == 0 and len(rows) == 3
    assert rows[victim]["status"] == "error" and "KilledWorker" in rows[victim]["message"]
    assert rows[victim]["worker"].startswith("tcp://")  # the last worker that died running it
    assert all(rows[s]["status"] == "ok" for s in rows if s != victim)
    deadline = time.monotonic() + 30  # the nannies restart the killed workers
    while len(client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)


class _Borrowed:
    """The module's client as the context manager run_batch expects (not closed on exit)."""

    def __init__(self, client) -> None:
        self.client = client

    def __enter__(self):
        return self.client

    def __exit__(self, *exc) -> None:
        return None


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("scenes,option,shown", [
    ("iss-rack:5-2", "--scenes", "5-2"), ("iss-rack:0-x", "--scenes", "x"), ("rack:0-3", "--scenes", "rack"),
    ("missing.toml", "--scenes", "missing.toml"), ("iss-rack:", "--scenes", "iss-rack")])
def test_bad_scene_range_is_exit_2(tmp_path, capsys, scenes, option, shown):
    out = tmp_path / "b"
    assert main(["batch", "--scenes", scenes, "--task", "attach", "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert option in line and shown in line
    assert not out.exists()


@pytest.mark.parametrize("extra,option,shown", [
    (["--methods", "optimal,magic"], "--methods", "magic"), (["--sweep", "wobble=1,2"], "--sweep", "wobble"),
    (["--sweep", "period-s=10,fast"], "--period-s", "fast"), (["--workers", "0"], "--workers", "0")])
def test_unknown_method_or_option_is_exit_2(tmp_path, capsys, extra, option, shown):
    out = tmp_path / "b"
    assert main(["batch", "--scenes", "iss-rack:0-1", "--task", "attach", "--out", str(out), *extra]) == 2
    line = _one_line(capsys.readouterr().err)
    assert option in line and shown in line
    assert not out.exists()



def test_summary_breaks_a_sweep_down_per_point():
    """Hand-made rows: two sweep points x two methods; every figure is checked by hand."""
    from planner.batch.summary import format_summary, summarize

    def row(method, point, status, solve, free, attached, contact):
        return {"method": method, "options": point, "status": status, "solve_time_s": solve, "scene": "s",
                "task": "attach", "seed": 0, "collision_free": free, "attached": attached,
                "time_to_contact_s": contact, "min_clearance_m": 0.01, "mean_squared_jerk": 1.0,
                "tip_path_length_m": 1.0}

    a, b = '{"period-s":20.0}', '{"period-s":30.0}'
    rows = [row("optimal", a, "ok", 1.0, True, True, 50.0), row("optimal", b, "infeasible", 3.0, False, False, None),
            row("heuristic", a, "infeasible", 0.1, False, False, None), row("heuristic", b, "ok", 0.2, True, True,
                                                                             70.0)]
    s = summarize(rows, ["optimal", "heuristic"], task="attach")
    assert s["per_method"]["optimal"]["success_rate"] == 0.5
    assert s["per_method"]["optimal"]["median_solve_time_s"] == 2.0
    assert s["per_point"][a]["optimal"]["attach_rate"] == 1.0 and s["per_point"][b]["optimal"]["attach_rate"] == 0.0
    assert s["per_point"][b]["heuristic"]["median_time_to_contact_s"] == 70.0
    assert s["pairs"][0]["ratios"]["solve_time_s"]["median"] == pytest.approx(12.5)  # median of 10 and 15
    text = format_summary(s)
    assert "sweep point" in text and text.count('{"period-s":30.0}') == 2
    assert "per_point" not in summarize(rows[:1], ["optimal"])  # no sweep, no breakdown


def test_summary_contact_curve_quartiles_and_rates_by_hand():
    """Four runs of one method, contacts at 5, 10 and 30 s and none: every new figure by hand."""
    from planner.batch.summary import CONTACT_WITHIN_S, contact_curve, format_summary, summarize

    def row(status, free, attached, contact, area):
        return {"method": "heuristic", "options": "{}", "status": status, "solve_time_s": 0.1, "scene": "s",
                "task": "circumnutate", "seed": 0, "collision_free": free, "attached": attached,
                "time_to_contact_s": contact, "min_clearance_m": 0.01, "mean_squared_jerk": 2.0,
                "tip_path_length_m": 1.0, "explored_area_m2": area}

    rows = [row("ok", True, True, 5.0, 1e-4), row("infeasible", False, False, 10.0, 2e-4),
            row("ok", True, False, 30.0, 3e-4), row("error", None, None, None, None)]
    s = summarize(rows, ["heuristic"], task="circumnutate")["per_method"]["heuristic"]
    assert s["ok_and_attached_rate"] == 0.25
    assert s["collision_rate"] == 0.25  # the error run is not measured, so not a collision
    assert s["time_to_contact_quartiles_s"] == [7.5, 10.0, 20.0]
    assert s["median_explored_area_m2"] == pytest.approx(2e-4)
    assert CONTACT_WITHIN_S == 20.0 and s["contact_probability"] == 0.5
    curve = contact_curve(rows, 30.0, 5.0)
    assert curve["t_s"] == [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
    assert curve["fraction"] == [0.0, 0.25, 0.5, 0.5, 0.5, 0.5, 0.75]
    whole = summarize(rows, ["heuristic"])
    assert whole["contact_curve"]["heuristic"]["fraction"][-1] == 0.75
    assert "10 [7.5, 20]" in format_summary(whole)
