"""Every setting of the optimal planner in one documented place (TrajOpt's types.h style).

Three frozen dataclasses, apart because they act at different times:

* ``TaskSettings``: what to plan (the references and the terminal target). They only change
  parameter values of a built NLP.
* ``ProblemSettings``: what shapes the NLP and the IPOPT instances built from it. This is
  the problem cache key itself: two plans with equal problem settings share one build.
* ``SolverSettings``: the sequential convex collision loop around the NLP (trust region,
  penalties, tolerances, safety distances). They act between solves.

``OptimalOptions`` holds one of each; ``optimal_options`` builds it from the user-facing
flat option names. ``SCPStatus`` and ``SCPResult`` describe how the loop ended.

Units: SI (m, rad, s) unless a field name says otherwise; weights are dimensionless because
every cost residual is divided by its stated scale first, and each term is averaged over
the knots, so the objective is O(1) whatever the knot count (docs/ocp.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from planner.core.errors import PlanInputError

# Scale of each configuration component (per section: length, b_x, b_y) for the shape cost,
# the trust region and the IK: 50 mm of length, 0.5 rad of bend count as one unit.
Q_SCALE = np.tile([0.05, 0.5, 0.5], 3)


# ----------------------------------------------------------------------------- task
@dataclass(frozen=True)
class TaskSettings:
    """What to plan: the circumnutation loop and the attach approach.

    The tip sweeps a loop of radius ``amplitude_m``, widening by
    ``amplitude_growth_per_cycle_m`` per loop, with period ``period_s`` (sense
    ``direction`` about the entry direction) for ``cycles`` cycles, while the
    ``grow_sections`` extend by ``growth_per_cycle_m`` per cycle in total (shared in
    proportion to their ranges). The loop is made by bending the ``bend_sections``.
    """

    bend_sections: tuple[str, ...] = ("tip",)      # sections that bend to make the loop
    grow_sections: tuple[str, ...] = ("middle", "tip")  # sections that extend
    move_base: bool = False                        # the base section may bend too
    period_s: float = 20.0                         # one loop of the tip, s
    amplitude_m: float = 0.03                      # tip loop radius at the start of the loop, m
    # the loop radius widens by this much per loop (linearly in time), m; bounded by the bend limits
    amplitude_growth_per_cycle_m: float = 0.01
    growth_per_cycle_m: float = 0.03               # extension per loop, m (total over the grow sections)
    cycles: float = 2.0                            # loops in a circumnutation
    direction: str = "ccw"                         # loop sense about the entry direction: ccw or cw
    # "reference" (the reference shapes), "straight" (straight growth) or "heuristic" (the
    # paper's staircase, replayed and resampled)
    initial_guess: str = "reference"
    # attach: the growth's peak speed, m/s; sets the approach time when longer than a period
    approach_speed_m_per_s: float = 0.004
    # attach: the engaging hook ends within this distance of its standoff point, m (a hard
    # constraint; the cost pulls it closer)
    terminal_tolerance_m: float = 1e-3


# ----------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class CostWeights:
    """Named cost terms (all least-squares residuals, each divided by its scale).

    * ``tracking``: tip position vs the task's reference, scale ``tracking_scale_m``.
    * ``shape``: configuration vs the reference configuration (keeps the 8-DOF robot from
      wandering when only the 3-D tip is tracked), components scaled by ``Q_SCALE``.
    * ``jerk``: second differences of the strain rates over dt^2 (a motor-jerk proxy),
      scale ``jerk_scale_per_s3``.
    * ``effort``: strain rates, scale ``effort_scale_per_s``.
    * ``clearance``: reward for clearance beyond the safety distance, up to the buffer
      (hinge-squared slack, scale ``ProblemSettings.clearance_buffer_m``).
    * ``terminal``: attach: the prickle hook vs its standoff point, scale ``tracking_scale_m``.
    """

    tracking: float = 1.0
    shape: float = 0.05
    jerk: float = 0.02
    effort: float = 0.002
    clearance: float = 0.2
    terminal: float = 20.0
    tracking_scale_m: float = 0.005
    jerk_scale_per_s3: float = 2e-4
    effort_scale_per_s: float = 0.01


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT options baked into the two built solvers (a cold start and a warm start)."""

    max_iter: int = 150                  # per NLP solve; the SCP loop shrinks the trust box on a failure
    tol: float = 1e-5                    # on the knot-scaled objective (see objective_scaling_per_knot)
    acceptable_tol: float = 1e-4         # a solve this close, acceptable_iter times in a row, counts as solved
    acceptable_iter: int = 5
    linear_solver: str = "mumps"
    # MUMPS inside IPOPT: AMD ordering and no (permuting) scaling. Measured on the standard
    # attach (bench_ocp, 2 cores): loop 0.249 -> 0.193 s at 100 knots, 3.32 -> 2.84 s at 800,
    # same iterations and results; the KKT matrices here are well scaled by construction.
    mumps_pivot_order: int = 0
    mumps_scaling: int = 0
    mumps_permuting_scaling: int = 0
    # IPOPT relaxes bounds by 1e-8 and (3.14) returns the relaxed point; the limit checks are
    # exact, so the result is projected onto the stated bounds
    honor_original_bounds: bool = True
    # the initial guess is consistent (dynamics exact, slacks at their violations), so both
    # solvers start with a small barrier and keep the many slacks near their bounds
    mu_init: float = 1e-5
    cold_bound_push: float = 1e-6        # ipopt.bound_push and bound_frac of the cold solver
    cold_bound_frac: float = 1e-6
    warm_start_push: float = 1e-6        # warm_start_{bound,mult_bound,slack_bound}_push of the warm solver
    # IPOPT's console output (0: none); TENDRIL_IPOPT_PRINT sets it for debugging
    print_level: int = field(default_factory=lambda: int(os.environ.get("TENDRIL_IPOPT_PRINT", "0")))


