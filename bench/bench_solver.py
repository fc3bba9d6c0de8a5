"""Benchmark: IPOPT and FATROP side by side on the standard attach, in one run.

The standard case is bench_ocp's (``attach`` on ``builtin:iss-rack?seed=0``, every collision
iteration of the SCP loop). For each knot count (100, 200, 400, 800) and each solver
(``ProblemSettings.solver``: "ipopt", the sparse interior point with MUMPS, and "fatrop",
the same problem lifted stage by stage, planner.optimal.fatrop) the NLP is built once and the
plan re-solved, the two solvers interleaved round by round so drift in the machine's speed
affects both alike. Reported per knot count and solver (medians of the re-solves):

* ``loop_s``: the SCP loop (collision queries + NLP solves), as in bench_ocp;
* status, collision iterations, NLP iterations and the loop's merit.

Then, for FATROP at 200 knots:

* ``build_s``: the symbolic build the first time the problem is met (the lifted NLP's
  functions and the solver), measured with an empty cache; ``compile_s``: the C compilation
  of its library, apart; ``cached_build_s``: the same problem from the on-disk cache in the
  same process (the deserialised solver);
* ``receding_resolve_s``: after a 50-knot plan, the horizon moved on by one knot from a start
  perturbed by up to 2 mm (length) and 2 mrad (bends), re-solved warm once
  (planner.optimal.receding); median over 10 seeded perturbations, both solvers;
* ``same_answers``: for every knot count, both solvers on the same plan to tolerance 1e-7
  give the same status and collision iterations and the merit within 1e-6 relative
  (``merit_rel_diff`` per knot count says by how much; the timed runs stop at IPOPT's default
  1e-5, ``merit_rel_diff_default_tol``).

Targets (issue 14): FATROP's loop at most 0.1 s at 200 knots and at most 0.3 x IPOPT's;
slope at most 1.05; build at most 1 s, from the cache at most 0.1 s; re-solve at most 20 ms.
Writes bench/results/solver.json (the contract in docs/interfaces.md).

Run: ``python -m bench.bench_solver`` (``--quick``: 100 and 200 knots, 2 repeats).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.bench_ocp import SCENE, TASK, loglog_slope, make_request

SOLVERS = ("ipopt", "fatrop")
KNOTS = (100, 200, 400, 800)
REPEATS = {100: 5, 200: 5, 400: 3, 800: 2}
STANDARD_KNOTS = 200
RECEDING_KNOTS = 50
RECEDING_RUNS = 10
ANSWER_TOL = 1e-7
TARGETS = {"loop_s": 0.1, "ratio": 0.3, "slope": 1.05, "build_s": 1.0, "cached_build_s": 0.1,
           "receding_resolve_s": 0.020}
RESULTS = Path(__file__).resolve().parent / "results" / "solver.json"


def _request(knots: int, solver: str, scene: Any, robot: Any, tol: float | None = None) -> Any:
    from planner.optimal.params import IpoptSettings

    extra = {} if tol is None else {"ipopt": IpoptSettings(tol=tol, acceptable_tol=tol)}
    return make_request(knots, scene, robot, solver=solver, **extra)


class Capture:
    """The last SCP result (and its problem) and the last solve's multipliers of the plans run
    inside the block: what a receding re-solve starts from."""

    def __init__(self) -> None:
        self.problem: Any = None
        self.result: Any = None
        self.multipliers: dict | None = None

    @contextlib.contextmanager
    def active(self):
        import planner.optimal.method as method
        from planner.optimal.problem import OCProblem

        solve_scp, solve = method.solve_scp, OCProblem.solve

        def scp(problem, *a, **k):
            res = solve_scp(problem, *a, **k)
            self.problem, self.result = problem, res
            return res

        def nlp(problem, *a, **k):
            out = solve(problem, *a, **k)
            self.multipliers = out[3]
            return out

        method.solve_scp, OCProblem.solve = scp, nlp
        try:
            yield self
        finally:
            method.solve_scp, OCProblem.solve = solve_scp, solve


def run_plan(knots: int, solver: str, cache: Any, scene: Any, robot: Any, tol: float | None = None
             ) -> dict[str, Any]:
    from planner.methods import plan

    res = plan(_request(knots, solver, scene, robot, tol), cache=cache)
    scp = res.extra["scp"]
    iters = [h["ipopt_iterations"] for h in scp.get("history", []) if "ipopt_iterations" in h]
    return {"status": res.status, "solver": scp.get("solver"), "collision_iterations": scp["iterations"],
            "nlp_solves": scp["solves"], "nlp_iterations": int(sum(iters)), "merit": scp["merit"],
            "build_s": scp["time_build_s"], "loop_s": scp["time_query_s"] + scp["time_solve_s"],
            "solve_s": scp["time_solve_s"], "compile_s": res.extra.get("timing", {}).get("compile_s", 0.0)}


def bench_loops(counts: tuple[int, ...], repeats: dict[int, int], scene: Any, robot: Any) -> dict[int, dict]:
    """Cold plan of every knot count and solver, then interleaved re-solves."""
    from planner.optimal.cache import ProblemCache

    cache = ProblemCache(size=2 * len(counts))
    cold = {(n, s): run_plan(n, s, cache, scene, robot) for n in counts for s in SOLVERS}
    for (n, s), r in cold.items():
        print(f"  {n} knots {s}: build {r['build_s']:.2f} s (compile {r['compile_s']:.1f} s), "
              f"cold loop {r['loop_s']:.3f} s, {r['status']}", flush=True)
    reps: dict[tuple[int, str], list[dict]] = {k: [] for k in cold}
    for r in range(max(repeats[n] for n in counts)):
        for n in counts:
            if r >= repeats[n]:
                continue
            for s in (SOLVERS if r % 2 == 0 else SOLVERS[::-1]):
                reps[(n, s)].append(run_plan(n, s, cache, scene, robot))
        print(f"  round {r + 1}: " + ", ".join(f"{n} {s} {reps[(n, s)][-1]['loop_s']:.3f} s"
                                              for n in counts for s in SOLVERS if reps[(n, s)]), flush=True)
    out = {}
    for n in counts:
        row = {}
        for s in SOLVERS:
            timed = reps[(n, s)] or [cold[(n, s)]]
            c = cold[(n, s)]
            row[s] = {"loop_s": float(statistics.median(r["loop_s"] for r in timed)),
                      "status": c["status"], "solver_used": c["solver"],
                      "collision_iterations": c["collision_iterations"], "nlp_solves": c["nlp_solves"],
                      "nlp_iterations": c["nlp_iterations"], "merit": c["merit"], "repeats": len(timed),
                      "cold_build_s": c["build_s"], "compile_s": c["compile_s"]}
        a, b = row["ipopt"], row["fatrop"]
        row["merit_rel_diff_default_tol"] = abs(a["merit"] - b["merit"]) / max(abs(a["merit"]), 1e-300)
        row["ratio"] = b["loop_s"] / a["loop_s"]
        out[n] = row
    return out


def bench_answers(counts: tuple[int, ...], scene: Any, robot: Any) -> dict[int, dict]:
    """Both solvers on the same plans to tolerance ANSWER_TOL (the timed runs stop at 1e-5,
    where the two stop up to ~2e-6 apart): status, collision iterations, merit."""
    out = {}
    for n in counts:
        a, b = (run_plan(n, s, None, scene, robot, tol=ANSWER_TOL) for s in SOLVERS)
        rel = abs(a["merit"] - b["merit"]) / max(abs(a["merit"]), 1e-300)
        out[n] = {"tol": ANSWER_TOL, "ipopt": {k: a[k] for k in ("status", "collision_iterations", "merit")},
                  "fatrop": {k: b[k] for k in ("status", "collision_iterations", "merit", "solver")},
                  "merit_rel_diff": rel,
                  "same_answers": bool(a["status"] == b["status"] and b["solver"] == "fatrop"
                                       and a["collision_iterations"] == b["collision_iterations"] and rel <= 1e-6)}
        print(f"  answers at tol {ANSWER_TOL:g}, {n} knots: {a['status']}/{b['status']}, collision iterations "
              f"{a['collision_iterations']}/{b['collision_iterations']}, merit rel diff {rel:.1e}", flush=True)
    return out


def bench_build(robot: Any) -> dict[str, float]:
    """FATROP's first build of the standard problem (empty cache), and from the cache."""
    from planner.optimal.fatrop import StageProblem
    from planner.optimal.method import moving_mask
    from planner.optimal.params import ProblemSettings, TaskSettings
    from planner.optimal.problem import OCProblem
    from tendril_model import TendrilModel

    model = TendrilModel(robot)
    settings = ProblemSettings(knots=STANDARD_KNOTS, solver="ipopt")
    saved = os.environ.get("TENDRIL_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TENDRIL_CACHE"] = tmp
        try:
            ocp = OCProblem(model, settings, moving_mask(TaskSettings()))
            t = time.perf_counter()
            first = StageProblem(ocp)
            first_wall = time.perf_counter() - t
            t = time.perf_counter()
            again = StageProblem(ocp)
            cached = time.perf_counter() - t
        finally:
            if saved is None:
                os.environ.pop("TENDRIL_CACHE", None)
            else:
                os.environ["TENDRIL_CACHE"] = saved
    return {"build_s": first.build_s, "compile_s": first.compile_report.compile_s,
            "first_build_wall_s": first_wall, "cached_build_s": cached, "cached_status": again.compile_report.status}


