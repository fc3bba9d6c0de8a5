"""Peer baseline: OMPL RRTConnect + shortcut smoothing on the same attach task, side by side with ours.

Task: the standard case of bench_ocp (``attach`` on ``builtin:iss-rack?seed=0``), in
configuration space. Free components: middle and tip (s, b_x, b_y), 6 values; the base stays
at ``TendrilModel.q_reference()`` (0.616, 0, 0). Start: ``q_reference()``; goal: the optimal
planner's IK goal ``extra["attach"]["q_goal"]`` of the same run.

* State space: ``RealVectorStateSpace(6)`` in scaled units (q / (50 mm, 0.5 rad, 0.5 rad), the
  OCP's trust-region scale), so that OMPL's distance and its motion-check resolution weigh a
  length change and a bend change by how far they move the robot.
* Validity: within the limits (s in its section's range: the space bounds; |b| <= bend max
  per section: checked) and collision-free: ``CollisionWorld.in_collision`` of the capsule chain
  from ``RobotInWorld.capsules`` with a margin of ``MARGIN_M`` = 2 mm against every object,
  the attach feature included (the planner's own d_safe for the target feature; its IK goal
  keeps the tip capsules ~2.7 mm from the bar, so the goal is valid without excluding any
  pair; the other objects get the same 2 mm, less than the optimal planner's 8 mm).
* Motions are checked by OMPL's discrete motion validator every ``SEGMENT_UNITS`` scaled units
  (at most ~2 mm of backbone motion between checks).
* RRTConnect, then ``PathSimplifier.simplify`` (shortcutting, vertex reduction, B-spline
  smoothing; each change re-validated), all within one time budget equal to our median solve
  time (the SCP loop of bench_ocp, measured in the same run); the simplifier gets what the
  planner leaves. Seeded with ``ompl.util.RNG.setSeed`` over ``SEEDS`` seeds.
* Time parameterisation: the path, linear in q between its waypoints, is densified to
  ``SEGMENT_UNITS`` and each step takes the time its slowest motor needs at its rate limit
  (tendon lengths from ``TendrilModel.tendon_lengths``, per-motor limit ``Actuation.rate_limit``
  / counts per metre): the fastest motion the motors allow along that path, as the hardware
  would move (linear in counts between rows).
* Metrics with the same functions as ours: ``planner.core.metrics.mean_squared_jerk`` of the tip and
  ``planner.core.evaluation.clearance`` (min over the densified path, no allowed contacts). Ours
  are computed on our approach (up to the engage knot), also without allowed contacts.

Success (OMPL): an exact solution within the budget whose time-parameterised path is within
the limits and collision-free (clearance > 0) at the dense check. Ours is deterministic (one
plan; bench_ocp checks that re-solves give the same result), so its success rate over the
seeds is its single outcome. Prints a table and writes bench/results/ompl.json.

Run: ``python -m bench.bench_ompl`` (it runs a short bench_ocp at 200 knots for the budget,
unless run_all passes the one it just measured).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from planner.optimal.params import Q_SCALE

SEEDS = 20
MARGIN_M = 0.002
FREE = np.arange(3, 9)  # middle and tip (s, bx, by)
SEGMENT_UNITS = 0.005   # scaled q units between motion checks / dense samples
MIN_BUDGET_S = 0.05
REST_HOLD_S = 0.3  # 3 jerk samples of rest before and after (planner.core.metrics.JERK_DT = 0.1 s)
RESULTS = Path(__file__).resolve().parent / "results" / "ompl.json"


def rest_to_rest_jerk(t: np.ndarray, tip: np.ndarray) -> float:
    """mean_squared_jerk with the robot held at rest for REST_HOLD_S before and after the motion.

    mean_squared_jerk only sees the interior of [t0, t_end]: a path that starts at full speed
    hides its start and stop. Both planners' motions start and end at rest, so this counts them.
    """
    from planner.core.metrics import mean_squared_jerk

    tt = np.concatenate([[t[0] - REST_HOLD_S], t, [t[-1] + REST_HOLD_S]])
    pp = np.vstack([tip[:1], tip, tip[-1:]])
    return mean_squared_jerk(tt, pp)


def _import_ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


class AttachProblem:
    """The attach task in configuration space: validity, time parameterisation, metrics."""

    def __init__(self, ctx, q_goal: np.ndarray, margin: float = MARGIN_M) -> None:
        from tendril_model import Actuation

        self.ctx = ctx
        self.model = ctx.model
        self.rw = ctx.rw
        self.world = ctx.world
        self.margin = margin
        self.q_start = self.model.q_reference()
        self.q_goal = np.asarray(q_goal, float)
        self.bend_max = np.array([s.bend_max_rad for s in self.model.robot.sections])
        act = Actuation(self.model)
        # per tendon (tendon order) pay-out speed limit, m/s
        self.v_max = (act.rate_limit / np.abs(act.counts_per_m))[act.motor_of_tendon]
        self.checks = 0

    # q <-> scaled free coordinates
    def to_x(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q, float)[FREE] / Q_SCALE[FREE]

    def to_q(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        Q = np.tile(self.q_start, (len(X), 1))
        Q[:, FREE] = X * Q_SCALE[FREE]
        return Q

    def within_limits(self, Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(Q)
        ok = np.all((Q >= self.model.q_lower - 1e-12) & (Q <= self.model.q_upper + 1e-12), axis=1)
        for j in range(3):
            ok &= np.hypot(Q[:, 3 * j + 1], Q[:, 3 * j + 2]) <= self.bend_max[j] + 1e-12
        return ok

    def valid(self, q: np.ndarray) -> bool:
        self.checks += 1
        if not self.within_limits(q)[0]:
            return False
        A, B, r = self.rw.capsules(q[None])
        return not bool(self.world.in_collision(A, B, r, self.margin)[0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.model.q_lower[FREE] / Q_SCALE[FREE], self.model.q_upper[FREE] / Q_SCALE[FREE]

    def densify(self, X: np.ndarray) -> np.ndarray:
        """Waypoints (n, 6) scaled -> dense states, linear between waypoints, <= SEGMENT_UNITS apart."""
        out = [X[:1]]
        for a, b in zip(X[:-1], X[1:], strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / SEGMENT_UNITS)))
            w = np.arange(1, n + 1)[:, None] / n
            out.append(a + w * (b - a))
        return np.vstack(out)

    def time_parameterise(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(t, lengths): each step at the rate of its slowest motor (tendon rate limits)."""
        L = self.model.evaluate_fast(self.model.tendon_lengths, Q)[0]
        step = np.max(np.abs(np.diff(L, axis=0)) / self.v_max, axis=1) if len(Q) > 1 else np.zeros(0)
        return np.concatenate([[0.0], np.cumsum(step)]), L

    def evaluate(self, t: np.ndarray, Q: np.ndarray) -> dict:
        """Tip jerk, clearance (no allowed contacts), limits and path length: same functions as ours."""
        from planner.core.evaluation import clearance, within_limits
        from planner.core.metrics import mean_squared_jerk, tip_path_length

        tip = self.rw.tip(Q)
        clear = clearance(self.rw, self.world, Q)
        return {
            "duration_s": float(t[-1] - t[0]),
            "mean_squared_jerk": mean_squared_jerk(t, tip),
            "mean_squared_jerk_rest_to_rest": rest_to_rest_jerk(t, tip) if len(t) > 1 else 0.0,
            "min_clearance_m": float(clear.distance.min()),
            "closest_object": clear.object_id[clear.worst()],
            "within_limits": not within_limits(self.model, Q),
            "tip_path_length_m": tip_path_length(tip),
            "states": int(len(Q)),
        }


