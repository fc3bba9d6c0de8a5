"""Benchmark: the optimal planner on the standard attach case, and its scaling in the knot count.

Standard case (the optimal-planner issue): ``attach`` on ``builtin:iss-rack?seed=0`` with
200 knots, every collision iteration of the SCP loop included. The NLP is built once per
knot count and re-solved: the first ``plan()`` of a knot count builds it (its
``extra["scp"]["time_build_s"]`` is the one-off build time); the later repeats reuse that
built problem, so they time exactly what a re-plan costs (IK, set-up, the whole SCP loop).

The planner keeps built problems in a ``planner.optimal.cache.ProblemCache`` (the problem is stateless
between solves: everything that changes is a parameter or a bound; ocp.md section 4, step
9), so repeated ``plan()`` calls re-solve. Each re-solve is checked against the cold plan of
the same knot count (status, iterations, solves, merit).

Reported per knot count (medians over the repeats):

* ``loop_s``: the SCP loop, ``time_query_s + time_solve_s`` (collision queries + NLP solves);
* ``solve_time_s``: the planner's own ``metrics["solve_time_s"]`` (IK, set-up, loop; the
  cold plan's also includes the build);
* ``plan_wall_s``: the whole ``plan()`` call (also scene/collision-world set-up and the
  evaluation of the result: clearance, 4x fine check, schedule);
* ``build_s``: the one-off OCP build (cold plan);
* collision iterations / NLP solves / IPOPT iterations and the share of the loop spent in
  collision queries vs the solver.

Scaling: 100, 200, 400, 800 knots; the log-log slope of the median loop time against the
knot count (numpy.polyfit on log N, log t). Targets: median loop < 1 s at 200 knots (stretch
0.3 s), slope <= 1.15. Prints a table and writes bench/results/ocp.json.

Run: ``python -m bench.bench_ocp`` (``--quick`` for 100/200 knots with 2 repeats).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

SCENE = "builtin:iss-rack?seed=0"
TASK = "attach"
STANDARD_KNOTS = 200
KNOTS = (100, 200, 400, 800)
REPEATS = {100: 5, 200: 7, 400: 3, 800: 2}  # re-solves after the cold (building) plan
# per knot count, no further re-solve is started once the next one would end past this many
# seconds (cold plan included); at least one re-solve always runs
REPEAT_BUDGET_S = 200.0
TARGET_S = 1.0
STRETCH_S = 0.3
TARGET_SLOPE = 1.15
RESULTS = Path(__file__).resolve().parent / "results" / "ocp.json"
# the PlanResult of the standard case from the last main() (bench_ompl reuses it in run_all)
LAST_STANDARD_RESULT: Any = None


# ----------------------------------------------------------------------------- build cache
CACHE: Any = None  # the ProblemCache of the enclosing build_once block (None: build per plan)


@contextlib.contextmanager
def build_once(size: int = 1):
    """Within the block, ``run_plan`` builds each distinct OCP once and re-solves it afterwards
    through one ProblemCache holding ``size`` problems, new on entry so the first plan of each
    knot count includes the build. Yields the cache."""
    global CACHE
    from planner.optimal.cache import ProblemCache

    saved, CACHE = CACHE, ProblemCache(size=size)
    try:
        yield CACHE
    finally:
        CACHE = saved


# ----------------------------------------------------------------------------- one plan
def make_request(knots: int, scene=None, robot=None, **problem):
    """The standard attach request with ``knots`` knots; ``problem``: further ProblemSettings
    fields (e.g. ``solver``, ``ipopt``)."""
    from planner.core.plan_types import PlanRequest
    from planner.optimal.params import OptimalOptions, ProblemSettings
    from scenes.loaders import load_scene
    from tendril_model import load_default_robot

    return PlanRequest(scene=scene if scene is not None else load_scene(SCENE),
                       robot=robot if robot is not None else load_default_robot(), task=TASK, method="optimal",
                       optimal=OptimalOptions(problem=ProblemSettings(knots=knots, **problem)))


def run_plan(knots: int, scene=None, robot=None) -> tuple[dict, Any]:
    """One attach plan; returns (timing/outcome record, PlanResult)."""
    from planner.methods import plan

    req = make_request(knots, scene, robot)
    t0 = time.perf_counter()
    res = plan(req, cache=CACHE)
    wall = time.perf_counter() - t0
    scp = res.extra.get("scp", {})
    hist = scp.get("history", [])
    ipopt_iters = [h.get("ipopt_iterations", -1) for h in hist if "ipopt_iterations" in h]
    rec = {
        "status": res.status,
        "message": res.message,
        "scp_status": scp.get("status"),
        "collision_iterations": scp.get("iterations"),
        "nlp_solves": scp.get("solves"),
        "ipopt_iterations": int(sum(i for i in ipopt_iters if i >= 0)),
        "merit": scp.get("merit"),
        "time_build_s": scp.get("time_build_s", float("nan")),
        "time_query_s": scp.get("time_query_s", float("nan")),
        "time_solve_s": scp.get("time_solve_s", float("nan")),
        "loop_s": scp.get("time_query_s", float("nan")) + scp.get("time_solve_s", float("nan")),
        "solve_time_s": res.metrics["solve_time_s"],
        "plan_wall_s": wall,
        "min_clearance_m": res.metrics["min_clearance_m"],
        "mean_squared_jerk": res.metrics["mean_squared_jerk"],
        "attached": res.metrics["attached"],
    }
    return rec, res


def _median(records: list[dict], key: str) -> float:
    vals = [r[key] for r in records if r.get(key) is not None and np.isfinite(r[key])]
    return float(statistics.median(vals)) if vals else float("nan")


def summarize(knots: int, cold: dict, reps: list[dict], cache) -> dict:
    """The figures of one knot count from its cold (building) plan and its re-solves."""
    build_s = cold["time_build_s"]
    mode = "build-once, re-solve" if cache is not None else "full plan each repeat"
    timed = reps if reps else [cold]
    same = all(r["status"] == cold["status"] and r["collision_iterations"] == cold["collision_iterations"]
               and r["nlp_solves"] == cold["nlp_solves"]
               and np.isclose(r["merit"], cold["merit"], rtol=1e-6, atol=1e-12) for r in reps)
    q = _median(timed, "time_query_s")
    s = _median(timed, "time_solve_s")
    summary = {
        "knots": knots,
        "mode": mode,
        "repeats": len(timed),
        "status": cold["status"],
        "scp_status": cold["scp_status"],
        "resolves_match_cold_plan": bool(same),
        "build_s": build_s,
        "cold_loop_s": cold["loop_s"],
        "cold_solve_time_s": cold["solve_time_s"],
        "cold_plan_wall_s": cold["plan_wall_s"],
        "loop_s_median": _median(timed, "loop_s"),
        "loop_s_min": float(min(r["loop_s"] for r in timed)),
        "query_s_median": q,
        "nlp_s_median": s,
        "solve_time_s_median": _median(timed, "solve_time_s"),
        "plan_wall_s_median": _median(timed, "plan_wall_s"),
        "collision_iterations": cold["collision_iterations"],
        "nlp_solves": cold["nlp_solves"],
        "ipopt_iterations": cold["ipopt_iterations"],
        "query_share": q / (q + s) if q + s > 0 else float("nan"),
        "nlp_share": s / (q + s) if q + s > 0 else float("nan"),
        "min_clearance_m": cold["min_clearance_m"],
        "mean_squared_jerk": cold["mean_squared_jerk"],
        "attached": cold["attached"],
        "runs": {"cold": cold, "repeats": reps},
    }
    if mode.startswith("full"):  # every repeat rebuilt: its solve_time_s includes the build
        summary["solve_time_s_median_excl_build"] = float(statistics.median(
            r["solve_time_s"] - r["time_build_s"] for r in timed))
    return summary


def bench_all(counts: list[int], repeats: dict[int, int], cache, scene, robot) -> tuple[dict[int, dict], dict]:
    """Cold plan (builds the NLP) of every knot count, then the re-solves in interleaved rounds
    (each round runs every count once, in rotated order), so drift in the machine's speed
    during the run affects every count alike and not the slope. Returns (summaries, the last
    PlanResult per count)."""
    colds: dict[int, dict] = {}
    results: dict[int, Any] = {}
    for n in counts:
        colds[n], results[n] = run_plan(n, scene, robot)
        print(f"  {n} knots: build {colds[n]['time_build_s']:.2f} s, cold loop {colds[n]['loop_s']:.3f} s "
              f"({colds[n]['status']})", flush=True)
    reps: dict[int, list[dict]] = {n: [] for n in counts}
    t0 = time.perf_counter()
    for r in range(max(repeats.get(n, 3) for n in counts)):
        order = counts[r % len(counts):] + counts[:r % len(counts)]
        for n in order:
            if len(reps[n]) >= repeats.get(n, 3):
                continue
            last = reps[n][-1]["plan_wall_s"] if reps[n] else colds[n]["plan_wall_s"]
            if reps[n] and time.perf_counter() - t0 + last > REPEAT_BUDGET_S:
                continue
            reps[n].append(run_plan(n, scene, robot)[0])
        print(f"  round {r + 1}: " + ", ".join(f"{n}: {reps[n][-1]['loop_s']:.3f} s" for n in counts if reps[n]),
              flush=True)
    return {n: summarize(n, colds[n], reps[n], cache) for n in counts}, results


def loglog_slope(knots: list[int], times: list[float]) -> float:
    if len(knots) < 2:
        return float("nan")
    return float(np.polyfit(np.log(np.asarray(knots, float)), np.log(np.asarray(times, float)), 1)[0])


# ----------------------------------------------------------------------------- main
def main(knots: tuple[int, ...] = KNOTS, repeats: dict[int, int] | None = None, write: bool = True) -> dict:
    """Run the benchmark, print the tables, write bench/results/ocp.json and return the figures."""
    global LAST_STANDARD_RESULT
    from scenes.loaders import load_scene
    from tendril_model import load_default_robot

    repeats = {**REPEATS, **(repeats or {})}
    scene = load_scene(SCENE)
    robot = load_default_robot()
    t_all = time.perf_counter()
    counts = sorted(set(knots) | {STANDARD_KNOTS})
    with build_once(size=len(counts)) as cache:
        rows, results = bench_all(counts, repeats, cache, scene, robot)
        std_result = results[STANDARD_KNOTS]
    std = rows[STANDARD_KNOTS]
    LAST_STANDARD_RESULT = std_result
    scale_knots = [n for n in sorted(rows) if n in knots]
    slope_loop = loglog_slope(scale_knots, [rows[n]["loop_s_median"] for n in scale_knots])
    slope_solve = loglog_slope(scale_knots, [rows[n]["solve_time_s_median"] for n in scale_knots])
    slope_build = loglog_slope(scale_knots, [rows[n]["build_s"] for n in scale_knots])
    attach = std_result.extra.get("attach", {}) if std_result is not None else {}
    result: dict[str, Any] = {
        "benchmark": "optimal planner: attach on builtin:iss-rack?seed=0, SCP loop incl. all collision iterations",
        "scene": SCENE,
        "task": TASK,
        "standard_knots": STANDARD_KNOTS,
        "mode": std["mode"],
        "standard": {k: v for k, v in std.items() if k != "runs"},
        "target_s": TARGET_S,
        "stretch_s": STRETCH_S,
        "meets_target": bool(std["loop_s_median"] < TARGET_S),
        "meets_stretch": bool(std["loop_s_median"] < STRETCH_S),
        "meets_target_solve_time_s": bool(std["solve_time_s_median"] < TARGET_S),
        "scaling": [{k: v for k, v in rows[n].items() if k != "runs"} for n in scale_knots],
        "loglog_slope_loop": slope_loop,
        "loglog_slope_solve_time": slope_solve,
        "loglog_slope_build": slope_build,
        "target_slope": TARGET_SLOPE,
        "meets_slope_target": bool(slope_loop <= TARGET_SLOPE),
        "q_goal": attach.get("q_goal"),
        "feature": attach.get("feature"),
        "approach_time_s": attach.get("approach_time_s"),
        "runs": {str(n): rows[n]["runs"] for n in sorted(rows)},
        "bench_wall_s": time.perf_counter() - t_all,
        "machine": {"python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
                    "cpus": os.cpu_count(), "platform": platform.platform(),
                    "load_average_1_5_15_min_at_end": list(os.getloadavg())},
    }
    print_tables(result)
    if write:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(result, indent=2, default=float) + "\n")
    return result


def print_tables(r: dict) -> None:
    s = r["standard"]
    print(f"\noptimal planner, attach on {r['scene']}, {r['standard_knots']} knots ({r['mode']}, "
          f"median of {s['repeats']})")
    rows = [
        ("SCP loop: query + NLP solve (s)", s["loop_s_median"]),
        ("  collision queries (s)", s["query_s_median"]),
        ("  NLP solves (s)", s["nlp_s_median"]),
        ("metrics.solve_time_s (s)", s["solve_time_s_median"]),
        ("whole plan() call (s)", s["plan_wall_s_median"]),
        ("one-off OCP build (s)", s["build_s"]),
        ("cold plan: solve_time_s incl. build (s)", s["cold_solve_time_s"]),
        ("collision iterations", s["collision_iterations"]),
        ("NLP solves", s["nlp_solves"]),
        ("IPOPT iterations (total)", s["ipopt_iterations"]),
        ("share of loop in collision queries", s["query_share"]),
        ("share of loop in the NLP solver", s["nlp_share"]),
        ("status / SCP status", f"{s['status']} / {s['scp_status']}"),
        ("min clearance (m)", s["min_clearance_m"]),
        ("re-solves match the cold plan", s["resolves_match_cold_plan"]),
    ]
    for name, v in rows:
        print(f"{name:<42} {v:.4g}" if isinstance(v, float) else f"{name:<42} {v}")
    print(f"target median loop < {r['target_s']} s: {'met' if r['meets_target'] else 'NOT met'}; "
          f"stretch < {r['stretch_s']} s: {'met' if r['meets_stretch'] else 'NOT met'}")
    print(f"\n{'knots':>6}{'repeats':>8}{'build s':>9}{'loop s':>9}{'query s':>9}{'NLP s':>9}{'solve_time s':>13}"
          f"{'plan s':>8}{'coll it':>8}{'solves':>7}{'IPOPT it':>9}{'query %':>8}  status")
    for x in r["scaling"]:
        print(f"{x['knots']:>6}{x['repeats']:>8}{x['build_s']:>9.2f}{x['loop_s_median']:>9.3f}"
              f"{x['query_s_median']:>9.3f}{x['nlp_s_median']:>9.3f}{x['solve_time_s_median']:>13.3f}"
              f"{x['plan_wall_s_median']:>8.2f}{x['collision_iterations']:>8}{x['nlp_solves']:>7}"
              f"{x['ipopt_iterations']:>9}{100 * x['query_share']:>7.1f}%  {x['status']}")
    print(f"log-log slope of the loop time vs knots: {r['loglog_slope_loop']:.3f} (target <= {r['target_slope']}: "
          f"{'met' if r['meets_slope_target'] else 'NOT met'}); solve_time_s {r['loglog_slope_solve_time']:.3f}; "
          f"build {r['loglog_slope_build']:.3f}")


def _cli() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="100 and 200 knots, 2 repeats (smoke test)")
    ap.add_argument("--knots", default=None, help="comma-separated knot counts (default 100,200,400,800)")
    ap.add_argument("--no-write", action="store_true", help="do not write bench/results/ocp.json")
    a = ap.parse_args()
    if a.quick:
        main((100, 200), {100: 2, 200: 2}, write=not a.no_write)
    else:
        knots = tuple(int(k) for k in a.knots.split(",")) if a.knots else KNOTS
        main(knots, write=not a.no_write)


if __name__ == "__main__":
    _cli()