@dataclass(frozen=True)
class FatropSettings:
    """FATROP's options (``ProblemSettings.solver == "fatrop"``, planner.optimal.fatrop). Its
    tolerance is IPOPT's (``IpoptSettings.tol``, the same knot-scaled objective), so the two
    stop alike; FATROP takes no multipliers, so one solver serves cold and warm starts."""

    max_iter: int = 150
    # the barrier's start: the SCP loop's starts are consistent (see IpoptSettings.mu_init), and
    # without IPOPT's dual warm start a smaller barrier saves the re-solves their first
    # barrier phase (measured, standard attach: warm re-solve 11 -> 5 iterations at 200 knots,
    # 10 -> 5 at 100; 1e-7 and below add iterations to the first solve)
    mu_init: float = 1e-6
    bound_push: float = 1e-6
    bound_frac: float = 1e-6


@dataclass(frozen=True)
class ProblemSettings:
    """Everything that shapes the NLP: the problem cache key (with the robot and the moving set).

    Whatever is not here is a parameter value or a bound of the built NLP, so a field added
    here rebuilds, and one added to the task or the loop never does.
    """

    knots: int = 200                     # knots N + 1 of the horizon (the knot step dt is a parameter)
    # "gauss-newton": the stage-wise Gauss-Newton + cheap-curvature Hessian (planner.optimal.hessian);
    # anything else: CasADi's exact Hessian of the Lagrangian
    hessian: str = "gauss-newton"
    # expand the NLP's objective and constraints to CasADi SX (seconds to build at 200 knots);
    # the MX graph builds in about 0.4 s and, with the stage-wise derivatives
    # (planner.optimal.jacobian, hessian), solves as fast (docs/ocp.md)
    expand: bool = False
    # evaluate the per-knot derivative functions from C compiled once per machine and kept on
    # disk (tendril_model.compiled; interpreted without a C compiler or with TENDRIL_NO_JIT=1)
    compiled: bool = True
    # the NLP solver: "ipopt" (general sparse interior point, MUMPS) or "fatrop" (the same
    # problem lifted stage by stage for FATROP's Riccati-based interior point,
    # planner.optimal.fatrop; needs a C compiler, else IPOPT runs and the plan says why)
    solver: str = "ipopt"
    weights: CostWeights = field(default_factory=CostWeights)
    contacts_per_knot: int = 2           # collision slots per knot and moving section
    # the clearance reward acts on margins up to this far beyond the safety distance, m; the
    # collision query looks this far past it too
    clearance_buffer_m: float = 0.01
    # IPOPT sees the objective times this times the knot count: the cost terms are averaged
    # over the knots, so each variable's gradient shrinks as 1/N while IPOPT's tolerances and
    # barrier are absolute (measured: IPOPT iterations 16/17/21/20 at 100/200/400/800 knots
    # instead of 16/20/22/25)
    objective_scaling_per_knot: float = 0.01
    slack_scale_m: float = 1.0           # the L1 penalty mu multiplies metres of violation, as in TrajOpt
    # the terminal residual compares the engaging hook's facing direction (unit vector) too,
    # weighted as if it sat this far out along the hook: 0.1 rad off counts like 2 mm
    terminal_direction_lever_m: float = 0.02
    # the OCP keeps bends this far inside the limit the checks apply exactly, rad (IPOPT's
    # bound relaxation could otherwise end a hair outside)
    bend_margin_rad: float = 1e-6
    ipopt: IpoptSettings = field(default_factory=IpoptSettings)
    fatrop: FatropSettings = field(default_factory=FatropSettings)


