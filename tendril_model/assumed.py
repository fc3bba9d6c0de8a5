"""Which values of a robot description are ASSUMED (not from the paper).

The robot TOML is the source: a value whose trailing comment starts with ``ASSUMED``
(``bend_max_deg = 90.0  # ASSUMED: no value in the sources``) is assumed. The marks are read
with tomlkit, which keeps comments; keys are dotted paths, sections by name
(``sections.middle.bend_max_deg``, ``motors.counts_per_mm``).

Imports nothing of ours (tendril_model.description imports this module to list a robot).
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import tomlkit
from tomlkit.container import Container
from tomlkit.items import AoT, Table

MARK = "ASSUMED"


def assumed_in_text(text: str) -> dict[str, str]:
    """Dotted key path -> its ASSUMED note (the comment without ``#``), from robot TOML text."""
    out: dict[str, str] = {}
    _walk(tomlkit.parse(text), [], out)
    return out


def _walk(container: Container, path: list[str], out: dict[str, str]) -> None:
    for key, item in container.body:
        if key is None:
            continue
        if isinstance(item, AoT):
            for i, table in enumerate(item.body):
                _walk(table.value, [*path, key.key, str(table.get("name", i))], out)
        elif isinstance(item, Table):
            _walk(item.value, [*path, key.key], out)
        else:
            note = item.trivia.comment.lstrip("#").strip()
            if note.startswith(MARK):
                out[".".join([*path, key.key])] = note


def assumed_values(robot: Any) -> dict[str, str] | None:
    """The ASSUMED marks of ``robot`` (a RobotDescription): from its robot file when that still
    holds the same description, else the built-in default's when ``robot`` is the built-in
    default (e.g. as carried in plan.json), else None (unknown: no file with its comments)."""
    default = resources.files("tendril_model").joinpath("data/default_robot.toml").read_text()
    for text in (_source_text(robot), default):
        if text is not None and _same_robot(text, robot):
            return assumed_in_text(text)
    return None


def _source_text(robot: Any) -> str | None:
    path = Path(robot.source)
    if robot.source.startswith("builtin:") or not path.is_file():
        return None
    try:
        return path.read_text()
    except OSError:
        return None


def _same_robot(text: str, robot: Any) -> bool:
    """Whether ``text`` holds ``robot``'s description (its document, less the ``format`` and
    ``units`` keys the loader fills in)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return False
    skip = ("format", "units")
    return {k: v for k, v in doc.items() if k not in skip} == {k: v for k, v in robot.document.items()
                                                                 if k not in skip}
