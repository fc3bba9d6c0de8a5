"""The optimal planner: circumnutation and attachment by trajectory optimisation.

Problem (planner.optimal.problem), collision loop (planner.optimal.scp) and task set-up (here) are kept
apart. A plan runs in three steps: the goal (attach: feature, standoff, IK; circumnutation:
the horizon), the solve on one knot grid, and the result (attachment, engage motion,
evaluation). SI inside; the robot base frame for the OCP, the world frame for collision
queries and outputs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core.acceptance import finish
from planner.core.attachment import attachment_record
from planner.core.contacts import (
    FACING_ANGLE_DEG,
    detect_contacts,
    first_contact,
    hook_feature_distances,
)
from planner.core.cycles import add_sweep_metrics, period_bounds
from planner.core.engage import append_engage
from planner.core.evaluation import AllowedContacts, ClearanceRule, SafetyDistances, prickle_capsules
from planner.core.plan_types import Context, PlanRequest, PlanResult
from planner.core.schedule import check_knot_step
from planner.core.targets import choose_feature, reach_depth
from planner.optimal.attach import hook_target, solve_ik, standoff_problem
from planner.optimal.cache import ProblemCache
from planner.optimal.params import OptimalOptions, SCPResult, SCPStatus, TaskSettings
from planner.optimal.problem import SLOT_WIDTH, OCProblem, Parameters
from planner.optimal.references import circumnutation_q, growth_split, nominal_cycle_radii, smoothstep
from planner.optimal.scp import CollisionLinearizer, solve_scp
from tendril_model import PlanningLimits
from tendril_model.compiled import TOTAL_COMPILE_S

# A heuristic seed: (ctx, req) -> (t (K,) s, Q (K, 9)) of the paper's sequence replayed; the
# methods registry hands it in, so this method does not import the other one.
SeedTrajectory = Callable[[Context, PlanRequest], tuple[np.ndarray, np.ndarray]]

def moving_mask(task: TaskSettings) -> np.ndarray:
    """(9,) which configuration components the plan may change: middle and tip, and the
    base's bend with ``move_base``."""
    moving = np.zeros(9, bool)
    moving[3:] = True
    if task.move_base:
        moving[1:3] = True
    return moving


@dataclass
class Goal:
    """Where the plan goes over [0, T] s. Attach: the feature, the engaging hook, the IK end
    configuration and the terminal target (robot frame: hook point, m, and lever * hook
    direction); circumnutation: none of them (a zero target, inactive)."""

    T: float
    q_end: np.ndarray | None = None
    feature: Any = None
    hook: int = 0
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    terminal: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass
class Grid:
    """One knot grid's solve: times (s), tip reference (robot frame, m), problem, SCP result."""

    t: np.ndarray
    dt: float
    tip_ref: np.ndarray
    problem: OCProblem
    result: SCPResult
    t_build: float


class SolveClock:
    """Wall-clock seconds since it was made, less the C compilation done meanwhile (the
    OCP's and the robot model's lazily compiled functions, tendril_model.compiled): a plan's
    ``solve_time_s``, which the one-off builds would otherwise swamp."""

    def __init__(self) -> None:
        self.start, self.compiled = time.perf_counter(), TOTAL_COMPILE_S[0]

    def elapsed(self) -> float:
        return time.perf_counter() - self.start - (TOTAL_COMPILE_S[0] - self.compiled)


# ----------------------------------------------------------------------------- main entry
def plan_optimal(ctx: Context, req: PlanRequest, cache: ProblemCache | None = None,
                 heuristic_seed: SeedTrajectory | None = None) -> PlanResult:
    """Plan ``req`` by trajectory optimisation. ``cache`` keeps built problems for later
    plans (a fresh one when None); ``heuristic_seed`` serves ``initial_guess="heuristic"``."""
    opt: OptimalOptions = req.optimal or OptimalOptions()
    cache = cache if cache is not None else ProblemCache()
    t_start = SolveClock()
    say = req.progress or (lambda _msg: None)
    q0 = ctx.model.q_reference()
    info: dict = {"options": opt.to_json()}
    if req.task == "attach":
        goal = attach_goal(ctx, req, opt, q0, info)
        if isinstance(goal, str):
            return _infeasible(ctx, req, q0, goal, t_start, info)
    else:
        goal = Goal(T=opt.task.cycles * opt.task.period_s)
    grid = _solve_grid(ctx, req, opt, goal, q0, say, cache, heuristic_seed)
    return _result(ctx, req, opt, goal, grid, info, t_start, say)


