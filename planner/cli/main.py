"""The ``tendril`` command line (contract: docs/interfaces.md).

Exit codes: 0 success; 1 the job ran but its result is not acceptable; 2 bad input or
usage, reported as one line on stderr (a traceback only with ``--debug``). Warnings are
one ``tendril: warning: ...`` line each.

Parsing imports no solver, mesh or plotting library: each command module imports those
when its command runs, so ``tendril --help`` and a bad flag answer at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
import warnings
from collections.abc import Callable, Sequence

from planner.cli import batch, calibrate, compare, plan, robot, scene, schedule, simulate, verify
from planner.cli.arguments import join_negative_values
from planner.cli.startup import STARTUP, process_age_s
from planner.core.errors import PlanInputError

EXIT_OK, EXIT_REJECTED, EXIT_BAD_INPUT = 0, 1, 2
COMMANDS = (robot, scene, plan, compare, verify, schedule, simulate, calibrate, batch)


class _HelpFormatter(argparse.HelpFormatter):
    """Help lines wrapped between words only: a flag such as --no-expand stays whole."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(text, width, break_on_hyphens=False)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit code 2."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"tendril: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (``args.func(args)`` runs the chosen one)."""
    parser = _Parser(prog="tendril", description="Motion planner for tendon-driven continuum tendril robots.",
                     epilog="Start with: tendril plan --scene builtin:iss-rack --task attach --out out/attach "
                     "(then open out/attach/report.html). `tendril COMMAND --help` lists a command's options.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--version", action="version", version=f"tendril {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in COMMANDS:
        command.register(sub)
    return parser


def _version() -> str:
    """The installed package's version (``tendril-planner``), or "unknown" outside an install."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tendril-planner")
    except PackageNotFoundError:
        return "unknown"


def _input_errors() -> tuple[type[BaseException], ...]:
    """The bad-input exceptions (exit 2). Those of scenes and tendril_model are looked up only
    when their module is loaded: only then can one have been raised, and importing them would
    load the mesh and solver libraries."""
    errors: list[type[BaseException]] = [PlanInputError]
    for module, name in (("scenes.errors", "SceneInputError"), ("tendril_model.errors", "RobotInputError")):
        if module in sys.modules:
            errors.append(getattr(sys.modules[module], name))
    return tuple(errors)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    sys.stderr.write(f"tendril: warning: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    STARTUP["startup_s"] = process_age_s()
    argv = join_negative_values(list(sys.argv[1:] if argv is None else argv))
    debug = "--debug" in argv
    if not [a for a in argv if a != "--debug"]:  # bare `tendril`: the usage and the commands, not an error
        build_parser().print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return int(func(args))
    except KeyboardInterrupt:
        sys.stderr.write("tendril: interrupted\n")
        return 130
    except BrokenPipeError:  # the reader went away (e.g. `| head`): nothing more to say
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - the interpreter flushes it at exit
        return EXIT_OK
    except Exception as exc:
        if debug:
            raise
        if isinstance(exc, _input_errors()):
            sys.stderr.write(f"tendril: error: {exc}\n")
            return EXIT_BAD_INPUT
        # a bug, not bad input: say so in one line, details with --debug
        sys.stderr.write(f"tendril: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the "
                         "traceback)\n")
        return EXIT_REJECTED


if __name__ == "__main__":
    raise SystemExit(main())