def bench_receding(scene: Any, robot: Any) -> dict[str, Any]:
    """Median warm re-solve of the 50-knot horizon moved on by one knot, per solver."""
    from planner.optimal.cache import ProblemCache
    from planner.optimal.params import SolverSettings
    from planner.optimal.receding import receding_resolve

    out: dict[str, Any] = {}
    trust = SolverSettings().initial_trust_box_size
    for s in SOLVERS:
        cap = Capture()
        with cap.active():
            run_plan(RECEDING_KNOTS, s, ProblemCache(size=1), scene, robot)
        problem, res = cap.problem, cap.result
        X = problem.lay.split(res.z)[0]
        rng = np.random.default_rng(0)
        times, iters, ok = [], [], 0
        for _ in range(RECEDING_RUNS):
            # per section: length s off by up to 2 mm (m), bends by up to 2 mrad (rad)
            q_start = X[:, 1] + rng.uniform(-2e-3, 2e-3, 9) * problem.moving
            t = time.perf_counter()
            _, _, stats = receding_resolve(problem, res.params, res.z, q_start, trust, cap.multipliers)
            times.append(time.perf_counter() - t)
            iters.append(int(stats.get("iter_count", -1)))
            ok += bool(stats.get("success"))
        out[s] = {"resolve_s": float(statistics.median(times)), "iterations_median": float(np.median(iters)),
                  "solved": ok, "runs": RECEDING_RUNS}
    return out