# ----------------------------------------------------------------------------- step 1: the goal
def attach_goal(ctx: Context, req: PlanRequest, opt: OptimalOptions, q0: np.ndarray, info: dict) -> Goal | str:
    """The attach goal (and ``info["attach"]``), or why the feature cannot be attached."""
    model, task = ctx.model, opt.task
    feature = choose_feature(ctx, req)
    depth = reach_depth(ctx, feature)
    if depth is None:
        return f"feature {feature.id} is beyond the robot's reach from its base pose"
    growth = max(depth - float(model.evaluate(model.tip_pose, q0)[0][0][2]), 0.0)
    # the growth follows a smoothstep, whose peak rate is 1.875 x its mean
    T = max(task.period_s, 1.875 * growth / task.approach_speed_m_per_s)
    q_seed = q0.copy()
    for j, g in growth_split(model, ("middle", "tip"), growth).items():
        q_seed[3 * j] = min(model.robot.sections[j].length_max_m, q0[3 * j] + g)
    target, hook, c_axis = hook_target(ctx, feature, q_seed, opt.solver.d_safe_attachable_m)
    why = standoff_problem(ctx, feature, target, c_axis)
    if why:
        return f"feature {feature.id}: {why}"
    q_end, _ = solve_ik(ctx, target, hook, q_seed, moving_mask(task), feature)
    # the distal tendons pay out every proximal section's growth too: the approach must give
    # the end configuration's total growth time (an engaging hook short of the tip, as the
    # opposed design's middle set, needs more than the depth estimate)
    T = max(T, 1.875 * float(np.sum(np.abs(q_end[0::3] - q0[0::3]))) / task.approach_speed_m_per_s)
    check_knot_step(list(model.robot.motors.rate_limit_counts_per_s), T, opt.problem.knots,
                    f"the approach to {feature.id} takes {T:.1f} s")
    # the OCP's terminal target is where the engaging hook ends in that configuration,
    # and the direction it faces there
    P_goal, D_goal = (np.asarray(a)[:, hook] for a in model.prickles(q_end))
    P_end, D_end = ctx.rw.prickles(q_end)
    surface, cos_f = hook_feature_distances(P_end[:, hook:hook + 1], D_end[:, hook:hook + 1], feature)
    info["attach"] = {"feature": feature.id, "target_robot_m": P_goal.tolist(), "hook": model.prickle_names[hook],
                      "standoff_surface_m": float(surface[0, 0]), "q_goal": q_end.tolist(), "approach_time_s": T}
    capture = model.robot.prickles.capture_distance_m
    if surface[0, 0] > capture or cos_f[0, 0] < np.cos(np.deg2rad(FACING_ANGLE_DEG)):
        angle = np.degrees(np.arccos(np.clip(cos_f[0, 0], -1, 1)))
        return (f"feature {feature.id}: no configuration within the limits puts a prickle within "
                f"{capture * 1e3:g} mm of it, facing it (best: {surface[0, 0] * 1e3:.1f} mm at {angle:.0f} deg)")
    terminal = np.concatenate([P_goal, opt.problem.terminal_direction_lever_m * D_goal])
    return Goal(T=T, q_end=q_end, feature=feature, hook=hook, target=P_goal, terminal=terminal)


