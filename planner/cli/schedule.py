"""``tendril schedule export DIR``: a plan folder's schedule as a C header (interfaces.md additions)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from planner.core.errors import PlanInputError
from planner.output.atomic import write_text_atomic

EXIT_OK = 0


def cmd_schedule_export(args: argparse.Namespace) -> int:
    from planner.core.schedule import c_header_text, read_schedule_csv  # lazy: numpy and the robot model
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
    """Add ``tendril schedule export``."""
    s = sub.add_parser("schedule", help="schedule tools", description="Tools for a plan folder's motor schedule.")
    ss = s.add_subparsers(dest="schedule_command", required=True)
    e = ss.add_parser("export", help="write a plan folder's schedule as a C header",
                      description="Write the encoder-count schedule of a plan folder (schedule.csv, with the "
                      "robot from plan.json) as a C header for the motor controller: one row of 9 motor "
                      "targets per time step. Exit 2 when DIR has no schedule.")
    e.add_argument("dir", metavar="DIR", help="plan folder with plan.json and schedule.csv")
    e.add_argument("--format", default="c-header", choices=["c-header"], help="output format (default: c-header)")
    e.add_argument("--out", default=None, metavar="FILE", help="header file to write (default: DIR/schedule.h)")
    e.add_argument("--name", default="tendril_schedule", metavar="PREFIX",
                   help="C identifier prefix of the arrays and constants (default: tendril_schedule)")
    e.set_defaults(func=cmd_schedule_export)