# ----------------------------------------------------------------------------- loop
@dataclass(frozen=True)
class SolverSettings:
    """The sequential convex collision loop (TrajOpt's SQPParameters, rescaled to our q).

    The trust region is a box |q_k - q_bar_k| <= size * Q_SCALE, so the trust box sizes are
    dimensionless (1.0 = one Q_SCALE unit: 50 mm of length, 0.5 rad of bend).
    """

    max_iterations: int = 12             # collision iterations (NLP solves, counting rejected steps)
    improve_ratio_threshold: float = 0.25  # accept a step when actual / predicted merit improvement exceeds this
    min_trust_box_size: float = 1e-4     # below this the loop stops (or raises the penalty)
    min_approx_improve: float = 1e-4     # a predicted improvement below this is convergence
    min_approx_improve_frac: float = 1e-2  # ... or below this fraction of the merit
    initial_trust_box_size: float = 2.0
    max_trust_box_size: float = 4.0      # accepted steps grow the box up to this
    trust_shrink_ratio: float = 0.1      # on a rejected step or a failed solve
    trust_expand_ratio: float = 1.5      # on an accepted step
    # after a penalty increase the box is at least this fraction of the initial one, so the
    # stiffer problem can move again
    trust_reset_fraction: float = 0.1
    initial_merit_coeff: float = 10.0    # L1 penalty mu on the slacks (per metre of violation)
    merit_coeff_increase_ratio: float = 10.0
    max_merit_coeff_increases: int = 5
    # merit changes smaller than this are round-off: a step that predicts and loses no more
    # is accepted (dimensionless, the merit's scale is O(1))
    merit_noise_floor: float = 1e-12
    d_safe_m: float = 0.008              # safety distance to the scene, m
    # safety distance to the attachable features, m (bars, pipes, handrails: the prickles are
    # meant to touch them, so it lies below the 5 mm capture distance; the attach target's
    # standoff is set from it too). The acceptance check holds every method to the same two
    # distances (planner.core.evaluation.ClearanceRule).
    d_safe_attachable_m: float = 0.002
    cnt_tolerance_m: float = 1e-4        # a violation of the safety distance below this is satisfied, m