# ----------------------------------------------------------------------------- step 2: the solve
def _solve_grid(ctx: Context, req: PlanRequest, opt: OptimalOptions, goal: Goal, q0: np.ndarray, say,
                cache: ProblemCache, heuristic_seed: SeedTrajectory | None) -> Grid:
    """Build (or reuse) the OCP for ``opt.problem.knots`` knots over [0, T] s and run the collision loop."""
    model, attach = ctx.model, req.task == "attach"
    N = opt.problem.knots - 1
    t = np.linspace(0.0, goal.T, N + 1)
    if attach:
        Qref = circumnutation_q(model, opt.task, t, q0, goal.q_end, envelope="bell")
    else:
        Qref = circumnutation_q(model, opt.task, t, q0)
    dt = float(t[1] - t[0])
    say(f"building the OCP: {opt.problem.knots} knots, dt {dt:.3f} s, "
        f"{opt.problem.contacts_per_knot} collision slots per knot")
    tb = time.perf_counter()
    problem, built = cache.get(model, opt.problem, moving_mask(opt.task))
    t_build = time.perf_counter() - tb if built else 0.0
    tip_ref = model.evaluate(model.tip_pose, Qref)[0]
    wref = np.clip(1.0 - smooth_fade(t / goal.T), 0.0, 1.0) if attach else np.ones(N + 1)
    params = Parameters(q0=q0, ref=tip_ref.T, ref_weight=wref, qref=Qref.T,
                        slots=np.zeros((SLOT_WIDTH, problem.lay.M * (N + 1))), mu=opt.solver.initial_merit_coeff,
                        hook_select=np.eye(problem.H)[goal.hook], target=goal.terminal,
                        target_tol=opt.task.terminal_tolerance_m, terminal_active=1.0 if attach else 0.0, dt=dt)
    X0 = initial_guess(ctx, req, opt.task, Qref, t, heuristic_seed)
    U0 = problem.controls_from_states(X0, dt)
    lay = problem.lay
    z0 = lay.join(X0, U0, np.zeros((lay.M, N + 1)))
    # the attachable features (the attach target among them) at their own safety distance:
    # the same rule the acceptance check applies
    rule = ClearanceRule.for_features(SafetyDistances(opt.solver.d_safe_m, opt.solver.d_safe_attachable_m),
                                      ctx.features)
    # and the acceptance rule's k-sigma part (docs/margins.md) at each contact's capsule
    lin = CollisionLinearizer(problem, ctx.rw, ctx.world, opt.solver, rule.overrides(), ctx.clearance_rule)
    res = solve_scp(problem, lin, params, z0, opt.solver, progress=say)
    return Grid(t, dt, tip_ref, problem, res, t_build)


# ----------------------------------------------------------------------------- step 3: the result
def _loop_outcome(res: SCPResult, cnt_tolerance_m: float) -> tuple[str, str]:
    """(status, message) of the plan from how the collision loop ended."""
    if res.status == SCPStatus.SOLVER_FAILED:  # the solver's failure, whatever the clearance it left
        short = (f"; the last iterate is {res.max_violation_m * 1e3:.2f} mm short of the safety distance"
                 if res.max_violation_m > cnt_tolerance_m else "")
        return "failed", f"solver failure: the NLP solver failed at every trust-region size{short}"
    if res.status != SCPStatus.CONVERGED and res.max_violation_m > cnt_tolerance_m:
        return "infeasible", (f"collision loop ended ({res.status.value}) with clearance "
                               f"{res.max_violation_m * 1e3:.2f} mm short of the safety distance")
    return "ok", ""