def run_ompl(prob: AttachProblem, seed: int, budget_s: float) -> dict:
    """One seeded RRTConnect + PathSimplifier run within budget_s; returns its record."""
    ob, og, ou = _import_ompl()
    # setSeed after the first run logs "Random number generation already started" but does
    # re-seed the generator of the RNGs created afterwards (checked: a seed run twice in one
    # process, or in a fresh process, gives the same tree); silence that one message
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed))
    ou.setLogLevel(ou.LOG_WARN)
    space = ob.RealVectorStateSpace(6)
    lo, hi = prob.bounds()
    bounds = ob.RealVectorBounds(6)
    for i in range(6):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def is_valid(state) -> bool:
        return prob.valid(prob.to_q(np.array([state[i] for i in range(6)]))[0])

    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(SEGMENT_UNITS / si.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    xs, xg = prob.to_x(prob.q_start), prob.to_x(prob.q_goal)
    for i in range(6):
        start[i] = float(xs[i])
        goal[i] = float(xg[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    ss.setup()
    prob.checks = 0
    t0 = time.perf_counter()
    status = ss.solve(float(budget_s))
    t_plan = time.perf_counter() - t0
    exact = bool(ss.haveExactSolutionPath())
    rec: dict[str, Any] = {"seed": int(seed), "status": str(status), "exact": exact, "plan_s": t_plan,
                           "checks_planning": prob.checks}
    if not exact:
        rec.update({"success": False, "simplify_s": 0.0, "time_s": t_plan})
        return rec
    path = ss.getSolutionPath()
    n_raw = path.getStateCount()
    len_raw = path.length()
    remaining = max(budget_s - t_plan, 0.0)
    t1 = time.perf_counter()
    og.PathSimplifier(si).simplify(path, remaining, False)
    t_simp = time.perf_counter() - t1
    X = np.array([[path.getState(k)[i] for i in range(6)] for k in range(path.getStateCount())])
    Q = prob.to_q(prob.densify(X))
    t, _L = prob.time_parameterise(Q)
    ev = prob.evaluate(t, Q)
    ends = bool(np.allclose(X[0], xs, atol=1e-9) and np.allclose(X[-1], xg, atol=1e-9))
    rec.update({"simplify_s": t_simp, "time_s": t_plan + t_simp, "waypoints_raw": n_raw,
                "waypoints": int(len(X)), "path_length_raw_units": len_raw, "path_length_units": path.length(),
                "checks_total": prob.checks, "reaches_goal": ends, **ev})
    rec["success"] = bool(ends and ev["within_limits"] and ev["min_clearance_m"] > 0.0)
    return rec


def ours_record(res, loop_s: float, solve_time_s: float, ctx) -> dict:
    """Our plan's approach (up to the engage knot) measured with the same functions."""
    from planner.core.evaluation import clearance
    from planner.core.metrics import mean_squared_jerk, tip_path_length

    k = int(res.attachment["engage_knot"]) if res.attachment else len(res.t) - 1
    t, Q = res.t[:k + 1], res.Q[:k + 1]
    tip = ctx.rw.tip(Q)
    clear = clearance(ctx.rw, ctx.world, Q)
    return {
        "success": bool(res.ok and res.metrics["attached"]),
        "status": res.status,
        "time_s": loop_s,
        "solve_time_s": solve_time_s,
        "duration_s": float(t[-1] - t[0]),
        "mean_squared_jerk": mean_squared_jerk(t, tip),
        "mean_squared_jerk_rest_to_rest": rest_to_rest_jerk(t, tip),
        "min_clearance_m": float(clear.distance.min()),
        "closest_object": clear.object_id[clear.worst()],
        "tip_path_length_m": tip_path_length(tip),
        "whole_plan_metrics": {kk: res.metrics[kk] for kk in ("mean_squared_jerk", "min_clearance_m",
                                                              "tip_path_length_m", "solve_time_s")},
    }


def _ocp_reference(ocp: dict | None):
    """(PlanResult of our standard case, median loop s, median solve_time_s, source)."""
    from bench import bench_ocp

    if ocp is not None and bench_ocp.LAST_STANDARD_RESULT is not None:
        s = ocp["standard"]
        return bench_ocp.LAST_STANDARD_RESULT, s["loop_s_median"], s["solve_time_s_median"], "bench_ocp (same run)"
    n = bench_ocp.STANDARD_KNOTS
    with bench_ocp.build_once() as cache:
        rows, results = bench_ocp.bench_all([n], {n: 3}, cache, None, None)
    summary, res = rows[n], results[n]
    return res, summary["loop_s_median"], summary["solve_time_s_median"], "bench_ompl (3 re-solves)"


def _med(vals: list[float]) -> float:
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    return float(statistics.median(vals)) if vals else float("nan")


def main(ocp: dict | None = None, seeds: int = SEEDS, write: bool = True) -> dict:
    """Run the comparison, print the table, write bench/results/ompl.json and return the figures."""
    result: dict[str, Any] = {"benchmark": "OMPL RRTConnect + PathSimplifier vs the optimal planner, attach on "
                              "builtin:iss-rack?seed=0", "seeds": seeds, "margin_m": MARGIN_M}
    try:
        import ompl

        _import_ompl()
        result["ompl_version"] = getattr(ompl, "__version__", None) or _dist_version("ompl")
    except Exception as exc:  # noqa: BLE001 - report whatever stops the bindings from loading
        result.update({"available": False, "error": f"{type(exc).__name__}: {exc}",
                       "note": "OMPL's Python bindings could not be imported; no baseline numbers were produced. "
                               "Install them with: .venv/bin/pip install ompl"})
        print(f"OMPL baseline NOT run: {result['error']}")
        if write:
            RESULTS.parent.mkdir(parents=True, exist_ok=True)
            RESULTS.write_text(json.dumps(result, indent=2) + "\n")
        return result
    result["available"] = True
    from planner.core.plan_types import Context

    res, loop_s, solve_time_s, source = _ocp_reference(ocp)
    ctx = Context(res.request)
    q_goal = np.asarray(res.extra["attach"]["q_goal"], float)
    prob = AttachProblem(ctx, q_goal)
    budget = max(float(loop_s), MIN_BUDGET_S)
    goal_clear = prob.evaluate(np.zeros(1), q_goal[None])
    result.update({"budget_s": budget, "budget_source": f"median SCP loop time of ours, {source}",
                   "q_start": prob.q_start.tolist(), "q_goal": q_goal.tolist(),
                   "feature": res.extra["attach"]["feature"],
                   "start_valid": prob.valid(prob.q_start), "goal_valid": prob.valid(q_goal),
                   "goal_clearance_m": goal_clear["min_clearance_m"],
                   "goal_closest_object": goal_clear["closest_object"],
                   "segment_units": SEGMENT_UNITS})
    # the straight line start -> goal, as a reference for how hard the query is
    Xl = prob.densify(np.vstack([prob.to_x(prob.q_start), prob.to_x(q_goal)]))
    Ql = prob.to_q(Xl)
    A, B, r = ctx.rw.capsules(Ql)
    result["straight_line_collision_free"] = bool(not ctx.world.in_collision(A, B, r, MARGIN_M).any())
    runs = []
    t_all = time.perf_counter()
    for seed in range(1, seeds + 1):
        try:
            runs.append(run_ompl(prob, seed, budget))
        except Exception as exc:  # noqa: BLE001 - a binding failure is reported, never faked
            runs.append({"seed": seed, "success": False, "error": f"{type(exc).__name__}: {exc}",
                         "traceback": traceback.format_exc(limit=3)})
            if len(runs) == 1:
                break
    result["ompl_wall_s"] = time.perf_counter() - t_all
    if runs and runs[0].get("exact"):  # reproducibility of a seed within this process
        again = run_ompl(prob, runs[0]["seed"], budget)
        result["seed_reproducible"] = bool(again.get("checks_planning") == runs[0]["checks_planning"]
                                           and np.isclose(again.get("path_length_raw_units", np.nan),
                                                          runs[0]["path_length_raw_units"]))
    ok = [r for r in runs if r.get("success")]
    found = [r for r in runs if r.get("exact")]
    ompl_sum = {
        "success_rate": len(ok) / max(len(runs), 1),
        "successes": len(ok),
        "exact_solutions": len(found),
        "runs": len(runs),
        "time_s_median": _med([r["time_s"] for r in runs if "time_s" in r]),
        "plan_s_median": _med([r["plan_s"] for r in runs if "plan_s" in r]),
        "mean_squared_jerk_median": _med([r["mean_squared_jerk"] for r in ok]),
        "mean_squared_jerk_rest_to_rest_median": _med([r["mean_squared_jerk_rest_to_rest"] for r in ok]),
        "min_clearance_m_median": _med([r["min_clearance_m"] for r in ok]),
        "min_clearance_m_min": float(min((r["min_clearance_m"] for r in ok), default=float("nan"))),
        "duration_s_median": _med([r["duration_s"] for r in ok]),
        "tip_path_length_m_median": _med([r["tip_path_length_m"] for r in ok]),
    }
    ours = ours_record(res, loop_s, solve_time_s, ctx)
    ours["success_rate"] = 1.0 if ours["success"] else 0.0
    ratio = {  # ours / OMPL, measured side by side in this run
        "time": ours["time_s"] / ompl_sum["time_s_median"] if ompl_sum["time_s_median"] > 0 else float("nan"),
        "mean_squared_jerk": ours["mean_squared_jerk"] / ompl_sum["mean_squared_jerk_median"]
        if ompl_sum["mean_squared_jerk_median"] > 0 else float("nan"),
        "mean_squared_jerk_rest_to_rest": ours["mean_squared_jerk_rest_to_rest"]
        / ompl_sum["mean_squared_jerk_rest_to_rest_median"]
        if ompl_sum["mean_squared_jerk_rest_to_rest_median"] > 0 else float("nan"),
        "min_clearance": ours["min_clearance_m"] / ompl_sum["min_clearance_m_median"]
        if ompl_sum["min_clearance_m_median"] > 0 else float("nan"),
        "duration": ours["duration_s"] / ompl_sum["duration_s_median"] if ompl_sum["duration_s_median"] > 0
        else float("nan"),
    }
    result.update({"ompl": ompl_sum, "ours": ours, "ratio_ours_over_ompl": ratio, "runs": runs})
    errors = [r["error"] for r in runs if "error" in r]
    if errors:
        result["errors"] = errors
    print_table(result)
    if write:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(result, indent=2, default=float) + "\n")
    return result


def _dist_version(name: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(name)
    except Exception:  # noqa: BLE001
        return None


def print_table(r: dict) -> None:
    o, u, q = r["ompl"], r["ours"], r["ratio_ours_over_ompl"]
    print(f"\nattach on builtin:iss-rack?seed=0: ours (optimal, 200 knots) vs OMPL {r.get('ompl_version')} "
          f"RRTConnect + PathSimplifier, {o['runs']} seeds, budget {r['budget_s']:.3f} s, margin "
          f"{r['margin_m'] * 1e3:g} mm")
    print(f"goal valid: {r['goal_valid']} (clearance {r['goal_clearance_m'] * 1e3:.2f} mm to "
          f"{r['goal_closest_object']}); straight line collision-free: {r['straight_line_collision_free']}")
    print(f"{'':<34}{'ours':>12}{'OMPL (median)':>15}{'ours/OMPL':>11}")
    rows = [
        ("success rate", u["success_rate"], o["success_rate"], None),
        ("planning time (s)", u["time_s"], o["time_s_median"], q["time"]),
        ("  OMPL: to first solution (s)", float("nan"), o["plan_s_median"], None),
        ("mean squared tip jerk (m^2/s^6)", u["mean_squared_jerk"], o["mean_squared_jerk_median"],
         q["mean_squared_jerk"]),
        ("  same, rest to rest", u["mean_squared_jerk_rest_to_rest"], o["mean_squared_jerk_rest_to_rest_median"],
         q["mean_squared_jerk_rest_to_rest"]),
        ("min clearance (mm)", 1e3 * u["min_clearance_m"], 1e3 * o["min_clearance_m_median"], q["min_clearance"]),
        ("motion duration (s)", u["duration_s"], o["duration_s_median"], q["duration"]),
        ("tip path length (m)", u["tip_path_length_m"], o["tip_path_length_m_median"], None),
    ]
    for name, a, b, c in rows:
        cs = f"{c:>11.3g}" if c is not None else f"{'':>11}"
        print(f"{name:<34}{a:>12.4g}{b:>15.4g}{cs}")
    print(f"OMPL: {o['exact_solutions']}/{o['runs']} exact solutions, {o['successes']} pass the dense check; "
          f"worst min clearance {1e3 * o['min_clearance_m_min']:.2f} mm; "
          f"ours: planning time = median SCP loop; metrics on its approach (to the engage knot)")
    for e in r.get("errors", [])[:3]:
        print(f"OMPL error: {e}")


def _cli() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=SEEDS)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    main(seeds=a.seeds, write=not a.no_write)


if __name__ == "__main__":
    _cli()
