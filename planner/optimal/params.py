"""Every parameter of the optimal planner in one documented place (tesseract types.h style).

Units: SI (m, rad, s); weights are dimensionless because every cost residual is divided
by its stated scale first, and each term is averaged over the knots, so the objective is
O(1) whatever the knot count.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields
from enum import StrEnum

import numpy as np

# Scale of each configuration component (per section: length, b_x, b_y) for the shape cost,
# the trust region and the IK: 50 mm of length, 0.5 rad of bend count as one unit.
Q_SCALE = np.tile([0.05, 0.5, 0.5], 3)


@dataclass(frozen=True)
class CostWeights:
    """Named cost terms (all least-squares residuals, each divided by its scale).

    * ``tracking``: tip position vs the task's reference, scale ``tracking_scale_m``.
    * ``shape``: configuration vs the reference configuration (keeps the 8-DOF robot from
      wandering when only the 3-D tip is tracked), components scaled by ``q_scale``.
    * ``jerk``: second differences of the strain rates over dt^2 (a motor-jerk proxy),
      scale ``jerk_scale_per_s3``.
    * ``effort``: strain rates, scale ``effort_scale_per_s``.
    * ``clearance``: reward for clearance beyond the safety distance, up to the buffer
      (hinge-squared slack, scale ``clearance_buffer_m``).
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
class SCPParameters:
    """The sequential convex collision loop (TrajOpt SQPParameters, rescaled to our q).

    The trust region is a box |q_k - q_bar_k| <= size * q_scale, so ``initial_trust_box_size``
    is dimensionless (1.0 = one q_scale unit: 50 mm of length, 0.5 rad of bend).
    """

    max_iterations: int = 12
    improve_ratio_threshold: float = 0.25
    min_trust_box_size: float = 1e-4
    min_approx_improve: float = 1e-4
    min_approx_improve_frac: float = 1e-2
    initial_trust_box_size: float = 2.0
    trust_shrink_ratio: float = 0.1
    trust_expand_ratio: float = 1.5
    initial_merit_coeff: float = 10.0
    merit_coeff_increase_ratio: float = 10.0
    max_merit_coeff_increases: int = 5
    contacts_per_knot: int = 2
    d_safe_m: float = 0.008
    d_safe_target_m: float = 0.002
    clearance_buffer_m: float = 0.01
    cnt_tolerance_m: float = 1e-4
    ipopt_max_iter: int = 150
    ipopt_tol: float = 1e-5
    # IPOPT sees the objective times this times the knot count (see OCProblem._build)
    objective_scaling_per_knot: float = 0.01
    # MUMPS inside IPOPT: AMD ordering and no (permuting) scaling. Measured on the standard
    # attach (bench_ocp, 2 cores): loop 0.249 -> 0.193 s at 100 knots, 3.32 -> 2.84 s at 800,
    # same iterations and results; the KKT matrices here are well scaled by construction.
    mumps_pivot_order: int = 0
    mumps_scaling: int = 0
    mumps_permuting_scaling: int = 0


class SCPStatus(StrEnum):
    """How the collision loop ended."""

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration_limit"
    PENALTY_LIMIT = "penalty_limit"
    TRUST_REGION_COLLAPSED = "trust_region_collapsed"
    SOLVER_FAILED = "solver_failed"