def _result(ctx: Context, req: PlanRequest, opt: OptimalOptions, goal: Goal, grid: Grid, info: dict,
            t_start: SolveClock, say) -> PlanResult:
    """Evaluate the solved grid (for attach: contacts, the engage motion) into the plan result."""
    res = grid.result
    X, _, _ = grid.problem.lay.split(res.z)
    t, Q = grid.t, X.T.copy()
    info["scp"] = {"status": res.status.value, "iterations": res.iterations, "solves": res.solves,
                   "merit": res.merit, "max_violation_m": res.max_violation_m,
                   "time_build_s": grid.t_build, "time_query_s": res.time_query_s, "time_solve_s": res.time_solve_s,
                   "history": res.history}
    info["scp"]["solver"] = grid.problem.solver_name
    if grid.problem.solver_note:
        info["scp"]["solver_note"] = grid.problem.solver_note
    stage = grid.problem.stage_problem
    reports = [grid.problem.compile_report, stage.compile_report if stage is not None else None]
    compile_s = sum(r.compile_s for r in reports if r is not None and r.status == "compiled")
    if grid.t_build and compile_s:
        # the C builds (stage functions once per machine, FATROP's NLP once per problem and knot
        # count; tendril_model.compiled), reported apart
        info.setdefault("timing", {})["compile_s"] = compile_s
    status, message = _loop_outcome(res, opt.solver.cnt_tolerance_m)
    # the solve alone: without the one-off C builds (timing.compile_s) and the symbolic build of a
    # problem that was not cached yet (details.scp.time_build_s, which includes the compilation)
    solve_time = t_start.elapsed() - max(grid.t_build - compile_s, 0.0)
    attachment, contacts, allowed = None, [], AllowedContacts()
    if req.task == "attach":
        t, Q, status, message, attachment, contacts, allowed = _attach_outcome(ctx, req, goal, grid, Q, status,
                                                                               message, info)
    else:
        # circumnutation: every prickle contact with any attachable feature (time to contact)
        P, D = ctx.rw.prickles(Q)
        contacts = detect_contacts(t, P, D, ctx.features, ctx.model.prickle_names,
                                   ctx.model.robot.prickles.capture_distance_m)
    info["loop"] = {"nominal_cycle_sweep_radius_m": nominal_cycle_radii(opt.task),
                    "amplitude_growth_per_cycle_m": opt.task.amplitude_growth_per_cycle_m}
    ref_world = ctx.rw.to_world(grid.tip_ref)
    if len(t) > len(ref_world):
        ref_world = np.vstack([ref_world, np.repeat(ref_world[-1:], len(t) - len(ref_world), axis=0)])
    result = finish(ctx, req, t, Q, None, status, message, attachment, contacts, allowed, solve_time,
                    reference_tip=ref_world, extra=info)
    if req.task == "circumnutate":
        err = np.linalg.norm(result.tip - ref_world, axis=1)
        result.metrics["tracking_rms_m"] = float(np.sqrt(np.mean(err**2)))
        result.metrics["tracking_max_m"] = float(err.max())
    t_loop = float(grid.t[-1])  # the loop's horizon (an attach plan's engage motion follows it)
    add_sweep_metrics(result.metrics, result.t, result.tip, ctx.rw.entry_direction,
                      period_bounds(opt.task.period_s, t_loop), t_loop)
    if req.task == "circumnutate":
        _report_shortfall(result, opt, say)
    say(f"{result.status}: {res.iterations} collision iterations, {res.solves} solves, "
        f"solver {res.time_solve_s:.2f} s, queries {res.time_query_s:.2f} s")
    return result


# A loop that reaches less than this fraction of what was asked is reported as a shortfall.
ACHIEVED_FRACTION = 0.9


def _report_shortfall(result: PlanResult, opt: OptimalOptions, say) -> None:
    """Record the requested and achieved loop size (last loop's sweep radius, m) and growth
    (the growing sections' total extension, m) in ``details.achieved``; a shortfall becomes a
    warning in the message (the status stays what the acceptance made it: a smaller loop is
    still a safe one)."""
    m, task = result.metrics, opt.task
    requested = {"sweep_radius_m": (nominal_cycle_radii(task) or [task.amplitude_m])[-1],
                 "growth_m": task.growth_per_cycle_m * task.cycles}
    achieved = {"sweep_radius_m": (m.get("cycle_sweep_radius_m") or [m.get("sweep_radius_m") or 0.0])[-1],
                "growth_m": float(np.sum(result.Q[-1, 0::3] - result.Q[0, 0::3]))}
    result.extra["achieved"] = {k: {"requested": requested[k], "achieved": achieved[k]} for k in requested}
    short = [f"{k.removesuffix('_m').replace('_', ' ')} {achieved[k] * 1e3:.1f} mm of the {requested[k] * 1e3:.1f} mm "
             "asked" for k in requested if requested[k] > 0 and achieved[k] < ACHIEVED_FRACTION * requested[k]]
    if short:
        warning = "warning: the loop fell short (bend limits or clearance): " + ", ".join(short)
        result.message = "; ".join(x for x in (result.message, warning) if x)
        say(warning)


