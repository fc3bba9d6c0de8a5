"""The optimal planner: circumnutation and attachment by trajectory optimisation.

Problem (planner.optimal.problem), collision loop (planner.optimal.scp) and task set-up (here) are kept
apart. SI inside; the robot base frame for the OCP, the world frame for collision queries
and outputs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.core.acceptance import finish
from planner.core.attachment import attachment_record
from planner.core.contacts import (
    FACING_ANGLE_DEG,
    detect_contacts,
    first_contact,
    hook_feature_distances,
)
from planner.core.engage import append_engage
from planner.core.evaluation import AllowedContacts, prickle_capsules
from planner.core.plan_types import Context, PlanRequest, PlanResult
from planner.core.targets import choose_feature, reach_depth
from planner.optimal.attach import hook_target, solve_ik, standoff_problem
from planner.optimal.cache import ProblemCache
from planner.optimal.params import OptimalOptions, SCPStatus
from planner.optimal.problem import TERMINAL_DIRECTION_LEVER_M, OCProblem, Parameters
from planner.optimal.references import circumnutation_q, growth_split, smoothstep
from planner.optimal.scp import CollisionLinearizer, SCPResult, solve_scp
from tendril_model import PlanningLimits

# A heuristic seed: (ctx, req) -> (t (K,) s, Q (K, 9)) of the paper's sequence replayed; the
# methods registry hands it in, so this method does not import the other one.
SeedTrajectory = Callable[[Context, PlanRequest], tuple[np.ndarray, np.ndarray]]

def moving_mask(opt: OptimalOptions) -> np.ndarray:
    moving = np.zeros(9, bool)
    moving[3:] = True
    if opt.move_base:
        moving[1:3] = True
    return moving


# ----------------------------------------------------------------------------- main entry
def plan_optimal(ctx: Context, req: PlanRequest, cache: ProblemCache | None = None,
                 heuristic_seed: SeedTrajectory | None = None) -> PlanResult:
    """Plan ``req`` by trajectory optimisation. ``cache`` keeps built problems for later
    plans (a fresh one when None); ``heuristic_seed`` serves ``initial_guess="heuristic"``."""
    opt: OptimalOptions = req.optimal or OptimalOptions()
    cache = cache if cache is not None else ProblemCache()
    t_start = time.perf_counter()
    say = req.progress or (lambda _msg: None)
    model = ctx.model
    moving = moving_mask(opt)
    q0 = model.q_reference()
    feature = None
    target = np.zeros(3)
    D_goal = np.zeros(3)
    hook = 0
    tol = 1e-3
    info: dict = {"options": opt.to_json()}
    if req.task == "attach":
        feature = choose_feature(ctx, req)
        depth = reach_depth(ctx, feature)
        if depth is None:
            return _infeasible(ctx, req, q0, f"feature {feature.id} is beyond the robot's reach from its base pose",
                               t_start, info)
        growth = max(depth - float(model.evaluate(model.tip_pose, q0)[0][0][2]), 0.0)
        # the growth follows a smoothstep, whose peak rate is 1.875 x its mean
        T = max(opt.period_s, 1.875 * growth / opt.approach_speed_m_per_s)
        q_seed = q0.copy()
        for j, g in growth_split(model, ("middle", "tip"), growth).items():
            q_seed[3 * j] = min(model.robot.sections[j].length_max_m, q0[3 * j] + g)
        target, hook, c_axis = hook_target(ctx, feature, q_seed, opt.scp.d_safe_target_m)
        why = standoff_problem(ctx, feature, target, c_axis)
        if why:
            return _infeasible(ctx, req, q0, f"feature {feature.id}: {why}", t_start, info)
        q_end, _ = solve_ik(ctx, target, hook, q_seed, moving, feature)
        # the OCP's terminal target is where the engaging hook ends in that configuration,
        # and the direction it faces there
        P_goal, D_goal = (np.asarray(a)[:, hook] for a in model.prickles(q_end))
        target = P_goal
        P_end, D_end = ctx.rw.prickles(q_end)
        surface, cos_f = hook_feature_distances(P_end[:, hook:hook + 1], D_end[:, hook:hook + 1], feature)
        info["attach"] = {"feature": feature.id, "target_robot_m": target.tolist(), "hook": model.prickle_names[hook],
                          "standoff_surface_m": float(surface[0, 0]), "q_goal": q_end.tolist(), "approach_time_s": T}
        capture = model.robot.prickles.capture_distance_m
        if surface[0, 0] > capture or cos_f[0, 0] < np.cos(np.deg2rad(FACING_ANGLE_DEG)):
            angle = np.degrees(np.arccos(np.clip(cos_f[0, 0], -1, 1)))
            return _infeasible(ctx, req, q0, f"feature {feature.id}: no configuration within the limits puts a "
                               f"prickle within {capture * 1e3:g} mm of it, facing it (best: "
                               f"{surface[0, 0] * 1e3:.1f} mm at {angle:.0f} deg)", t_start, info)
    else:
        T = opt.cycles * opt.period_s
        q_end = None
    terminal = np.concatenate([target, TERMINAL_DIRECTION_LEVER_M * D_goal])
    grid = _solve_grid(ctx, req, opt, T, q0, q_end, feature, hook, terminal, tol, moving, say, cache,
                       heuristic_seed)
    t, tip_ref, problem, res, dt = grid.t, grid.tip_ref, grid.problem, grid.result, grid.dt
    t_build = grid.t_build
    lay = problem.lay
    X, U, _ = lay.split(res.z)
    Q = X.T.copy()
    info["scp"] = {"status": res.status.value, "iterations": res.iterations, "solves": res.solves,
                   "merit": res.merit, "max_violation_m": res.max_violation_m,
                   "time_build_s": t_build, "time_query_s": res.time_query_s, "time_solve_s": res.time_solve_s,
                   "history": res.history}
    status, message = "ok", ""
    if res.status != SCPStatus.CONVERGED and res.max_violation_m > opt.scp.cnt_tolerance_m:
        status = "infeasible"
        message = (f"collision loop ended ({res.status.value}) with clearance {res.max_violation_m * 1e3:.2f} mm short "
                   "of the safety distance")
    elif res.status == SCPStatus.SOLVER_FAILED:
        status, message = "failed", "the NLP solver failed at every trust-region size"
    solve_time = time.perf_counter() - t_start
    attachment = None
    contacts = []
    allowed = AllowedContacts()
    if req.task == "attach":
        hook_pt = model.evaluate(model.prickles, Q[-1])[0][0][:, hook]
        miss = float(np.linalg.norm(hook_pt - target))
        info["attach"]["terminal_miss_m"] = miss
        P, D = ctx.rw.prickles(Q)
        contacts = detect_contacts(t, P, D, [feature], model.prickle_names, model.robot.prickles.capture_distance_m)
        if first_contact(contacts) is None and status == "ok":
            status = "infeasible"
            message = (f"the prickle did not reach feature {feature.id} within the capture distance "
                       f"(miss {miss * 1e3:.1f} mm)")
        eng = append_engage(ctx, req, t, Q, dt, feature)
        t, Q = eng.t, eng.Q
        allowed = AllowedContacts([(c, feature.id) for c in prickle_capsules(ctx.rw)], start=eng.engage_start)
        attachment = attachment_record(ctx, feature, eng)
        attachment["approach_prickle"] = model.prickle_names[hook]
        contacts = [e for e in contacts if e.knot <= eng.engage_start]
    lengths = model.evaluate(model.tendon_lengths, Q)[0]
    ref_world = ctx.rw.to_world(tip_ref)
    if len(t) > len(ref_world):
        ref_world = np.vstack([ref_world, np.repeat(ref_world[-1:], len(t) - len(ref_world), axis=0)])
    result = finish(ctx, req, t, Q, lengths, status, message, attachment, contacts, allowed, solve_time,
                    reference_tip=ref_world, extra=info)
    if req.task == "circumnutate":
        err = np.linalg.norm(result.tip - ref_world, axis=1)
        result.metrics["tracking_rms_m"] = float(np.sqrt(np.mean(err**2)))
        result.metrics["tracking_max_m"] = float(err.max())
    say(f"{result.status}: {res.iterations} collision iterations, {res.solves} solves, "
        f"solver {res.time_solve_s:.2f} s, queries {res.time_query_s:.2f} s")
    return result


@dataclass
class Grid:
    """One knot grid's solve: times (s), tip reference (robot frame, m), problem, SCP result."""

    t: np.ndarray
    dt: float
    tip_ref: np.ndarray
    problem: OCProblem
    result: SCPResult
    t_build: float


