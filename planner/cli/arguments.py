"""argparse from the option schema (planner.options): the flags, their ``--help`` lines
(every default with its unit), the deprecated spellings, and back from a parsed namespace
to option values. Imports nothing heavy (``tendril --help`` must stay fast)."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterable, Sequence
from typing import Any

from planner.options import (
    OPTIONS,
    OUTPUT_OPTIONS,
    Option,
    deprecated_names,
    find_option,
    parse_value,
    parse_values,
    read_options_file,
    resolve,
)

GROUP_TITLES = {"scene": "scene and robot", "plan": "plan", "heuristic": "heuristic method",
                "optimal": "optimal method", "compare": "comparison (compare, batch)", "output": "output files"}
_SPELLED = "_option_spellings"  # namespace attribute: option name -> the flag as typed


class _SchemaAction(argparse.Action):
    """Store the value as typed (planner.options parses and checks it) and the spelling used."""

    def __init__(self, option_strings, dest, schema: Option, **kwargs):
        self.schema = schema
        nargs = 0 if schema.kind in ("flag", "switch") else None
        super().__init__(option_strings, dest, nargs=nargs, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if self.schema.kind == "flag":
            values = True
        elif self.schema.kind == "switch":
            values = not option_string.startswith("--no-")
        elif self.schema.kind == "append":
            values = [*getattr(namespace, self.dest, []), values]
        setattr(namespace, self.dest, values)
        spelled = dict(getattr(namespace, _SPELLED, {}))  # copied: argparse shares defaults between parses
        spelled[self.dest] = option_string
        setattr(namespace, _SPELLED, spelled)


def _flags(opt: Option) -> list[str]:
    return [opt.flag, "--no-" + opt.flag[2:]] if opt.kind == "switch" else [opt.flag]


def add_options(parser: argparse.ArgumentParser, names: Iterable[str] | None = None,
                exclude: Sequence[str] = (), schema: Sequence[Option] = OPTIONS) -> None:
    """Add the schema's options (all, or ``names``, minus ``exclude``) in titled groups;
    ``schema``: the plan options (default) or :data:`~planner.options.OUTPUT_OPTIONS`."""
    wanted = [o for o in schema if (names is None or o.name in names) and o.name not in exclude]
    groups: dict[str, argparse._ArgumentGroup] = {}
    for opt in wanted:
        group = groups.get(opt.group) or groups.setdefault(opt.group,
                                                           parser.add_argument_group(GROUP_TITLES[opt.group]))
        was = f"; was {', '.join(opt.aliases)}" if opt.aliases else ""
        metavar = {} if opt.kind in ("flag", "switch") else {"metavar": opt.shown_as}
        group.add_argument(*_flags(opt), dest=opt.name, action=_SchemaAction, schema=opt, **metavar,
                           help=f"{opt.help} ({opt.default_help()}{was})".replace("%", "%%"))
        for alias in opt.aliases:
            group.add_argument(alias, dest=opt.name, action=_SchemaAction, schema=opt, help=argparse.SUPPRESS)


def add_options_file(parser: argparse.ArgumentParser) -> None:
    """``--options FILE``: a TOML file of plan options, below the command line, above the defaults."""
    parser.add_argument("--options", default=None, metavar="FILE.toml",
                        help="plan options from a TOML file (name = value, the names of these flags); the "
                        "command line overrides it (default: none)")


def given_values(args: argparse.Namespace) -> dict[str, Any]:
    """The schema options given on the command line, parsed (errors name the flag as typed)."""
    raw = {o.name: getattr(args, o.name) for o in OPTIONS if hasattr(args, o.name)}
    spelled = getattr(args, _SPELLED, {})
    labels = {name: _label(spelled.get(name)) for name in raw}
    return parse_values(raw, {k: v for k, v in labels.items() if v})


def output_values(args: argparse.Namespace) -> dict[str, Any]:
    """The output options (:data:`~planner.options.OUTPUT_OPTIONS`): given, parsed, else defaults."""
    spelled = getattr(args, _SPELLED, {})
    return {o.name: parse_value(o, getattr(args, o.name), spelled.get(o.name)) if hasattr(args, o.name)
            else o.default for o in OUTPUT_OPTIONS}


def _label(spelling: str | None) -> str | None:
    if spelling is None:
        return None
    try:
        opt, note = find_option(spelling)
    except KeyError:  # --no-X of a switch
        return spelling
    return f"{spelling} (deprecated: use {opt.flag})" if note else spelling


def option_values(args: argparse.Namespace) -> dict[str, Any]:
    """Every option's value: the command line, then ``--options FILE``, then the defaults."""
    cli = given_values(args)
    file = read_options_file(args.options) if getattr(args, "options", None) else {}
    return resolve(cli, file)


def deprecation_lines(args: argparse.Namespace) -> list[str]:
    """One line per deprecated flag spelling the command line used."""
    return deprecated_names(getattr(args, _SPELLED, {}).values())


# A value such as "-1.1,0.3875,0.3" starts with "-": argparse takes it for an option (it only
# knows plain negative numbers), so "--base-pose -1.1,..." would fail with "expected one
# argument". Joined into "--base-pose=-1.1,..." it is unambiguous.
_NEGATIVE_VALUE = re.compile(r"-\.?\d")
_VALUE_FLAGS = frozenset(f for o in OPTIONS if o.kind in ("value", "append") for f in (o.flag, *o.aliases))


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``[..., FLAG, "-1.1,0.3,0.3", ...]`` -> ``[..., "FLAG=-1.1,0.3,0.3", ...]`` for the
    value options; arguments after ``--`` are left alone."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--":
            return out + list(argv[i:])
        if arg in _VALUE_FLAGS and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{arg}={argv[i + 1]}")
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def warn_line(text: str) -> None:
    """A ``tendril: warning: ...`` line on stderr."""
    sys.stderr.write(f"tendril: warning: {text}\n")