def _attach_outcome(ctx: Context, req: PlanRequest, goal: Goal, grid: Grid, Q: np.ndarray, status: str,
                    message: str, info: dict) -> tuple:
    """The hook's contacts up to the end of the approach, the engage motion appended, and the
    attachment record: (t, Q, status, message, attachment, contacts, allowed)."""
    model, feature, hook = ctx.model, goal.feature, goal.hook
    t = grid.t
    hook_pt = model.evaluate(model.prickles, Q[-1])[0][0][:, hook]
    miss = float(np.linalg.norm(hook_pt - goal.target))
    info["attach"]["terminal_miss_m"] = miss
    P, D = ctx.rw.prickles(Q)
    contacts = detect_contacts(t, P, D, [feature], model.prickle_names, model.robot.prickles.capture_distance_m)
    if first_contact(contacts) is None and status == "ok":
        status = "infeasible"
        message = (f"the prickle did not reach feature {feature.id} within the capture distance "
                   f"(miss {miss * 1e3:.1f} mm)")
    eng = append_engage(ctx, req, t, Q, grid.dt, feature)
    allowed = AllowedContacts([(c, feature.id) for c in prickle_capsules(ctx.rw)], start=eng.engage_start)
    attachment = attachment_record(ctx, feature, eng)
    attachment["approach_prickle"] = model.prickle_names[hook]
    contacts = [e for e in contacts if e.knot <= eng.engage_start]
    return eng.t, eng.Q, status, message, attachment, contacts, allowed


def smooth_fade(x: np.ndarray) -> np.ndarray:
    """Tracking weight fade over the last 20 % of the approach (0 -> 1)."""
    return smoothstep((x - 0.8) / 0.2)


def initial_guess(ctx: Context, req: PlanRequest, task: TaskSettings, Qref: np.ndarray, t: np.ndarray,
                  heuristic_seed: SeedTrajectory | None = None) -> np.ndarray:
    """(9, N+1) initial states: the reference, a straight growth, or the heuristic replayed."""
    model = ctx.model
    if task.initial_guess == "reference":
        X = Qref.copy()
    elif task.initial_guess == "straight":
        X = Qref.copy()
        X[:, [1, 2, 4, 5, 7, 8]] = 0.0
    else:
        if heuristic_seed is None:
            raise ValueError("initial_guess='heuristic' needs the heuristic seed (plan through planner.methods)")
        th, Qh = heuristic_seed(ctx, req)
        # the heuristic in its own time (its motors already respect the rate limits),
        # holding its last pose if the plan is longer
        tt = np.minimum(t, th[-1])
        X = np.column_stack([np.interp(tt, th, Qh[:, i]) for i in range(9)])
        if req.task == "attach":
            # hand over to the reference so the seed ends at the attach configuration
            w = smoothstep(t / t[-1])[:, None]
            X = (1 - w) * X + w * Qref
    X = inside_limits(ctx.act.planning_limits, X)
    X[0] = model.q_reference()
    return X.T.copy()


def inside_limits(limits: PlanningLimits, X: np.ndarray) -> np.ndarray:
    """States (K, 9) clipped into the planning length limits and scaled inside the bend limits."""
    X = np.clip(X, limits.q_lower, limits.q_upper)
    for j in range(3):
        bend = np.hypot(X[:, 3 * j + 1], X[:, 3 * j + 2])
        cap = limits.bend_max_rad[j] * 0.999
        scale = np.where(bend > cap, cap / np.maximum(bend, 1e-300), 1.0)
        X[:, 3 * j + 1] *= scale
        X[:, 3 * j + 2] *= scale
    return X


def _infeasible(ctx: Context, req: PlanRequest, q0: np.ndarray, message: str, t_start: SolveClock, info: dict
                ) -> PlanResult:
    t = np.array([0.0])
    Q = q0[None, :]
    return finish(ctx, req, t, Q, None, "infeasible", message, None, [], AllowedContacts(),
                  t_start.elapsed(), extra=info)
