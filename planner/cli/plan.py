"""``tendril plan``, ``compare``, ``verify`` and ``schedule export`` (interfaces.md)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from planner.core.errors import PlanInputError
from planner.heuristic.sequence import HeuristicOptions
from planner.output.atomic import write_text_atomic

EXIT_OK, EXIT_REJECTED = 0, 1


def _scene_source(spec: str) -> str:
    """Files are recorded by absolute path so that ``verify`` works from anywhere."""
    return spec if spec.startswith("builtin:") else str(Path(spec).resolve())


def load_scene_arg(args: argparse.Namespace):
    from scenes.loaders import load_scene, parse_base_pose

    base_pose = parse_base_pose(args.base_pose) if getattr(args, "base_pose", None) else None
    scene = load_scene(_scene_source(args.scene), units=args.units, base_pose=base_pose)
    if base_pose is not None:
        scene.base_pose = base_pose
    return scene


def _orders(values: list[str] | None) -> dict[str, tuple[int, ...]]:
    out: dict[str, tuple[int, ...]] = {}
    for v in values or []:
        name, _, motors = v.partition("=")
        try:
            out[name.strip()] = tuple(int(m) for m in motors.split(","))
        except ValueError:
            raise PlanInputError(f"--order {v!r}: expected SECTION=m,m,m (e.g. tip=6,7,8)") from None
    return out


def heuristic_options(args: argparse.Namespace) -> HeuristicOptions:
    sections = tuple(s.strip() for s in args.sections.split(",") if s.strip())
    return HeuristicOptions(sections=sections, step_mm=args.step_mm, cycles=args.cycles, orders=_orders(args.order),
                            direction=args.direction, coupling_compensation=args.compensate, variant=args.variant)


def optimal_options(args: argparse.Namespace, expand_default: bool = False):
    """The optimal method's options; one plan per process builds fastest without SX expansion."""
    from planner.optimal.params import optimal_options as build

    expand = expand_default if getattr(args, "expand", None) is None else bool(args.expand)
    return build({"knots": args.knots, "bend_sections": args.bend_sections, "grow_sections": args.grow_sections,
                  "period_s": args.period_s, "amplitude_mm": args.amplitude_mm,
                  "growth_per_cycle_mm": args.growth_per_cycle_mm, "cycles": args.opt_cycles,
                  "direction": args.opt_direction, "initial_guess": args.initial_guess, "d_safe_mm": args.d_safe_mm,
                  "max_scp_iterations": args.max_scp_iterations, "expand": expand})


def add_optimal_arguments(group: argparse._ArgumentGroup) -> None:
    group.add_argument("--knots", type=int, default=200, help="optimal: number of knots")
    group.add_argument("--bend-sections", default="tip", help="optimal: sections that bend to make the loop")
    group.add_argument("--grow-sections", default="middle,tip", help="optimal: sections that extend")
    group.add_argument("--period-s", type=float, default=20.0, help="optimal: circumnutation period, s")
    group.add_argument("--amplitude-mm", type=float, default=30.0, help="optimal: tip loop radius, mm")
    group.add_argument("--growth-per-cycle-mm", type=float, default=30.0, help="optimal: growth per cycle, mm")
    group.add_argument("--opt-cycles", type=float, default=2.0, help="optimal: number of cycles")
    group.add_argument("--opt-direction", default="ccw", help="optimal: loop sense, ccw or cw")
    group.add_argument("--initial-guess", default="reference", help="reference, straight or heuristic")
    group.add_argument("--d-safe-mm", type=float, default=8.0, help="optimal: safety distance, mm")
    group.add_argument("--max-scp-iterations", type=int, default=12, help="optimal: collision iterations")
    group.add_argument("--expand", action=argparse.BooleanOptionalAction, default=None,
                       help="optimal: expand the NLP to CasADi SX (about 5 s to build at 200 knots, then "
                            "each solve about 1.7x faster) or keep it an MX graph (builds in about 0.3 s). "
                            "Default: --no-expand for plan and compare (one plan per process), --expand "
                            "for batch (many plans per worker)")


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default="builtin:iss-rack", help="scene file or builtin:iss-rack[?seed=N]")
    p.add_argument("--units", default="m", help="units of a bare mesh scene: m or mm")
    p.add_argument("--base-pose", default=None, help="x,y,z[,qx,qy,qz,qw] (m; quaternion x y z w)")
    p.add_argument("--robot", default=None, help="robot description TOML (default: built-in)")


