"""``tendril compare``: both methods on the same scene and task; DIR/optimal/, DIR/heuristic/,
DIR/comparison.json and the side-by-side figure (interfaces.md)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from planner.cli.arguments import add_options, add_options_file, option_values, output_values
from planner.cli.plan import add_output_options, plots_line, prepare, run_plan
from planner.core.errors import PlanInputError

EXIT_OK, EXIT_REJECTED = 0, 1


def cmd_compare(args: argparse.Namespace) -> int:
    # lazy: the planner and the plotting libraries are not needed to parse the command line
    from planner.optimal.cache import ProblemCache
    from planner.output.comparison import compare_results, write_comparison
    from planner.output.plan_folder import check_out_dir, write_plan_folder

    out = Path(args.out)
    values = option_values(args)
    plots = output_values(args)["plots"]
    if out.exists() and any(out.iterdir()) and not (out / "comparison.json").exists():
        raise PlanInputError(f"--out {out}: folder exists and is not a comparison folder; "
                             "expected a new or empty folder")
    check_out_dir(out / "optimal")
    requests = prepare(args, values, ("optimal", "heuristic"))
    from planner.methods import match_requests  # lazy, as above

    match = match_requests(requests, values["match"])  # --match: both at the same size (docs/metrics.md)
    results = {}
    cache = ProblemCache()
    for method, req in requests.items():
        res = run_plan(req, cache)
        if res is None:
            return EXIT_REJECTED
        results[method] = res
    out.mkdir(parents=True, exist_ok=True)
    for method, res in results.items():
        write_plan_folder(res, out / method, c_header=args.c_header, report=not args.no_report, plots=plots)
    table = compare_results(results, match)
    write_comparison(table, results, out)
    print(json.dumps(table["summary"], indent=1))
    print(f"wrote {out}/comparison.json and {out}/comparison.png")
    if not args.no_report:
        for method in results:
            print(plots_line(out / method, plots), end="")
    return EXIT_OK if results["optimal"].ok else EXIT_REJECTED


def register(sub) -> None:
    """Add ``tendril compare``."""
    c = sub.add_parser("compare", help="run both methods on the same scene and task",
                       description="Plan with the optimal and the heuristic method on the same scene and task "
                       "and write both plan folders and comparison.json.")
    add_options(c, exclude=("method",))
    add_options_file(c)
    add_output_options(c)
    c.add_argument("--c-header", action="store_true", help="also write schedule.h in each plan folder (default: off)")
    c.set_defaults(func=cmd_compare)
