"""The one place that maps planned shapes to commanded tendon lengths and back (issue 16).

Planning stays in shape space; which model turns shapes into the lengths the motors command,
and counts back into the shape the robot takes, is decided here, from the robot file's
``[statics] model``:

* ``"kinematic"``: lengths are the path lengths of the shape (``TendrilModel.tendon_lengths``)
  and a length vector fixes the shape (``q_from_lengths``). No tensions.
* ``"statics"`` (docs/statics.md): a shape is held by the commanded lengths of the exact
  inverse ``StaticsModel.commanded_lengths`` (per knot, closed form); it is reachable only when
  every middle and tip tendon pulls (tension > 0) and no tendon exceeds ``tension_max_n``.
  Lengths give the shape of the energy minimum (``equilibrium_state``, NumPy batch Newton),
  warm-started from a neighbouring solve when one is given.

SI: lengths (K, 9) m and tensions (K, 9) N, both in tendon order (section-major: base 0-2,
middle 3-5, tip 6-8); shapes (K, 9) m and rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tendril_model import TendrilModel
from tendril_model.statics import StaticsModel

if TYPE_CHECKING:
    from planner.core.plan_types import Context

#: A converged equilibrium has max |dV/dx| below this (N or N m); the Newton stops at 1e-10.
RESIDUAL_TOL = 1e-8
#: Messages listed per kind of problem before the rest are counted.
MAX_MESSAGES = 3


@dataclass
class Shapes:
    """Shapes for commanded lengths: ``Q`` (K, 9); ``tension_n`` (K, 9, N, tendon order) and
    ``x`` (K, 8, the solver's unknowns, a warm start for neighbours) for a statics robot, else
    None; ``problems``: equilibria that did not converge."""

    Q: np.ndarray
    tension_n: np.ndarray | None = None
    x: np.ndarray | None = None
    problems: list[str] = field(default_factory=list)


def tendon_name(model: TendrilModel, i: int) -> str:
    """'tendon 4 (middle, motor 4)': a tendon by its index, section and motor."""
    section = model.robot.sections[i // 3].name
    return f"tendon {i} ({section}, motor {model.robot.motor_of_tendon()[i]})"


def _at(t: np.ndarray | None, k: int) -> str:
    return f"knot {k}" if t is None else f"t = {t[k]:.3f} s (knot {k})"


def _listed(messages: list[str], what: str) -> list[str]:
    if len(messages) <= MAX_MESSAGES:
        return messages
    return [*messages[:MAX_MESSAGES], f"{len(messages) - MAX_MESSAGES} more {what}"]


def reach_problems(model: TendrilModel, sm: StaticsModel, T: np.ndarray, t: np.ndarray | None = None) -> list[str]:
    """Why shapes whose holding tensions are ``T`` (K, 9, N) are not reachable: per tendon, the
    first knot where a middle or tip tendon would have to push (T <= 0) and the first above
    ``tension_max_n``, each with its worst value. Empty when every shape is reachable."""
    out: list[str] = []
    for i in range(3, T.shape[1]):                      # the base's pretension keeps it >= base_pretension_n
        bad = np.nonzero(T[:, i] <= 0.0)[0]
        if len(bad):
            w = int(bad[np.argmin(T[bad, i])])
            out.append(f"not reachable by the statics model: {tendon_name(model, i)} would have to push at "
                       f"{_at(t, int(bad[0]))} ({T[bad[0], i]:.3g} N; worst {T[w, i]:.3g} N at {_at(t, w)}); "
                       "tendons only pull")
    for i in range(T.shape[1]):
        bad = np.nonzero(T[:, i] > sm.tension_max_n)[0]
        if len(bad):
            w = int(bad[np.argmax(T[bad, i])])
            out.append(f"not reachable by the statics model: {tendon_name(model, i)} would need "
                       f"{T[bad[0], i]:.3g} N at {_at(t, int(bad[0]))} (worst {T[w, i]:.3g} N at {_at(t, w)}), "
                       f"above tension_max_n {sm.tension_max_n:g} N")
    return out


def lengths_for_shapes(ctx: Context, Q: np.ndarray, t: np.ndarray | None = None,
                       kinematic_lengths: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None, list[str]]:
    """Commanded tendon lengths (K, 9, m) that make the robot take the shapes ``Q`` (K, 9), the
    tensions that hold them (N, statics only, else None) and why some are not reachable
    (empty when all are; ``t`` (K,) s names the knots in messages).

    ``kinematic_lengths``: lengths a method already commands directly (the heuristic's
    pay-outs); a kinematic robot uses them as they are, a statics robot ignores them.
    """
    model, sm = ctx.model, ctx.statics
    if sm is None:
        if kinematic_lengths is not None:
            return kinematic_lengths, None, []
        return model.evaluate(model.tendon_lengths, Q)[0], None, []
    L, T = model.evaluate(sm.commanded_lengths, Q)
    return L, T, reach_problems(model, sm, T, t)


def shapes_for_lengths(ctx: Context, lengths: np.ndarray, x0: np.ndarray | None = None,
                       t: np.ndarray | None = None) -> Shapes:
    """The shapes the robot takes for commanded lengths (K, 9, m): kinematic ``q_from_lengths``,
    or the statics equilibrium warm-started from ``x0`` (K, 8; default the kinematic
    solution). ``t`` (K,) s names the rows in messages."""
    model, sm = ctx.model, ctx.statics
    if sm is None:
        return Shapes(model.evaluate_fast(model.q_from_lengths, lengths)[0])
    Q, T, res, x = sm.equilibrium_state(lengths, x0)
    bad = np.nonzero(~(res < RESIDUAL_TOL))[0]
    problems = [f"statics equilibrium did not converge at {_at(t, int(k))}: residual {res[k]:.3g}" for k in bad]
    return Shapes(Q, T, x, _listed(problems, "rows"))