class SCPStatus(StrEnum):
    """How the collision loop ended."""

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration_limit"
    PENALTY_LIMIT = "penalty_limit"
    TRUST_REGION_COLLAPSED = "trust_region_collapsed"
    SOLVER_FAILED = "solver_failed"


@dataclass
class SCPResult:
    """The loop's best accepted iterate and how it got there (times in s, distances in m)."""

    status: SCPStatus
    z: np.ndarray                        # decision vector (planner.optimal.problem.Layout order)
    iterations: int
    solves: int
    merit: float
    max_violation_m: float
    min_distance_m: float
    time_query_s: float
    time_solve_s: float
    history: list[dict] = field(default_factory=list)
    # the NLP parameters of the best iterate (its contact slots and penalty): what a re-solve
    # from it (planner.optimal.receding) starts from; planner.optimal.problem.Parameters
    params: Any = None


# ----------------------------------------------------------------------------- together
@dataclass(frozen=True)
class OptimalOptions:
    """The optimal planner's settings: the task, the problem (cache key) and the loop."""

    task: TaskSettings = field(default_factory=TaskSettings)
    problem: ProblemSettings = field(default_factory=ProblemSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)

    def to_json(self) -> dict:
        """plan.json ``options``: {"task": {...}, "problem": {..., "weights", "ipopt"}, "solver": {...}}.
        ``solver.d_safe_target_m``, a name of the earlier release (the attach target's safety
        distance, now that of every attachable feature), is kept with the same value."""
        out = _as_json(self)
        out["solver"]["d_safe_target_m"] = self.solver.d_safe_attachable_m
        return out


