"""Benchmark: planning with a statics robot (docs/statics.md §7), on the demo plan.

Plans the demo (``--scene builtin:iss-rack --task attach``, optimal) with the default
(kinematic) robot and with tests/data/statics_robot.toml, ``RUNS`` times each, alternating,
and prints the median wall time of ``tendril plan`` (a child process, so start-up is
included) and of plan.json's ``timing.plan_s`` and ``timing.acceptance_s``. Then, on the
statics plan, the pieces of the shape map (planner/core/shape_map.py), median of
``REPEATS``: building the StaticsModel (once per plan), the inverse at every knot, the
equilibrium of every schedule row (cold, from the kinematic solution) and of the 4x fine
configurations (warm-started from the rows, and cold for comparison), and the whole
acceptance check. Also the tensions along the plan (N). Units: s and ms.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.timing import median_ms

ROOT = Path(__file__).resolve().parents[1]
ROBOT = ROOT / "tests" / "data" / "statics_robot.toml"
DEMO = ["plan", "--scene", "builtin:iss-rack", "--task", "attach", "--no-report", "--quiet"]
RUNS = 3
REPEATS = 7


def plan_once(out: Path, statics: bool) -> tuple[float, dict]:
    args = [sys.executable, "-m", "planner.cli.main", *DEMO, "--out", str(out)]
    if statics:
        args += ["--robot", str(ROBOT)]
    t0 = time.perf_counter()
    subprocess.run(args, check=True, cwd=ROOT, capture_output=True)
    wall = time.perf_counter() - t0
    return wall, json.loads((out / "plan.json").read_text())


def plan_times(tmp: Path) -> dict:
    runs: dict[str, list] = {"kinematic": [], "statics": []}
    for i in range(RUNS):
        for name in runs:
            runs[name].append(plan_once(tmp / f"{name}{i}", name == "statics"))
    print(f"tendril plan {' '.join(DEMO[1:5])}: median of {RUNS} (s)")
    print(f"  {'robot':<10} {'wall':>7} {'plan_s':>7} {'acceptance_s':>13}")
    for name, rs in runs.items():
        wall = statistics.median(r[0] for r in rs)
        plan_s = statistics.median(r[1]["timing"]["plan_s"] for r in rs)
        acc = statistics.median(r[1]["timing"]["acceptance_s"] for r in rs)
        print(f"  {name:<10} {wall:7.2f} {plan_s:7.2f} {acc:13.3f}")
    return runs["statics"][0][1]


def pieces(plan: dict, folder: Path) -> None:
    from planner.core.acceptance import accept_schedule, fine_configurations
    from planner.core.evaluation import AllowedContacts
    from planner.core.plan_types import Context, PlanRequest
    from planner.core.schedule import read_schedule_csv
    from planner.core.shape_map import lengths_for_shapes, shapes_for_lengths
    from scenes.loaders import load_scene
    from tendril_model import load_robot
    from tendril_model.statics import StaticsModel

    ctx = Context(PlanRequest(scene=load_scene("builtin:iss-rack"), robot=load_robot(str(ROBOT)), task="attach",
                              method="optimal"))
    sq = np.array(plan["section_q"])
    sq[:, :, 0] *= 1e-3
    Q = sq.reshape(len(sq), 9)
    sched = read_schedule_csv(folder / "schedule.csv")
    L = ctx.act.lengths_from_counts(sched.counts)
    rows = shapes_for_lengths(ctx, L)
    tf, fine = fine_configurations(ctx, sched.t_s, L, rows=rows)
    Lf = np.column_stack([np.interp(tf, sched.t_s, L[:, i]) for i in range(9)])
    x0 = np.column_stack([np.interp(tf, sched.t_s, rows.x[:, i]) for i in range(8)])
    assert np.abs(fine.Q - shapes_for_lengths(ctx, Lf, x0).Q).max() < 1e-12
    ac = plan["allowed_contacts"]
    allowed = AllowedContacts([tuple(p) for p in ac["pairs"]], ac["start_knot"])
    K, F = len(Q), len(tf)
    items = [
        ("StaticsModel(model) (once per plan)", 1, lambda: StaticsModel(ctx.model)),
        (f"inverse lengths_for_shapes, {K} knots", K, lambda: lengths_for_shapes(ctx, Q)),
        (f"equilibrium, {K} rows, cold", K, lambda: shapes_for_lengths(ctx, L)),
        (f"equilibrium, {F} fine configurations, warm from the rows", F,
         lambda: shapes_for_lengths(ctx, Lf, x0)),
        (f"equilibrium, {F} fine configurations, cold", F, lambda: shapes_for_lengths(ctx, Lf)),
        ("accept_schedule (statics robot)", 1, lambda: accept_schedule(ctx, sched, allowed)),
    ]
    print("statics pieces on the demo plan: median of", REPEATS, "(ms; per solve in us)")
    for label, n, fn in items:
        ms = median_ms(fn, REPEATS)
        per = f"{ms / n * 1e3:8.1f} us each" if n > 1 else ""
        print(f"  {label:<58} {ms:9.2f}  {per}")
    T = np.array(plan["tension_n"])
    print("tensions along the plan (N, tendon order base 0-2, middle 3-5, tip 6-8): min / median / max")
    for i in range(9):
        print(f"  tendon {i}: {T[:, i].min():6.3f} / {np.median(T[:, i]):6.3f} / {T[:, i].max():6.3f}")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        plan = plan_times(Path(tmp))
        pieces(plan, Path(tmp) / "statics0")


if __name__ == "__main__":
    main()