@dataclass(frozen=True)
class OptimalOptions:
    """Task and problem options of the optimal planner.

    Circumnutation: the tip sweeps a loop of radius ``amplitude_m`` with period
    ``period_s`` (sense ``direction`` about the entry direction) for ``cycles`` cycles,
    while the growing sections extend by ``growth_per_cycle_m`` per cycle in total. The
    loop is made by bending the ``sections``; ``grow_sections`` extend (shared in
    proportion to their ranges). ``knots`` is the number of knots N + 1.
    ``initial_guess`` is "reference" (the reference shapes), "straight" (straight growth)
    or "heuristic" (the paper's staircase, replayed and resampled).
    """

    knots: int = 200
    sections: tuple[str, ...] = ("tip",)
    grow_sections: tuple[str, ...] = ("middle", "tip")
    move_base: bool = False
    period_s: float = 20.0
    amplitude_m: float = 0.03
    growth_per_cycle_m: float = 0.03
    cycles: float = 2.0
    direction: str = "ccw"
    initial_guess: str = "reference"
    approach_speed_m_per_s: float = 0.004
    hessian: str = "gauss-newton"
    expand: bool = True
    weights: CostWeights = field(default_factory=CostWeights)
    scp: SCPParameters = field(default_factory=SCPParameters)

    @staticmethod
    def add_arguments(group: argparse._ArgumentGroup) -> None:
        group.add_argument("--knots", type=int, default=200, help="optimal: number of knots")
        group.add_argument("--bend-sections", default="tip", help="optimal: sections that bend to make the loop")
        group.add_argument("--grow-sections", default="middle,tip", help="optimal: sections that extend")
        group.add_argument("--period-s", type=float, default=20.0, help="optimal: circumnutation period, s")
        group.add_argument("--amplitude-mm", type=float, default=30.0, help="optimal: tip loop radius, mm")
        group.add_argument("--growth-per-cycle-mm", type=float, default=30.0, help="optimal: growth per cycle, mm")
        group.add_argument("--opt-cycles", type=float, default=2.0, help="optimal: number of cycles")
        group.add_argument("--opt-direction", default="ccw", help="optimal: loop sense, ccw or cw")
        group.add_argument("--initial-guess", default="reference", help="reference, straight or heuristic")
        group.add_argument("--d-safe-mm", type=float, default=8.0, help="optimal: safety distance, mm")
        group.add_argument("--max-scp-iterations", type=int, default=12, help="optimal: collision iterations")
        group.add_argument("--expand", action=argparse.BooleanOptionalAction, default=None,
                           help="optimal: expand the NLP to CasADi SX (about 5 s to build at 200 knots, then "
                                "each solve about 1.7x faster) or keep it an MX graph (builds in about 0.3 s). "
                                "Default: --no-expand for plan and compare (one plan per process), --expand "
                                "for batch (many plans per worker)")

    @classmethod
    def from_args(cls, args: argparse.Namespace, expand_default: bool = True) -> OptimalOptions:
        """Options from the command line; ``expand_default`` applies when neither --expand
        nor --no-expand was given."""
        from planner.core.errors import PlanInputError

        if not 10 <= args.knots <= 5000:
            raise PlanInputError(f"--knots: expected 10 to 5000 knots, got {args.knots}")
        for name in ("period_s", "amplitude_mm", "opt_cycles"):
            v = getattr(args, name)
            if not (math.isfinite(v) and v > 0):
                raise PlanInputError(f"--{name.replace('_', '-')}: expected a positive number, got {v}")
        for name in ("growth_per_cycle_mm", "d_safe_mm"):
            v = getattr(args, name)
            if not (math.isfinite(v) and v >= 0):
                raise PlanInputError(f"--{name.replace('_', '-')}: expected a non-negative number, got {v}")
        if args.max_scp_iterations < 1:
            raise PlanInputError(f"--max-scp-iterations: expected at least 1, got {args.max_scp_iterations}")
        if args.opt_direction not in ("ccw", "cw"):
            raise PlanInputError(f"--opt-direction: expected ccw or cw, got {args.opt_direction!r}")
        if args.initial_guess not in ("reference", "straight", "heuristic"):
            raise PlanInputError("--initial-guess: expected reference, straight or heuristic, "
                                 f"got {args.initial_guess!r}")
        bend = tuple(s for s in args.bend_sections.split(",") if s)
        grow = tuple(s for s in args.grow_sections.split(",") if s)
        for s in bend + grow:
            if s not in ("middle", "tip"):
                raise PlanInputError(f"--bend-sections/--grow-sections: expected middle and/or tip, got {s!r}")
        scp = SCPParameters(max_iterations=args.max_scp_iterations, d_safe_m=args.d_safe_mm * 1e-3)
        return cls(knots=args.knots, sections=bend, grow_sections=grow, period_s=args.period_s,
                   amplitude_m=args.amplitude_mm * 1e-3, growth_per_cycle_m=args.growth_per_cycle_mm * 1e-3,
                   cycles=args.opt_cycles, direction=args.opt_direction, initial_guess=args.initial_guess, scp=scp,
                   expand=expand_default if getattr(args, "expand", None) is None else bool(args.expand))

    def to_json(self) -> dict:
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (CostWeights, SCPParameters)):
                v = {g.name: getattr(v, g.name) for g in fields(v)}
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out
