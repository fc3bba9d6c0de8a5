"""Shared fixtures: the default model, robot-document helpers, and the synthetic report plans."""

from __future__ import annotations

import copy
import importlib.util
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from tendril_model import TendrilModel, load_default_robot, parse_robot
from tendril_model.description import default_robot_text


@pytest.fixture(scope="session")
def model() -> TendrilModel:
    return TendrilModel(load_default_robot())


@pytest.fixture()
def default_doc() -> dict[str, Any]:
    """A fresh, mutable copy of the default robot document (mm, deg)."""
    return copy.deepcopy(tomllib.loads(default_robot_text()))


@pytest.fixture(scope="session")
def make_model() -> Callable[[Callable[[dict[str, Any]], None]], TendrilModel]:
    """Build a model from the default document after applying ``edit`` to it."""

    def build(edit: Callable[[dict[str, Any]], None]) -> TendrilModel:
        doc = tomllib.loads(default_robot_text())
        edit(doc)
        return TendrilModel(parse_robot(doc, source="<test>"))

    return build


def random_q(m: TendrilModel, rng: np.random.Generator, n: int, bend_scale: float = 1.0) -> np.ndarray:
    """(n, 9) configurations inside the limits: s in [min, max], |b| <= bend_scale * bend max."""
    Q = np.empty((n, 9))
    for j in range(3):
        Q[:, 3 * j] = rng.uniform(m.q_lower[3 * j], m.q_upper[3 * j], n)
        mag = m.bend_max[j] * bend_scale * np.sqrt(rng.uniform(0, 1, n))
        ang = rng.uniform(-np.pi, np.pi, n)
        Q[:, 3 * j + 1] = mag * np.cos(ang)
        Q[:, 3 * j + 2] = mag * np.sin(ang)
    return Q


@pytest.fixture(scope="session")
def report_synth() -> ModuleType:
    """tests/test_report_synth.py (synthetic plans from the real model), loaded by path so it
    does not depend on how pytest puts the tests folder on sys.path."""
    name = "_tendril_report_synth"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("test_report_synth.py"))
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]
