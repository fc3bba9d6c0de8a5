"""The optimal planner: circumnutation and attachment by trajectory optimisation.

Problem (planner.ocp_problem), collision loop (planner.scp) and task set-up (here) are kept
apart. SI inside; the robot base frame for the OCP, the world frame for collision queries
and outputs.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.contacts import (
    FACING_ANGLE_DEG,
    detect_contacts,
    first_contact,
    hook_feature_distances,
    point_segment_closest,
)
from planner.evaluation import AllowedContacts, prickle_capsules
from planner.heuristic import SECTION_INDEX
from planner.ocp_params import OptimalOptions, SCPStatus
from planner.ocp_problem import TERMINAL_DIRECTION_LEVER_M, OCProblem, Parameters, problem_key
from planner.pipeline import Context, PlanRequest, PlanResult, choose_feature, finish, reach_depth
from planner.references import circumnutation_q, growth_split
from planner.scp import CollisionLinearizer, SCPResult, solve_scp

FACING_TARGET_DEG = FACING_ANGLE_DEG - 5.0  # attach aims inside the contact test's facing cone


def _moving_mask(opt: OptimalOptions) -> np.ndarray:
    moving = np.zeros(9, bool)
    moving[3:] = True
    if opt.move_base:
        moving[1:3] = True
    return moving


# ----------------------------------------------------------------------------- build once
class ProblemCache:
    """Built OCPs, reused by later plans with the same robot, problem options and moving set.

    Everything that changes between plans of one such problem (initial state, reference,
    collision slots, penalty, trust region, terminal target, knot step) is a parameter or a
    bound, so a
    built problem is simply re-solved (rockit's repeated_solve pattern). Least recently used
    problems are dropped beyond ``size``.
    """

    def __init__(self, size: int = 2) -> None:
        self.size = size
        self._items: OrderedDict[tuple, OCProblem] = OrderedDict()
        self.hits = 0
        self.builds = 0

    def get(self, model, opt: OptimalOptions, moving: np.ndarray) -> tuple[OCProblem, bool]:
        """(problem, built now?)."""
        key = (model.robot.sha256(), problem_key(opt), np.asarray(moving, bool).tobytes())
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key], False
        problem = OCProblem(model, opt, moving)
        self.builds += 1
        self._items[key] = problem
        while len(self._items) > self.size:
            self._items.popitem(last=False)
        return problem, True


PROBLEMS = ProblemCache()


# ----------------------------------------------------------------------------- attach set-up
def hook_target(ctx: Context, feature, q_guess: np.ndarray, d_safe_target: float
                ) -> tuple[np.ndarray, int, np.ndarray]:
    """Standoff point (robot frame) for a hook just distal of the bar, and which hook.

    The backbone should pass the bar on the entry-axis side, at the bar radius plus the
    tip's outer radius plus the target safety distance from its axis; the hook, reaching
    the collar radius towards the bar, then sits a little short of the bar axis and
    ``r_bar + 2 mm`` distal of it, facing back onto the bar (within the capture distance).
    Returns (target (3,), hook index, closest bar-axis point (3,)).
    """
    model = ctx.model
    Rt, pos = ctx.rw.rotation.T, ctx.rw.position
    p0 = Rt @ (feature.p0 - pos)
    p1 = Rt @ (feature.p1 - pos)
    # closest point of the bar's centre line to the entry axis (robot z)
    u = np.linspace(0, 1, 2001)[:, None]
    pts = p0 + u * (p1 - p0)
    c = pts[np.argmin(np.linalg.norm(pts[:, :2], axis=1))]
    out = np.array([c[0], c[1], 0.0])
    out = out / np.linalg.norm(out) if np.linalg.norm(out) > 1e-9 else np.array([1.0, 0.0, 0.0])
    r_bar = 0.5 * feature.diameter_m
    tip_r = model.robot.sections[2].outer_radius_m
    # backbone clear of the bar by the target safety distance plus 4 mm for the bend of the
    # tip near its end
    backbone_off = r_bar + tip_r + d_safe_target + 0.004
    P, _ = model.evaluate(model.prickles, q_guess)
    radial = P[0] - model.evaluate(model.tip_pose, q_guess)[0][0][:, None]
    radial[2] = 0.0
    hook = int(np.argmax(out @ radial))
    hook_reach = float(np.linalg.norm(radial[:, hook]))  # how far the hook tip stands off the backbone
    lateral = max(backbone_off - hook_reach, 0.0)
    # distal of the bar axis by enough to face it within FACING_TARGET_DEG (hooks face -z),
    # and no closer than a millimetre outside its surface
    axial = max(lateral / np.tan(np.deg2rad(FACING_TARGET_DEG)), 0.001 + r_bar - lateral if lateral < r_bar else 0.001)
    target = c - out * lateral + np.array([0.0, 0.0, axial])
    return target, hook, c


def standoff_problem(ctx: Context, feature, target: np.ndarray, c_axis: np.ndarray) -> str | None:
    """Why a hook at the standoff point could not engage the bar (None when it can): its tip
    must lie within the capture distance of the bar surface and face it (FACING_ANGLE_DEG),
    given that the backbone must stay clear of the bar."""
    pk = ctx.model.robot.prickles
    v = c_axis - target
    dist = float(np.linalg.norm(v)) - 0.5 * feature.diameter_m
    facing = np.degrees(np.arctan2(np.linalg.norm(v[:2]), -v[2]))  # hooks face proximally (-z)
    if dist > pk.capture_distance_m or facing > FACING_ANGLE_DEG:
        return (f"a {feature.diameter_m * 1e3:.0f} mm bar is too thick for the prickles: with the backbone clear "
                f"of it, the hook tip stays {dist * 1e3:.1f} mm from its surface at {facing:.0f} deg "
                f"(capture {pk.capture_distance_m * 1e3:g} mm within {FACING_ANGLE_DEG:g} deg)")
    return None


def solve_ik(ctx: Context, target: np.ndarray, hook: int, q_seed: np.ndarray, moving: np.ndarray,
             feature=None) -> tuple[np.ndarray, float]:
    """Configuration placing hook ``hook`` near ``target`` (robot frame), near q_seed.

    A small IPOPT problem over the moving components. With ``feature``, the hook must also
    engage it: its tip between 0.5 mm and (capture - 0.5 mm) from the bar surface and facing
    the bar axis within FACING_TARGET_DEG, with its actual direction at that configuration.
    Returns (q, distance from the target in m); the engagement is checked by the caller.
    """
    model = ctx.model
    q = ca.SX.sym("q", 9)
    P, D = model.prickles(q)
    hook_pt, hook_dir = P[:, hook], D[:, hook]
    scale = np.tile([0.05, 0.5, 0.5], 3)
    f = ca.sumsqr((hook_pt - target) / 1e-3) + 1e-3 * ca.sumsqr((q - q_seed) / scale)
    g = [q[3 * j + 1] ** 2 + q[3 * j + 2] ** 2 for j in range(1, 3)]
    bmax = [model.robot.sections[j].bend_max_rad ** 2 for j in range(1, 3)]
    lbg, ubg = [-np.inf] * 2, bmax
    if feature is not None:
        Rt, pos = ctx.rw.rotation.T, ctx.rw.position
        p0 = Rt @ (feature.p0 - pos)
        axis = Rt @ feature.axis
        rel = hook_pt - p0
        to_axis = ca.dot(rel, axis) * axis - rel          # from the hook tip to the bar axis
        d_axis = ca.sqrt(ca.sumsqr(to_axis) + 1e-18)
        r_bar = 0.5 * feature.diameter_m
        cap = model.robot.prickles.capture_distance_m
        g += [d_axis - r_bar, ca.dot(hook_dir, to_axis) / d_axis]
        lbg += [0.0005, np.cos(np.deg2rad(FACING_TARGET_DEG))]
        ubg += [cap - 0.0005, 1.0]
    solver = ca.nlpsol("ik", "ipopt", {"x": q, "f": f, "g": ca.vertcat(*g)},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": 300})
    lo = model.q_lower.copy()
    hi = model.q_upper.copy()
    lo[~moving] = q_seed[~moving]
    hi[~moving] = q_seed[~moving]
    sol = solver(x0=np.clip(q_seed, lo, hi), lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
    q_sol = np.asarray(sol["x"]).ravel()
    miss = float(np.linalg.norm(np.asarray(model.prickles(q_sol)[0])[:, hook] - target))
    return q_sol, miss


# ----------------------------------------------------------------------------- main entry
def plan_optimal(ctx: Context, req: PlanRequest) -> PlanResult:
    opt: OptimalOptions = req.optimal or OptimalOptions()
    t_start = time.perf_counter()
    say = req.progress or (lambda _msg: None)
    model = ctx.model
    moving = _moving_mask(opt)
    q0 = model.q_reference()
    N = opt.knots - 1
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
    grid = _solve_grid(ctx, req, opt, T, q0, q_end, feature, hook, terminal, tol, moving, say)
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
        engage_knot = N
        t, Q = append_engage(ctx, req, t, Q, dt)
        allowed = AllowedContacts([(c, feature.id) for c in prickle_capsules(ctx.rw)], start=engage_knot)
        hw = ctx.rw.to_world(hook_pt)
        attachment = {"feature": feature.id, "point_m": point_segment_closest(hw, feature.p0, feature.p1).tolist(),
                      "prickle": model.prickle_names[hook], "engage_knot": int(engage_knot)}
        contacts = [e for e in contacts if e.knot <= engage_knot]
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
                say) -> Grid:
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
    problem, built = PROBLEMS.get(model, opt, moving)
    t_build = time.perf_counter() - tb if built else 0.0
    tip_ref = model.evaluate(model.tip_pose, Qref)[0]
    wref = np.ones(N + 1)
    if req.task == "attach":
        wref = np.clip(1.0 - smooth_fade(t / T), 0.0, 1.0)
    params = Parameters(q0=q0, ref=tip_ref.T, ref_weight=wref, qref=Qref.T,
                        slots=np.zeros((8, problem.lay.M * (N + 1))), mu=opt.scp.initial_merit_coeff,
                        hook_select=np.eye(problem.H)[hook], target=terminal, target_tol=tol,
                        terminal_active=1.0 if req.task == "attach" else 0.0, dt=dt)
    X0 = initial_guess(ctx, req, opt, Qref, t)
    U0 = problem.controls_from_states(X0, dt)
    lay = problem.lay
    z0 = lay.join(X0, U0, np.zeros((lay.M, N + 1)))
    lin = CollisionLinearizer(problem, ctx.rw, ctx.world, opt.scp, feature.id if feature is not None else None)
    res = solve_scp(problem, lin, params, z0, opt.scp, progress=say)
    return Grid(t, dt, tip_ref, problem, res, t_build)


def smooth_fade(x: np.ndarray) -> np.ndarray:
    """Tracking weight fade over the last 20 % of the approach (0 -> 1)."""
    from planner.references import smoothstep

    return smoothstep((x - 0.8) / 0.2)


def initial_guess(ctx: Context, req: PlanRequest, opt: OptimalOptions, Qref: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(9, N+1) initial states: the reference, a straight growth, or the heuristic replayed."""
    model = ctx.model
    if opt.initial_guess == "reference":
        X = Qref.copy()
    elif opt.initial_guess == "straight":
        X = Qref.copy()
        X[:, [1, 2, 4, 5, 7, 8]] = 0.0
    else:
        from planner.heuristic import heuristic_rows
        from planner.replay import replay_rows

        rows = heuristic_rows(model, req.heuristic)
        tr = replay_rows(ctx.act, rows, req.dt)
        Lh = ctx.act.lengths_from_payout(tr.payout_m)
        Qh = model.evaluate(model.q_from_lengths, Lh)[0]
        # the heuristic in its own time (its motors already respect the rate limits),
        # holding its last pose if the plan is longer
        tt = np.minimum(t, tr.t[-1])
        X = np.column_stack([np.interp(tt, tr.t, Qh[:, i]) for i in range(9)])
        if req.task == "attach":
            # hand over to the reference so the seed ends at the attach configuration
            from planner.references import smoothstep

            w = smoothstep(t / t[-1])[:, None]
            X = (1 - w) * X + w * Qref
    X = inside_limits(model, X)
    X[0] = model.q_reference()
    return X.T.copy()


def inside_limits(model, X: np.ndarray) -> np.ndarray:
    """States (K, 9) clipped into the length limits and scaled inside the bend limits."""
    X = np.clip(X, model.q_lower, model.q_upper)
    for j in range(3):
        bend = np.hypot(X[:, 3 * j + 1], X[:, 3 * j + 2])
        cap = model.robot.sections[j].bend_max_rad * 0.999
        scale = np.where(bend > cap, cap / np.maximum(bend, 1e-300), 1.0)
        X[:, 3 * j + 1] *= scale
        X[:, 3 * j + 2] *= scale
    return X


def append_engage(ctx: Context, req: PlanRequest, t: np.ndarray, Q: np.ndarray, dt: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Engage (and for the opposed design, release) as pure length changes at the motors' rate.

    Ring: the prickle section shortens by ``engage_mm`` (equal change on its three tendons,
    so its bend is kept). Opposed: the middle extends while the tip compresses by the same
    amount (grasp), then the reverse (release). Distal tendons follow (compensated).
    """
    model = ctx.model
    pk = model.robot.prickles
    d = req.engage_mm * 1e-3
    moves: list[np.ndarray] = []
    if pk.design == "ring":
        j = SECTION_INDEX[pk.section]
        step = np.zeros(9)
        step[3 * j] = -d
        moves.append(step)
    else:
        grasp = np.zeros(9)
        grasp[3] = d
        grasp[6] = -d
        moves += [grasp, -grasp]
    v = min(ctx.act.rate_limit / np.abs(ctx.act.counts_per_m)) * 0.8
    q = Q[-1].copy()
    t_list, q_list = [t], [Q]
    t_last = t[-1]
    for mv in moves:
        goal = np.clip(q + mv, model.q_lower, model.q_upper)
        n = max(1, int(np.ceil(np.abs(goal - q).max() / (v * dt))))
        w = np.arange(1, n + 1)[:, None] / n
        seg = q[None, :] + w * (goal - q)[None, :]
        t_list.append(t_last + dt * np.arange(1, n + 1))
        q_list.append(seg)
        t_last = t_list[-1][-1]
        q = goal
    return np.concatenate(t_list), np.vstack(q_list)


def _infeasible(ctx: Context, req: PlanRequest, q0: np.ndarray, message: str, t_start: float, info: dict
                ) -> PlanResult:
    t = np.array([0.0])
    Q = q0[None, :]
    lengths = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    return finish(ctx, req, t, Q, lengths, "infeasible", message, None, [], AllowedContacts(),
                  time.perf_counter() - t_start, extra=info)
