"""The ``tendril`` command line (contract: ../shared/spec/interfaces.md).

Exit codes: 0 success; 1 the job ran but its result is not acceptable; 2 bad input or
usage, reported as one line on stderr (a traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

from tendril_model import RobotInputError, describe_robot, load_robot

EXIT_OK, EXIT_REJECTED, EXIT_BAD_INPUT = 0, 1, 2


class UsageError(ValueError):
    """Bad command-line usage or input detected by the planner itself."""


def _input_errors() -> tuple[type[BaseException], ...]:
    errors: list[type[BaseException]] = [RobotInputError, UsageError]
    try:
        from scenes.errors import SceneInputError

        errors.append(SceneInputError)
    except ImportError:  # scenes package not yet available in a partial checkout
        pass
    try:
        from planner.core.errors import PlanInputError

        errors.append(PlanInputError)
    except ImportError:
        pass
    return tuple(errors)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"tendril: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def cmd_robot_show(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    if args.json:
        print(json.dumps(robot.to_json_dict(), indent=2, sort_keys=False))
    else:
        print(describe_robot(robot))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tendril", description="Motion planner for tendon-driven continuum tendril robots.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    robot = sub.add_parser("robot", help="robot description commands")
    robot_sub = robot.add_subparsers(dest="robot_command", required=True, parser_class=_Parser)
    show = robot_sub.add_parser("show", help="print the robot description in use")
    show.add_argument("--robot", default=None, help="robot description TOML (default: built-in)")
    show.add_argument("--json", action="store_true", help="print as the JSON object plan.json carries")
    show.set_defaults(func=cmd_robot_show)

    for module_name in ("planner.cli.scene", "planner.cli.plan", "planner.cli.calibrate", "planner.cli.batch"):
        try:
            module = __import__(module_name, fromlist=["register"])
        except ModuleNotFoundError as exc:
            if exc.name != module_name:  # a missing dependency inside the module is a real error
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return int(func(args))
    except _input_errors() as exc:
        if debug:
            raise
        sys.stderr.write(f"tendril: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("tendril: interrupted\n")
        return 130
    except Exception as exc:  # a bug, not bad input: say so in one line, details with --debug
        if debug:
            raise
        sys.stderr.write(f"tendril: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the "
                         "traceback)\n")
        return EXIT_REJECTED


if __name__ == "__main__":
    raise SystemExit(main())