def _as_json(obj: Any) -> Any:
    if is_dataclass(obj):
        return {f.name: _as_json(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple):
        return list(obj)
    return obj


# ----------------------------------------------------------------------------- from user options
# The command-line flag of each user-facing option, for error messages ("--" + the name with
# dashes unless listed: the heuristic method already owns --cycles and --direction).
_FLAGS = {"cycles": "--loop-cycles", "direction": "--loop-direction"}
_SECTIONS = ("middle", "tip")


def _flag(name: str) -> str:
    return _FLAGS.get(name, "--" + name.replace("_", "-"))


def _number(values: Mapping[str, Any], name: str, default: float, positive: bool, scale: float = 1.0) -> float:
    """values[name] * scale, checked; ``default`` (already in SI) when absent."""
    v = values.get(name)
    if v is None:
        return default
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise PlanInputError(f"{_flag(name)}: expected a number, got {v!r}") from None
    if not (math.isfinite(x) and (x > 0 if positive else x >= 0)):
        kind = "a positive" if positive else "a non-negative"
        raise PlanInputError(f"{_flag(name)}: expected {kind} number, got {v}")
    return x * scale


def _integer(values: Mapping[str, Any], name: str, default: int, lo: int, hi: int | None, expected: str) -> int:
    v = values.get(name)
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise PlanInputError(f"{_flag(name)}: expected {expected}, got {v!r}")
    try:
        n = int(v)
    except ValueError:
        raise PlanInputError(f"{_flag(name)}: expected {expected}, got {v!r}") from None
    if n != float(v) or n < lo or (hi is not None and n > hi):
        raise PlanInputError(f"{_flag(name)}: expected {expected}, got {v}")
    return n


def _choice(values: Mapping[str, Any], name: str, default: str, allowed: tuple[str, ...]) -> str:
    v = values.get(name)
    if v is None:
        return default
    if v not in allowed:
        raise PlanInputError(f"{_flag(name)}: expected {' or '.join(allowed)}, got {v!r}")
    return str(v)


def _sections(values: Mapping[str, Any], name: str, default: tuple[str, ...]) -> tuple[str, ...]:
    v = values.get(name)
    if v is None:
        return default
    items = v.split(",") if isinstance(v, str) else list(v)
    out = tuple(str(s).strip() for s in items if str(s).strip())
    for s in out:
        if s not in _SECTIONS:
            raise PlanInputError(f"--bend-sections/--grow-sections: expected middle and/or tip, got {s!r}")
    return out


SOLVERS = ("ipopt", "fatrop")
OPTION_NAMES = ("knots", "bend_sections", "grow_sections", "period_s", "amplitude_mm", "growth_per_cycle_mm",
                "amplitude_growth_mm", "cycles", "direction", "initial_guess", "d_safe_mm", "d_safe_attachable_mm",
                "max_scp_iterations", "expand", "solver")


def optimal_options(values: Mapping[str, Any]) -> OptimalOptions:
    """The optimal planner's options from the user-facing flat names (``OPTION_NAMES``).

    * ``knots``: number of knots, 10 to 5000.
    * ``bend_sections``, ``grow_sections``: "middle" and/or "tip" (a comma-separated string or
      a sequence); the sections that bend to make the loop / that extend.
    * ``period_s`` (> 0), ``amplitude_mm`` (> 0): loop period and tip loop radius.
    * ``growth_per_cycle_mm`` (>= 0), ``cycles`` (> 0): growth per loop, number of loops.
    * ``amplitude_growth_mm`` (>= 0): widening of the loop radius per loop.
    * ``direction``: "ccw" or "cw"; ``initial_guess``: "reference", "straight" or "heuristic".
    * ``d_safe_mm`` (>= 0): safety distance; ``d_safe_attachable_mm`` (>= 0): the safety distance
      to attachable features; ``max_scp_iterations`` (>= 1): collision iterations.
    * ``expand``: build the NLP as CasADi SX (True) or keep it MX (False).
    * ``solver``: "ipopt" or "fatrop" (ProblemSettings.solver).

    A missing name or None takes the default. Raises PlanInputError naming the option's
    command-line flag for a value out of range, ValueError for an unknown name.
    """
    unknown = sorted(set(values) - set(OPTION_NAMES))
    if unknown:
        raise ValueError(f"unknown optimal-planner options {unknown}; known: {', '.join(OPTION_NAMES)}")
    t, p, s = TaskSettings(), ProblemSettings(), SolverSettings()
    task = TaskSettings(
        bend_sections=_sections(values, "bend_sections", t.bend_sections),
        grow_sections=_sections(values, "grow_sections", t.grow_sections),
        period_s=_number(values, "period_s", t.period_s, positive=True),
        amplitude_m=_number(values, "amplitude_mm", t.amplitude_m, positive=True, scale=1e-3),
        growth_per_cycle_m=_number(values, "growth_per_cycle_mm", t.growth_per_cycle_m, positive=False, scale=1e-3),
        amplitude_growth_per_cycle_m=_number(values, "amplitude_growth_mm", t.amplitude_growth_per_cycle_m,
                                             positive=False, scale=1e-3),
        cycles=_number(values, "cycles", t.cycles, positive=True),
        direction=_choice(values, "direction", t.direction, ("ccw", "cw")),
        initial_guess=_choice(values, "initial_guess", t.initial_guess, ("reference", "straight", "heuristic")))
    expand = values.get("expand")
    problem = ProblemSettings(knots=_integer(values, "knots", p.knots, 10, 5000, "10 to 5000 knots"),
                              expand=p.expand if expand is None else bool(expand),
                              solver=_choice(values, "solver", p.solver, SOLVERS))
    solver = SolverSettings(
        max_iterations=_integer(values, "max_scp_iterations", s.max_iterations, 1, None, "at least 1"),
        d_safe_m=_number(values, "d_safe_mm", s.d_safe_m, positive=False, scale=1e-3),
        d_safe_attachable_m=_number(values, "d_safe_attachable_mm", s.d_safe_attachable_m, positive=False,
                                    scale=1e-3))
    return OptimalOptions(task=task, problem=problem, solver=solver)