def add_plan_options(p: argparse.ArgumentParser) -> None:
    add_common(p)
    p.add_argument("--task", required=True, help="circumnutate or attach")
    p.add_argument("--seed", type=int, default=0, help="seed for the method's random choices")
    p.add_argument("--dt", type=float, default=None, help="plan time step, s (heuristic 0.1; optimal from --knots)")
    p.add_argument("--feature", default=None, help="attach: id of the attachable feature to go for")
    p.add_argument("--engage-mm", type=float, default=10.0, help="attach: shortening of the prickle section, mm")
    p.add_argument("--c-header", action="store_true", help="also write schedule.h for the motor controller")
    p.add_argument("--no-report", action="store_true", help="skip report.html and the PNG plots")
    h = p.add_argument_group("heuristic")
    h.add_argument("--sections", default="middle,tip", help="circumnutating sections, comma-separated")
    h.add_argument("--step-mm", type=float, default=5.1, help="step delta, mm (paper: 5.1)")
    h.add_argument("--cycles", type=int, default=7, help="number of 3-step cycles")
    h.add_argument("--order", action="append", help="motor order, SECTION=m,m,m (repeatable)")
    h.add_argument("--direction", default="ccw", help="ccw or cw (reverses the motor order)")
    h.add_argument("--compensate", action="store_true", help="apply coupling compensation (paper: off)")
    h.add_argument("--variant", default="extensible", help="extensible, literal or clean")
    add_optimal_arguments(p.add_argument_group("optimal"))


def _progress_printer(quiet: bool):
    from rich.console import Console

    console = Console(stderr=True)
    start = time.perf_counter()

    def show(msg: str) -> None:
        if not quiet:
            console.print(f"[dim]{time.perf_counter() - start:7.2f} s[/dim]  {msg}", highlight=False)

    return show


def _run_plan(args: argparse.Namespace, method: str, cache=None):
    from planner.core.plan_types import NoFeature, PlanRequest
    from planner.methods import plan
    from tendril_model import load_robot

    robot = load_robot(args.robot)
    scene = load_scene_arg(args)
    progress = _progress_printer(getattr(args, "quiet", False))
    dt = args.dt if args.dt is not None else 0.1
    opt = optimal_options(args) if method == "optimal" else None
    req = PlanRequest(scene=scene, robot=robot, task=args.task, method=method, seed=args.seed, dt=dt,
                      feature=args.feature, heuristic=heuristic_options(args), optimal=opt,
                      engage_mm=args.engage_mm, progress=progress)
    progress(f"planning [bold]{args.task}[/bold] with the {method} method in {scene.source}")
    try:
        return plan(req, cache)
    except NoFeature as exc:
        sys.stderr.write(f"tendril: {exc}\n")
        return None


def cmd_plan(args: argparse.Namespace) -> int:
    from planner.output.plan_folder import write_plan_folder

    out = Path(args.out)
    from planner.output.plan_folder import _check_out_dir

    _check_out_dir(out)
    res = _run_plan(args, args.method)
    if res is None:
        return EXIT_REJECTED
    write_plan_folder(res, out, c_header=args.c_header, report=not args.no_report)
    summary(res, out, report=not args.no_report)
    return EXIT_OK if res.ok else EXIT_REJECTED


def summary(res, out: Path, report: bool = True) -> None:
    m = res.metrics
    stream = sys.stdout if res.ok else sys.stderr
    stream.write(f"{res.request.method} {res.request.task}: {res.status}"
                 + (f" ({res.message})" if res.message else "") + "\n")
    stream.write(f"  knots {len(res.t)}, duration {res.t[-1]:.1f} s, "
                 f"min clearance {m['min_clearance_m'] * 1e3:.1f} mm, "
                 f"tip path {m['tip_path_length_m']:.3f} m, attached {m['attached']}\n")
    written = "plan.json" + (", report.html, plots" if report else "")
    written += ", schedule.csv/json" if res.ok else " (no schedule: the plan is not safe)"
    stream.write(f"  wrote {out}/ ({written})" + (f"; report: {out / 'report.html'}" if report else "") + "\n")


