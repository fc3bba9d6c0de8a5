"""``tendril robot show``: the robot description in use (interfaces.md)."""

from __future__ import annotations

import argparse
import json
import sys

EXIT_OK = 0


def cmd_robot_show(args: argparse.Namespace) -> int:
    from tendril_model import describe_robot, load_robot  # lazy: tendril_model imports CasADi

    robot = load_robot(args.robot)
    if args.toml:  # the file itself, comments (ASSUMED marks) and all: a starting point to edit
        from pathlib import Path

        from tendril_model.description import default_robot_text

        sys.stdout.write(Path(args.robot).read_text(encoding="utf-8") if args.robot else default_robot_text())
        return EXIT_OK
    if args.json:
        print(json.dumps(robot.to_json_dict(), indent=2, sort_keys=False))
    else:
        print(describe_robot(robot))
    return EXIT_OK


def register(sub) -> None:
    """Add ``tendril robot show``."""
    robot = sub.add_parser("robot", help="robot description commands", description="Robot description commands.")
    robot_sub = robot.add_subparsers(dest="robot_command", required=True)
    show = robot_sub.add_parser("show", help="print the robot description in use",
                                description="Print the robot description in use, every value with its unit.")
    show.add_argument("--robot", default=None, metavar="FILE.toml",
                      help="robot description TOML (default: the built-in robot)")
    show.add_argument("--json", action="store_true", help="print it as the JSON object plan.json carries (default: "
                      "text)")
    show.add_argument("--toml", action="store_true", help="print the robot file itself (TOML, mm, with its "
                      "ASSUMED comments), to start a robot file of your own: tendril robot show --toml > my_robot.toml")
    show.set_defaults(func=cmd_robot_show)
