"""``tendril robot show``: the robot description in use (interfaces.md); ``tendril robot init``:
write a complete robot description from a lab's own numbers (docs/calibration.md; lengths mm)."""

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


def cmd_robot_init(args: argparse.Namespace) -> int:
    from pathlib import Path

    from planner.output.atomic import check_output_path, write_files_atomic
    from tendril_model.calibration.robot_template import InitOptions, parse_numbers, robot_init_text
    from tendril_model.description import load_robot

    out = Path(args.out)
    check_output_path(out, "--out")
    ext = () if args.extensible.strip() in ("", "none") else tuple(x.strip() for x in args.extensible.split(","))
    opts = InitOptions(
        name=args.name, lengths_mm=parse_numbers(args.section_lengths_mm, "--section-lengths-mm", 3),  # type: ignore[arg-type]
        extensible=ext,
        max_lengths_mm=None if args.max_lengths_mm is None else
        parse_numbers(args.max_lengths_mm, "--max-lengths-mm", 3),  # type: ignore[arg-type]
        tendon_radius_mm=None if args.tendon_radius_mm is None else
        parse_numbers(args.tendon_radius_mm, "--tendon-radius-mm", 1)[0],
        outer_diameter_mm=None if args.outer_diameter_mm is None else
        parse_numbers(args.outer_diameter_mm, "--outer-diameter-mm", 1)[0],
        tendon_angles_deg=None if args.tendon_angles_deg is None else
        parse_numbers(args.tendon_angles_deg, "--tendon-angles-deg", 9, positive=False),
        source_note=args.note or "")
    text = robot_init_text(opts)
    import tomllib

    from tendril_model.description import parse_robot

    parse_robot(tomllib.loads(text), source=str(out))   # refuse to write what the loader would reject
    write_files_atomic([(out, text.encode())])
    robot = load_robot(out)
    print(f"tendril robot init: wrote {out} ({robot.name}: sections "
          f"{', '.join(f'{s.name} {s.length_min_m * 1e3:g} mm' for s in robot.sections)})")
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
    init = robot_sub.add_parser("init", help="write a complete robot description from your own numbers",
                                description="Write a robot description (three sections, three tendons each); "
                                "every value not given is marked ASSUMED (docs/calibration.md).")
    init.add_argument("--out", required=True, metavar="FILE.toml", help="robot description to write")
    init.add_argument("--section-lengths-mm", required=True, metavar="A,B,C",
                      help="base, middle, tip lengths in mm (the minimum lengths of extensible sections)")
    init.add_argument("--extensible", default="none", metavar="none|middle,tip",
                      help="which sections extend (default: none)")
    init.add_argument("--max-lengths-mm", default=None, metavar="A,B,C",
                      help="maximum lengths, mm (default: 1.5 x the minimum for extensible sections, ASSUMED)")
    init.add_argument("--tendon-radius-mm", default=None, metavar="R",
                      help="tendon distance from the backbone, mm (default: ASSUMED from the lengths)")
    init.add_argument("--outer-diameter-mm", default=None, metavar="D",
                      help="spacer (disc) diameter, mm (default: ASSUMED, tendon circle + 1 mm rim)")
    init.add_argument("--tendon-angles-deg", default=None, metavar="A1,...,A9",
                      help="the nine tendon angles, section-major, deg (default: ASSUMED, 120 deg apart)")
    init.add_argument("--name", default="robot", help="robot name (default: robot)")
    init.add_argument("--note", default=None, help="a comment for the file's head, e.g. where the numbers come from")
    init.set_defaults(func=cmd_robot_init)
