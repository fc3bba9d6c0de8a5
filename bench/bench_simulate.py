"""The hardware-in-the-loop simulation's speed: simulated seconds per wall second of the firmware
core against the plant at 1 kHz (one sim_run call, the whole schedule), and the controller's
time per control tick on the host (us, wall clock around fw_controller_tick: worst case, 99.9th
percentile and mean over every tick of every run).

    python -m bench.bench_simulate [PLAN_DIR]     (default: plans the demo's attach in a temp folder)

Writes bench/results/simulate.json. Medians over 5 runs after a warm-up.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from planner.cli.main import main as tendril
from planner.simulate import binding, build, setup

RESULTS = Path(__file__).resolve().parent / "results" / "simulate.json"
RUNS = 5


def measure(folder: Path) -> dict:
    inp = setup.load_inputs(folder)
    lib = build.build_host_library(inp.header)
    duration = float(inp.sched.t_s[-1] - inp.sched.t_s[0])
    walls, ticks_max, ticks_p999, ticks_mean, simulated = [], [], [], [], []
    for i in range(RUNS + 1):
        cfg, _, _ = setup.config(inp, None, 0)
        t0 = time.perf_counter()
        out = binding.run(lib, cfg, len(inp.sched.t_s), duration)
        wall = time.perf_counter() - t0
        if i == 0:
            continue                                   # warm-up
        walls.append(wall)
        simulated.append(out.result.end_t_s)
        ticks_max.append(out.result.tick_us_max)
        ticks_p999.append(out.result.tick_us_p999)
        ticks_mean.append(out.result.tick_us_mean)
    wall = statistics.median(walls)
    return {"plan": str(folder), "rows": len(inp.sched.t_s), "simulated_s": simulated[0], "wall_s_median": wall,
            "simulated_s_per_wall_s": simulated[0] / wall, "control_tick_us_max": max(ticks_max),
            "control_tick_us_p999_max": max(ticks_p999), "control_tick_us_mean": statistics.median(ticks_mean),
            "runs": RUNS, "note": "wall clock of a shared machine: the worst tick includes preemption by other "
            "processes; p99.9 is the controller's own cost"}


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(argv[0]) if argv else Path(tmp) / "demo"
        if not argv and tendril(["plan", "--scene", "builtin:iss-rack", "--task", "attach", "--plots", "none",
                                 "--out", str(folder)]) != 0:
            raise RuntimeError("the demo plan failed")
        res = measure(folder)
    print(f"simulate: {res['simulated_s']:.1f} simulated s in {res['wall_s_median']:.3f} s wall (median of {RUNS}): "
          f"{res['simulated_s_per_wall_s']:.0f} simulated s per wall s")
    print(f"simulate: control tick on the host: worst {res['control_tick_us_max']:.1f} us, p99.9 "
          f"{res['control_tick_us_p999_max']:.0f} us, mean {res['control_tick_us_mean']:.2f} us (1000 us budget)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main()
