"""Run every benchmark (model, collision, mesh, cli, statics, ocp, solver, ompl, simulate) in one process
and combine the results.

``python -m bench.run_all`` (``make bench``). Each benchmark prints its own table; this
prints a summary at the end and writes bench/results/all.json with every benchmark's
figures (model.json, ocp.json and ompl.json are also written by their benchmarks). The OMPL
baseline uses the optimal planner's goal configuration and median solve time measured by
bench_ocp in the same run. A benchmark that raises is reported (error and traceback in
all.json) and the others still run; the exit code is then 1.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
import traceback
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results" / "all.json"


def _benches(results: dict[str, Any]):
    from bench import (
        bench_cli,
        bench_collision,
        bench_mesh,
        bench_model,
        bench_ocp,
        bench_ompl,
        bench_simulate,
        bench_solver,
        bench_statics,
    )

    return [
        ("model", bench_model.main),
        ("collision", bench_collision.main),
        ("mesh", lambda: bench_mesh.main(knots=800, repeats=5, brute_knots=100, brute_repeats=1)),
        ("cli", lambda: bench_cli.main(["--runs", "5"])),
        ("statics", bench_statics.main),
        ("ocp", bench_ocp.main),
        ("solver", bench_solver.main),
        ("ompl", lambda: bench_ompl.main(ocp=results.get("ocp") if "error" not in results.get("ocp", {}) else None)),
        ("simulate", lambda: bench_simulate.main([])),
    ]


def _get(d: dict, *path, default=None):
    for p in path:
        if not isinstance(d, dict) or p not in d:
            return default
        d = d[p]
    return d


def summary_lines(results: dict[str, Any]) -> list[str]:
    out = []
    m = results.get("model", {})
    if "error" not in m:
        fast = _get(m, "median_ms", "evaluate_fast (compiled, vectorised)", default=float("nan"))
        out.append(f"model      evaluate_fast 1000 configs: {fast:.3f} ms (target {m.get('target_ms')} ms, "
                   f"{'met' if m.get('meets_target') else 'NOT met'})")
    c = results.get("collision", {})
    if "error" not in c:
        out.append(f"collision  query 200 knots x 40 capsules: {c.get('query_ms_median', float('nan')):.2f} ms "
                   f"(target {c.get('target_ms')} ms, {'met' if c.get('meets_target') else 'NOT met'})")
    o = results.get("ocp", {})
    if "error" not in o and o:
        s = o["standard"]
        out.append(f"ocp        200 knots: SCP loop {s['loop_s_median']:.3f} s median, solve_time_s "
                   f"{s['solve_time_s_median']:.3f} s, build {s['build_s']:.2f} s, {s['collision_iterations']} "
                   f"collision iterations, {100 * s['query_share']:.1f} % in queries (target < {o['target_s']} s: "
                   f"{'met' if o['meets_target'] else 'NOT met'})")
        out.append(f"ocp        log-log slope {o['loglog_slope_loop']:.3f} over knots "
                   f"{[x['knots'] for x in o['scaling']]} (target <= {o['target_slope']}: "
                   f"{'met' if o['meets_slope_target'] else 'NOT met'})")
    v = results.get("solver", {})
    if "error" not in v and v:
        t = v["targets"]
        i200 = v["knots"].index(200) if 200 in v["knots"] else 0
        out.append(f"solver     200 knots: SCP loop ipopt {v['ipopt_loop_s'][i200]:.3f} s, fatrop "
                   f"{v['new_loop_s'][i200]:.3f} s (ratio {v['ratio'][i200]:.2f}; targets <= {t['loop_s']} s, "
                   f"<= {t['ratio']}); slope ipopt {v['slope_ipopt']:.2f}, fatrop {v['slope_new']:.2f} "
                   f"(target <= {t['slope']})")
        out.append(f"solver     fatrop build {v['build_s']:.2f} s (+ C compile {v['compile_s']:.1f} s once), "
                   f"cached {v['cached_build_s']:.3f} s; receding re-solve 50 knots fatrop "
                   f"{1e3 * v['receding_resolve_s']:.1f} ms, ipopt {1e3 * v['receding_resolve_ipopt_s']:.1f} ms "
                   f"(target <= {1e3 * t['receding_resolve_s']:.0f} ms); same answers {v['same_answers']}")
    p = results.get("ompl", {})
    if p.get("available") is False:
        out.append(f"ompl       NOT run: {p.get('error')}")
    elif "error" not in p and p:
        po, ratio = p["ompl"], p["ratio_ours_over_ompl"]
        out.append(f"ompl       success {po['success_rate']:.0%} over {po['runs']} seeds, {po['time_s_median']:.3f} s "
                   f"median; ours/OMPL: time {ratio['time']:.3g}, jerk {ratio['mean_squared_jerk']:.3g} "
                   f"(rest to rest {ratio['mean_squared_jerk_rest_to_rest']:.3g}), "
                   f"min clearance {ratio['min_clearance']:.3g}")
    s = results.get("simulate", {})
    if "error" not in s and s:
        out.append(f"simulate   {s['simulated_s_per_wall_s']:.0f} simulated s per wall s; control tick worst "
                   f"{s['control_tick_us_max']:.0f} us, p99.9 {s['control_tick_us_p999_max']:.0f} us, mean "
                   f"{s['control_tick_us_mean']:.2f} us on the host")
    for name, r in results.items():
        if isinstance(r, dict) and "error" in r and name not in ("ompl",):
            out.append(f"{name:<10} FAILED: {r['error']}")
        elif name == "ompl" and "traceback" in r:
            out.append(f"{name:<10} FAILED: {r['error']}")
    return out


def main() -> dict[str, Any]:
    results: dict[str, Any] = {}
    wall: dict[str, float] = {}
    t_all = time.perf_counter()
    failed = False
    for name, fn in _benches(results):
        print(f"\n=== bench {name} ===", flush=True)
        t0 = time.perf_counter()
        try:
            results[name] = fn()
        except Exception as exc:  # noqa: BLE001 - report and carry on with the other benchmarks
            traceback.print_exc()
            results[name] = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
            failed = True
        wall[name] = time.perf_counter() - t0
        print(f"--- {name}: {wall[name]:.1f} s", flush=True)
    combined = {
        "benchmarks": results,
        "wall_s": {**wall, "total": time.perf_counter() - t_all},
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform(),
                    "load_average_1_5_15_min_at_end": list(os.getloadavg())},
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(combined, indent=2, default=float) + "\n")
    print("\n=== summary ===")
    for line in summary_lines(results):
        print(line)
    print(f"total {combined['wall_s']['total']:.0f} s; wrote {RESULTS}")
    if failed:
        sys.exit(1)
    return combined


if __name__ == "__main__":
    main()