def _solve_grid(ctx: Context, req: PlanRequest, opt: OptimalOptions, T: float, q0: np.ndarray,
                q_end: np.ndarray | None, feature, hook: int, terminal: np.ndarray, tol: float, moving: np.ndarray,
                say, cache: ProblemCache, heuristic_seed: SeedTrajectory | None) -> Grid:
    """Build (or reuse) the OCP for ``opt.knots`` knots over [0, T] s and run the collision loop."""
    model = ctx.model
    N = opt.knots - 1
    t = np.linspace(0.0, T, N + 1)
    if req.task == "attach":
        Qref = circumnutation_q(model, opt, t, q0, q_end, envelope="bell")
    else:
        Qref = circumnutation_q(model, opt, t, q0)
    dt = float(t[1] - t[0])
    say(f"building the OCP: {opt.knots} knots, dt {dt:.3f} s, {opt.scp.contacts_per_knot} collision slots per knot")
    tb = time.perf_counter()
    problem, built = cache.get(model, opt, moving)
    t_build = time.perf_counter() - tb if built else 0.0
    tip_ref = model.evaluate(model.tip_pose, Qref)[0]
    wref = np.ones(N + 1)
    if req.task == "attach":
        wref = np.clip(1.0 - smooth_fade(t / T), 0.0, 1.0)
    params = Parameters(q0=q0, ref=tip_ref.T, ref_weight=wref, qref=Qref.T,
                        slots=np.zeros((8, problem.lay.M * (N + 1))), mu=opt.scp.initial_merit_coeff,
                        hook_select=np.eye(problem.H)[hook], target=terminal, target_tol=tol,
                        terminal_active=1.0 if req.task == "attach" else 0.0, dt=dt)
    X0 = initial_guess(ctx, req, opt, Qref, t, heuristic_seed)
    U0 = problem.controls_from_states(X0, dt)
    lay = problem.lay
    z0 = lay.join(X0, U0, np.zeros((lay.M, N + 1)))
    lin = CollisionLinearizer(problem, ctx.rw, ctx.world, opt.scp, feature.id if feature is not None else None)
    res = solve_scp(problem, lin, params, z0, opt.scp, progress=say)
    return Grid(t, dt, tip_ref, problem, res, t_build)


def smooth_fade(x: np.ndarray) -> np.ndarray:
    """Tracking weight fade over the last 20 % of the approach (0 -> 1)."""
    return smoothstep((x - 0.8) / 0.2)


def initial_guess(ctx: Context, req: PlanRequest, opt: OptimalOptions, Qref: np.ndarray, t: np.ndarray,
                  heuristic_seed: SeedTrajectory | None = None) -> np.ndarray:
    """(9, N+1) initial states: the reference, a straight growth, or the heuristic replayed."""
    model = ctx.model
    if opt.initial_guess == "reference":
        X = Qref.copy()
    elif opt.initial_guess == "straight":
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


def _infeasible(ctx: Context, req: PlanRequest, q0: np.ndarray, message: str, t_start: float, info: dict
                ) -> PlanResult:
    t = np.array([0.0])
    Q = q0[None, :]
    lengths = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    return finish(ctx, req, t, Q, lengths, "infeasible", message, None, [], AllowedContacts(),
                  time.perf_counter() - t_start, extra=info)