def main(counts: tuple[int, ...] = KNOTS, repeats: dict[int, int] | None = None, write: bool = True) -> dict:
    from scenes.loaders import load_scene
    from tendril_model import load_default_robot

    scene, robot = load_scene(SCENE), load_default_robot()
    print(f"bench_solver: {TASK} on {SCENE}, knots {list(counts)}, ipopt vs fatrop", flush=True)
    loops = bench_loops(counts, repeats or REPEATS, scene, robot)
    answers = bench_answers(counts, scene, robot)
    for n in counts:
        loops[n]["answers"] = answers[n]
        loops[n]["merit_rel_diff"] = answers[n]["merit_rel_diff"]
        loops[n]["same_answers"] = answers[n]["same_answers"]
    build = bench_build(robot)
    receding = bench_receding(scene, robot)
    ks = list(counts)
    result = {
        "benchmark": "IPOPT vs FATROP: attach on builtin:iss-rack?seed=0, SCP loop incl. all collision iterations",
        "solver": "fatrop", "knots": ks,
        "ipopt_loop_s": [loops[n]["ipopt"]["loop_s"] for n in ks],
        "new_loop_s": [loops[n]["fatrop"]["loop_s"] for n in ks],
        "ratio": [loops[n]["ratio"] for n in ks],
        "slope_ipopt": loglog_slope(ks, [loops[n]["ipopt"]["loop_s"] for n in ks]) if len(ks) > 1 else float("nan"),
        "slope_new": loglog_slope(ks, [loops[n]["fatrop"]["loop_s"] for n in ks]) if len(ks) > 1 else float("nan"),
        "build_s": build["build_s"], "compile_s": build["compile_s"], "cached_build_s": build["cached_build_s"],
        "first_build_wall_s": build["first_build_wall_s"],
        "receding_resolve_s": receding["fatrop"]["resolve_s"],
        "receding_resolve_ipopt_s": receding["ipopt"]["resolve_s"],
        "receding": receding,
        "same_answers": all(loops[n]["same_answers"] for n in ks),
        "per_knots": {str(n): loops[n] for n in ks},
        "targets": TARGETS,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_average": os.getloadavg()},
    }
    print_tables(result)
    if write:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {RESULTS}")
    return result


def print_tables(r: dict) -> None:
    print(f"{'knots':>6} {'ipopt loop':>11} {'fatrop loop':>12} {'ratio':>6} {'iters i/f':>10} "
          f"{'merit rel diff':>15} {'same':>5}")
    for n in r["knots"]:
        row = r["per_knots"][str(n)]
        a, b = row["ipopt"], row["fatrop"]
        print(f"{n:>6} {a['loop_s']:>10.3f}s {b['loop_s']:>11.3f}s {row['ratio']:>6.2f} "
              f"{a['nlp_iterations']:>4}/{b['nlp_iterations']:<5} {row['merit_rel_diff']:>15.2e} "
              f"{str(row['same_answers']):>5}")
    t = r["targets"]
    print(f"slope: ipopt {r['slope_ipopt']:.2f}, fatrop {r['slope_new']:.2f} (target <= {t['slope']})")
    print(f"fatrop build (200 knots, empty cache): symbolic {r['build_s']:.2f} s (target <= {t['build_s']}), "
          f"C compile {r['compile_s']:.1f} s, from the cache {r['cached_build_s']:.3f} s "
          f"(target <= {t['cached_build_s']})")
    print(f"receding re-solve ({RECEDING_KNOTS} knots, median of {RECEDING_RUNS}): fatrop "
          f"{r['receding_resolve_s'] * 1e3:.1f} ms, ipopt {r['receding_resolve_ipopt_s'] * 1e3:.1f} ms "
          f"(target <= {t['receding_resolve_s'] * 1e3:.0f} ms)")
    print(f"same answers: {r['same_answers']}")


def _cli() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100 and 200 knots, 2 repeats")
    args = ap.parse_args()
    if args.quick:
        main((100, 200), {100: 2, 200: 2})
    else:
        main()


if __name__ == "__main__":
    _cli()
