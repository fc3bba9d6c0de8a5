"""``tendril schedule export DIR``: a plan folder's schedule as a C header (interfaces.md additions).

The schedule first passes the acceptance ``tendril verify`` runs
(:func:`planner.core.verify.verify_folder`): a header is written only for a schedule that
verify accepts; otherwise exit 1 with the reasons, and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.core.errors import PlanInputError
from planner.options import BY_NAME, parse_value, scene_source
from planner.output.atomic import check_output_path, make_parents, write_text_atomic

EXIT_OK, EXIT_REJECTED = 0, 1


def _checked_inputs(args: argparse.Namespace) -> tuple[Path, Path, str]:
    """(folder, header path, C name) after the checks that need no planning: the name is a C
    identifier, the folder has plan.json and schedule.csv, the header can be written."""
    from planner.core.schedule import c_identifier  # lazy: numpy and the robot model

    name = c_identifier(args.name)
    folder = Path(args.dir)
    if not (folder / "plan.json").is_file():
        raise PlanInputError(f"{folder}: no plan.json; expected a plan folder (tendril plan --out)")
    if not (folder / "schedule.csv").is_file():
        status = _plan_status(folder / "plan.json")
        raise PlanInputError(f"{folder}: no schedule.csv (plan status {status}); expected the folder of an "
                             "accepted plan")
    out = Path(args.out) if args.out else folder / "schedule.h"
    check_output_path(out, "--out")
    return folder, out, name


def _plan_status(path: Path) -> str:
    try:
        plan = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PlanInputError(f"{path}: expected a readable plan.json ({exc})") from None
    status = plan.get("status") if isinstance(plan, dict) else None
    message = plan.get("message") if isinstance(plan, dict) else None
    return repr(status) + (f": {message}" if message else "")


def _refuse_plan_file(folder: Path, out: Path) -> None:
    """export never writes over a plan file of the plan folder (plan.json, schedule.csv,
    schedule.json, report.html, the plots...): only schedule.h may be written there."""
    from planner.output.plan_folder import PLAN_FILES
    from planner.output.plot_files import PNG_FILES

    target = out.resolve()
    if target == folder.resolve() or (target.parent == folder.resolve() and target.name != "schedule.h"
                                      and (target.name in PLAN_FILES or target.name in PNG_FILES)):
        raise PlanInputError(f"--out {out}: expected a header file, not a file of the plan folder {folder} "
                             "(plan.json, schedule.csv, schedule.json, report.html, plots); use schedule.h or "
                             "another path")


def cmd_schedule_export(args: argparse.Namespace) -> int:
    from planner.core.verify import verify_folder  # lazy: numpy and the robot model
    from planner.simulate.header import header_text, statics_tension
    from scenes.loaders import parse_base_pose

    folder, out, name = _checked_inputs(args)
    _refuse_plan_file(folder, out)
    text = parse_value(BY_NAME["base_pose"], args.base_pose)
    pose = parse_base_pose(text) if text is not None else None
    # verify reads plan.json and schedule.csv once; the header is written from those bytes
    verdict = verify_folder(folder, scene_spec=scene_source(args.scene) if args.scene else None, base_pose=pose)
    if not verdict.ok or verdict.check is None:
        sys.stderr.write(f"tendril: schedule export: {folder} fails verification; no header written:\n"
                         f"{verdict.text()}\n")
        return EXIT_REJECTED
    make_parents(out, "--out")
    # with the tension bands the controller's supervisor holds (firmware/README.md)
    write_text_atomic(out, header_text(verdict, statics_tension(folder), name=name, streamed=args.streamed))
    against = "" if verdict.check.planned_scene else f"; checked against {verdict.check.checked_against}"
    print(f"wrote {out} ({len(verdict.schedule.t_s)} steps x 9 motors; verify: PASS{against})")
    return EXIT_OK


def register(sub) -> None:
    """Add ``tendril schedule export``."""
    s = sub.add_parser("schedule", help="schedule tools", description="Tools for a plan folder's motor schedule.")
    ss = s.add_subparsers(dest="schedule_command", required=True)
    e = ss.add_parser("export", help="write a plan folder's schedule as a C header",
                      description="Write the encoder-count schedule of a plan folder (schedule.csv, with the "
                      "robot from plan.json) as a C header for the motor controller: one row of 9 motor "
                      "targets per time step. The schedule must first pass `tendril verify` (exit 1 with the "
                      "reasons otherwise). Exit 2 when DIR has no schedule.")
    e.add_argument("dir", metavar="DIR", help="plan folder with plan.json and schedule.csv")
    e.add_argument("--format", default="c-header", choices=["c-header"], help="output format (default: c-header)")
    e.add_argument("--out", default=None, metavar="FILE", help="header file to write (default: DIR/schedule.h); "
                   "missing folders are created")
    e.add_argument("--name", default="tendril_schedule", metavar="PREFIX",
                   help="C identifier prefix of the arrays and constants; other characters "
                   "become '_' (my-robot -> my_robot) (default: tendril_schedule)")
    e.add_argument("--scene", default=None, help="scene to verify against (default: the plan's)")
    e.add_argument("--base-pose", default=None, metavar="X,Y,Z[,QX,QY,QZ,QW]",
                   help="robot base in m, quaternion x y z w, for the verification (default: the plan's)")
    e.add_argument("--streamed", action="store_true",
                   help="write the streamed header: no row arrays, a per-block CRC-32 table the controller checks "
                   "each streamed block against (schedules longer than flash; firmware/README.md)")
    e.set_defaults(func=cmd_schedule_export)
