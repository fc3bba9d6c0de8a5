"""``tendril plan``: plan a motion and write the plan folder (interfaces.md); also the steps
``tendril compare`` shares: option values -> checked requests -> announcements -> plans.

Order of output: every bad value is refused (one line, exit 2) before anything is printed;
then the default scene (when --scene was not given), deprecated flags and scene warnings are
announced; then the progress lines.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from planner.cli.arguments import (
    add_options,
    add_options_file,
    deprecation_lines,
    option_values,
    output_values,
    warn_line,
)
from planner.cli.startup import STARTUP
from planner.options import BY_NAME, OUTPUT_OPTIONS, check_values, load_plan_scene, request_from_values

EXIT_OK, EXIT_REJECTED = 0, 1
#: A plan whose robot stays farther than this from every object (m) is said to be so in the
#: summary: an "ok" that never met the scene usually means a misplaced base.
FAR_FROM_SCENE_M = 0.05


def add_output_options(p: argparse.ArgumentParser) -> None:
    """--out and the plan folder's optional files (plan and compare): --plots from the schema's
    output options (planner.options.OUTPUT_OPTIONS)."""
    p.add_argument("--out", required=True, help="folder to write (new, empty, or an earlier one of the same kind)")
    p.add_argument("--quiet", action="store_true", help="no progress display (default: progress on stderr)")
    p.add_argument("--no-report", action="store_true", help="skip report.html and the PNG plots (default: write "
                   "them)")
    add_options(p, schema=OUTPUT_OPTIONS)


def prepare(args: argparse.Namespace, values: dict[str, Any], methods: Sequence[str],
            expand_default: bool = False) -> dict[str, Any]:
    """Checked PlanRequests (method -> request) for the command line's option ``values``, with
    the scene loaded once; then the announcements on stderr. Raises the input errors before
    printing anything."""
    progress = progress_printer(args.quiet)
    from tendril_model.compiled import announce_compiles  # lazy: casadi is not needed to parse

    announce_compiles(progress)  # "compiling ... once per machine, about N s" before a C build
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_values(values)
        scene = load_plan_scene(values["scene"], values["units"], values["base_pose"], values["attachable"],
                                values["robot"])
        requests = {m: request_from_values(values, method=m, scene=scene, progress=progress,
                                           expand_default=expand_default) for m in methods}
    if not hasattr(args, "scene"):
        warn_line(f"no --scene given: planning in {BY_NAME['scene'].default} (the default)")
    for line in deprecation_lines(args):
        warn_line(line)
    for w in dict.fromkeys(str(w.message) for w in caught):
        warn_line(w)
    return requests


def progress_printer(quiet: bool):
    """``show(msg)``: one progress line on stderr with the elapsed time (nothing when quiet)."""
    start = time.perf_counter()
    console = None

    def show(msg: str) -> None:
        nonlocal console
        if quiet:
            return
        if console is None:
            from rich.console import Console  # lazy: keeps argument parsing free of rich

            console = Console(stderr=True, soft_wrap=True)  # no wrapping: a log or pipe keeps one line per step
        console.print(f"[dim]{time.perf_counter() - start:7.2f} s[/dim]  {msg}", highlight=False)

    return show


def run_plan(req, cache=None):
    """Plan one request; an attach task without a feature prints why and gives None (exit 1)."""
    from planner.core.plan_types import NoFeature  # lazy: the planner is not needed to parse
    from planner.methods import plan

    if req.progress:
        req.progress(f"planning [bold]{req.task}[/bold] with the {req.method} method in {req.scene.source}")
    try:
        return plan(req, cache)
    except NoFeature as exc:
        sys.stderr.write(f"tendril: {exc}\n")
        return None


def cmd_plan(args: argparse.Namespace) -> int:
    from planner.output.plan_folder import check_out_dir, write_plan_folder  # lazy: plotting libraries

    out = Path(args.out)
    values = option_values(args)
    plots = output_values(args)["plots"]
    check_out_dir(out)
    from tendril_model.compiled import TOTAL_COMPILE_S  # lazy: casadi is not needed to parse

    compiled_before = TOTAL_COMPILE_S[0]
    t0 = time.perf_counter()
    req = prepare(args, values, [values["method"]])[values["method"]]
    scene_load_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = run_plan(req)
    if res is None:
        return EXIT_REJECTED
    timing = res.extra.setdefault("timing", {})
    timing.update(startup_s=STARTUP["startup_s"], scene_load_s=scene_load_s, plan_s=time.perf_counter() - t1)
    if TOTAL_COMPILE_S[0] > compiled_before:  # every C build of this run (model and OCP), apart from solve_time_s
        timing["compile_s"] = TOTAL_COMPILE_S[0] - compiled_before
    write_plan_folder(res, out, c_header=args.c_header, report=not args.no_report, plots=plots)
    summary(res, out, report=not args.no_report, plots=plots)
    return EXIT_OK if res.ok else EXIT_REJECTED


def plots_line(out: Path, plots: str) -> str:
    """Where the PNG plots are (``--plots``), for the summary."""
    if plots == "background":
        return (f"  plots: being drawn in the background into {out}/; {out}/plots.done appears when they are "
                f"(and report.html is rewritten with them), {out}/plots.error if they fail\n")
    return ""


def _why_no_schedule(res) -> str:
    """Why a plan has no schedule, by its status: the planner failed (the solver), or the
    plan did not pass the acceptance check."""
    if res.status == "failed":
        return "the plan failed, for the reason above"
    return "the plan is not safe: it did not pass the acceptance check"


def far_note(res) -> str:
    """`` (but the robot never came within 50 mm ...)`` for an ok plan that kept away from the
    whole scene (m), else ""."""
    d = res.metrics.get("min_clearance_m")
    if not res.ok or d is None or not res.request.scene.objects or d <= FAR_FROM_SCENE_M:
        return ""
    hint = "" if res.request.scene.base_pose_given else ": check the base pose, or try --base-pose auto"
    return (f", but the robot never came within {FAR_FROM_SCENE_M * 1e3:.0f} mm of any object (closest "
            f"{d * 1e3:.0f} mm){hint}")


def summary(res, out: Path, report: bool = True, plots: str = "wait") -> None:
    """The result in three lines (four with background plots): status, metrics, what was
    written (stdout; stderr if not ok)."""
    m = res.metrics
    stream = sys.stdout if res.ok else sys.stderr
    stream.write(f"{res.request.method} {res.request.task}: {res.status}"
                 + (f" ({res.message})" if res.message else "") + far_note(res) + "\n")
    stream.write(f"  knots {len(res.t)}, duration {res.t[-1]:.1f} s, "
                 f"min clearance {m['min_clearance_m'] * 1e3:.1f} mm, "
                 f"tip path {m['tip_path_length_m']:.3f} m, attached {m['attached']}\n")
    margin = res.extra.get("acceptance", {}).get("margin")
    if margin:
        stream.write(f"  margin {margin}\n")
    plots = plots if report else "none"
    written = "plan.json" + (", report.html" if report else "") + (", plots" if plots == "wait" else "")
    written += ", schedule.csv/json" if res.ok else f" (no schedule: {_why_no_schedule(res)})"
    stream.write(f"  wrote {out}/ ({written})" + (f"; report: {out / 'report.html'}" if report else "") + "\n")
    stream.write(plots_line(out, plots))


def register(sub) -> None:
    """Add ``tendril plan``."""
    p = sub.add_parser("plan", help="plan a motion and write the plan folder",
                       description="Plan a motion in a scene and write the plan folder (plan.json, schedule, "
                       "report). Lengths in mm and times in s as the option names say.")
    add_options(p, exclude=("match",))  # --match sizes two methods: compare and batch
    add_options_file(p)
    add_output_options(p)
    p.add_argument("--c-header", action="store_true", help="also write schedule.h for the motor controller "
                   "(default: off)")
    p.set_defaults(func=cmd_plan)