def cmd_compare(args: argparse.Namespace) -> int:
    from planner.output.comparison import compare_results, write_comparison
    from planner.output.plan_folder import _check_out_dir, write_plan_folder

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not (out / "comparison.json").exists():
        raise PlanInputError(f"--out {out}: folder exists and is not a comparison folder; "
                             "expected a new or empty folder")
    _check_out_dir(out / "optimal")
    from planner.optimal.cache import ProblemCache

    results = {}
    cache = ProblemCache()
    for method in ("optimal", "heuristic"):
        res = _run_plan(args, method, cache)
        if res is None:
            return EXIT_REJECTED
        results[method] = res
    out.mkdir(parents=True, exist_ok=True)
    for method, res in results.items():
        write_plan_folder(res, out / method, report=not args.no_report)
    table = compare_results(results)
    write_comparison(table, results, out)
    print(json.dumps(table["summary"], indent=1))
    print(f"wrote {out}/comparison.json and {out}/comparison.png")
    return EXIT_OK if results["optimal"].ok else EXIT_REJECTED


def cmd_verify(args: argparse.Namespace) -> int:
    from planner.core.verify import verify_folder
    from scenes.loaders import parse_base_pose

    pose = parse_base_pose(args.base_pose) if args.base_pose else None
    verdict = verify_folder(Path(args.dir), scene_spec=_scene_source(args.scene) if args.scene else None,
                            base_pose=pose)
    print(verdict.text())
    return EXIT_OK if verdict.ok else EXIT_REJECTED


def cmd_schedule_export(args: argparse.Namespace) -> int:
    from planner.core.schedule import c_header_text, read_schedule_csv
    from tendril_model import parse_robot

    folder = Path(args.dir)
    plan_path = folder / "plan.json"
    try:
        plan = json.loads(plan_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PlanInputError(f"{plan_path}: expected a readable plan.json ({exc})") from None
    sched = read_schedule_csv(folder / "schedule.csv")
    robot = parse_robot(plan["robot"], source=f"{plan_path}:robot")
    out = Path(args.out) if args.out else folder / "schedule.h"
    if not out.parent.is_dir():
        raise PlanInputError(f"--out {out}: folder {out.parent} does not exist")
    write_text_atomic(out, c_header_text(sched, robot, name=args.name))
    print(f"wrote {out} ({len(sched.t_s)} steps x 9 motors)")
    return EXIT_OK


def register(sub) -> None:
    p = sub.add_parser("plan", help="plan a motion and write the plan folder")
    add_plan_options(p)
    p.add_argument("--method", default="optimal", help="optimal (default) or heuristic")
    p.add_argument("--out", required=True, help="plan folder to write")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_plan)

    c = sub.add_parser("compare", help="run both methods on the same scene and task")
    add_plan_options(c)
    c.add_argument("--out", required=True, help="comparison folder")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=cmd_compare)

    v = sub.add_parser("verify", help="re-check a plan folder from its schedule.csv alone")
    v.add_argument("dir")
    v.add_argument("--scene", default=None, help="scene to check against (default: the plan's)")
    v.add_argument("--base-pose", default=None)
    v.set_defaults(func=cmd_verify)

    s = sub.add_parser("schedule", help="schedule tools")
    ss = s.add_subparsers(dest="schedule_command", required=True)
    e = ss.add_parser("export", help="write a plan folder's schedule as a C header")
    e.add_argument("dir")
    e.add_argument("--format", default="c-header", choices=["c-header"])
    e.add_argument("--out", default=None, help="header file (default DIR/schedule.h)")
    e.add_argument("--name", default="tendril_schedule", help="C identifier prefix")
    e.set_defaults(func=cmd_schedule_export)
