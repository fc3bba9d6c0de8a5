"""Count-aware rounding: commanded tendon lengths to whole encoder counts (issue 16).

Rounding every motor to its nearest count moves the backbone by up to about a millimetre
(half a count, 13 um of tendon at 38.2 counts/mm, bends the base by 2 mrad). This module
chooses, per knot, among the integer count vectors next to the exact counts (per motor the
two neighbouring integers, floor and ceil; one when the exact count is an integer) the one
whose shape is closest to the planned shape, subject to every limit:

* **Objective.** The backbone deviation of a knot: the largest distance (m) between a
  backbone sample of the shape the counts command (planner/core/shape_map.py:
  ``shapes_for_lengths``, kinematic or statics) and the same sample of the planned shape
  (``RobotInWorld.backbone``, world frame; distances are frame-independent).
* **Search.** Each motor's step to its other neighbour moves the backbone, the shape and the
  tensions by a secant: kinematic, that shape solved (exact); statics, one Newton step from
  nearest rounding's equilibrium (the implicit-function response). The deviation of a
  combination is the sum of its motors' secants, so the squared deviation of each backbone
  sample is a quadratic in the 0/1 choices and all 2^9 = 512 combinations of a knot are scored
  jointly by one matrix product per chunk of knots (no per-knot Python loop); the limits are
  scored the same way at the knots where some combination could reach one. The statics model
  couples every motor to every section, so the joint search is needed there; in the kinematic
  model a section's shape depends only on its own and proximal tendons, which the secants
  reproduce exactly (a distal motor's secant is 0 on proximal samples). The best ``REFINE``
  combinations of each knot are then solved exactly, and one replaces nearest rounding only
  when its exact deviation is smaller by more than ``IMPROVEMENT_M`` and it keeps every limit
  at least as well as nearest.
* **Limits, kept.** A candidate is admissible only when, exactly, each section's limit excess
  (length below ``length_min - stop tolerance`` or above ``length_max``, bend above
  ``bend_max``, each beyond acceptance's 1e-9 tolerance; planner/core/evaluation.py) and each
  tendon's excess above ``tension_max_n`` (statics) is no larger than nearest rounding's, and
  its counts are inside the motors' position limits. Candidates inside every limit rank
  before candidates outside, so when any floor/ceil candidate keeps every shape limit, the
  chosen counts do. Between rows, a step that moves some motor faster than its rate limit
  (and faster than nearest rounding moves it) puts both of its rows back to nearest
  rounding, repeated until no such step is left: nearest rounding is always admissible, so
  **the rule never makes a limit worse than nearest rounding**. The acceptance check
  (planner/core/acceptance.py: ``accept_schedule``) stays the judge of the schedule as
  written, between rows too.
* **Deterministic.** Ties go to fewer changed motors, then to the lower-numbered motors; the
  same input gives the same counts.

Units SI (m, rad, s, N); lengths (K, 9) in tendon order, counts (K, 9) in motor order.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from itertools import product
from typing import TYPE_CHECKING

import numpy as np

from planner.core.evaluation import LIMIT_TOLERANCE, section_excess
from planner.core.schedule import Schedule, format_time, outside_position_limits, rate_breaks
from planner.core.shape_map import RESIDUAL_TOL, Shapes, shapes_for_lengths
from tendril_model import round_counts

if TYPE_CHECKING:
    from planner.core.plan_types import Context

#: Combinations (per knot) whose shapes are solved exactly after the linear scoring.
REFINE = 2
#: A candidate replaces nearest rounding only when its exact backbone deviation is smaller by
#: more than this (m): far below the solvers' agreement, so it only settles ties.
IMPROVEMENT_M = 1e-9
#: Knots scored per matrix product (bounds the memory: knots x 45 x 512 doubles).
CHUNK = 16


def stop_tolerance(ctx: Context) -> float | None:
    """How far (m) a statics robot's section may sit below its minimum length, None for a
    kinematic robot. The minimum length is the spring stack's solid length: the statics model
    holds a shape planned on it with the stop just touching, and its stop is a stiff contact
    (``solid_stiffness_n_per_mm``), so rounding the commanded lengths to whole counts can press
    it in by a fraction of a count (the zero-reference row sits there). Allowed: half a count
    of tendon length at the finest motor, the rounding itself."""
    if ctx.statics is None:
        return None
    return 0.5 / float(np.min(np.abs(ctx.act.counts_per_m)))


def _combinations() -> np.ndarray:
    """(512, 9) 0/1: which motors take their other neighbour; fewest changes first, then
    lexicographic with motor 0 most significant (row 0 is nearest rounding)."""
    rows = np.array(list(product((0, 1), repeat=9)), dtype=np.int64)
    order = np.lexsort((-(rows * (2 ** np.arange(8, -1, -1))).sum(axis=1), rows.sum(axis=1)))
    return rows[order]


COMBINATIONS = _combinations()
#: (512, 45) the scoring features of each combination: c_m (9), then c_m c_n for m < n (36).
_IU = np.triu_indices(9, 1)
PHI = np.concatenate([COMBINATIONS, COMBINATIONS[:, _IU[0]] * COMBINATIONS[:, _IU[1]]], axis=1).astype(float)


def limit_excess(ctx: Context, Q: np.ndarray, tension_n: np.ndarray | None = None, axis: int = -1) -> np.ndarray:
    """How far (m or rad, >= 0) shapes Q (..., 9) are beyond each section's limits, by the
    one shape-limit rule of acceptance (``planner.core.evaluation.section_excess``, its
    tolerances and, statics, the solid-stop tolerance included): (..., 3) the largest of
    length-below, length-above and bend-above per section; with ``tension_n`` (..., 9, N)
    also (..., 9) the excess above ``tension_max_n``, concatenated to (..., 12). Zero means
    within the limit as acceptance checks it; NaN stays NaN (never admissible). ``axis``:
    the axis of Q (and of ``tension_n``) that holds the 9 values, and of the result."""
    length, bend = section_excess(ctx.model, Q, LIMIT_TOLERANCE, stop_tolerance(ctx), axis=axis)
    out = [np.maximum(np.maximum(e, b), 0.0) for e, b in zip(length, bend, strict=True)]
    ex = np.stack(out, axis=axis)
    if tension_n is not None:
        ex = np.concatenate([ex, np.maximum(tension_n - ctx.model.robot.statics.tension_max_n, 0.0)], axis=axis)
    return ex


def _near_limits(ctx: Context, base: Shapes, dQ: np.ndarray, dT: np.ndarray | None, ex_near: np.ndarray
                 ) -> np.ndarray:
    """Indices of the knots where some floor/ceil combination could change a limit's verdict:
    nearest rounding is beyond a limit, or its margin to one (m, rad, N) is within the sum of
    the motors' secants (``dQ`` (K, 9, 9), ``dT`` (K, 9, 9)) of that limit's quantity."""
    close = (ex_near > 0.0).any(axis=1)
    length, bend = section_excess(ctx.model, base.Q, LIMIT_TOLERANCE, stop_tolerance(ctx))
    for j in range(len(ctx.model.robot.sections)):
        reach_s = np.abs(dQ[:, 3 * j]).sum(axis=1)
        reach_b = np.hypot(dQ[:, 3 * j + 1], dQ[:, 3 * j + 2]).sum(axis=1)
        close |= -length[j] <= reach_s
        close |= -bend[j] <= reach_b
    if dT is not None:
        close |= (ctx.model.robot.statics.tension_max_n - base.tension_n <= np.abs(dT).sum(axis=2)).any(axis=1)
    return np.nonzero(close)[0]


@dataclass
class CountRounding:
    """The counts chosen for K knots and what they do. ``counts`` and ``nearest`` (K, 9,
    int64, motor order): the chosen and the nearest-rounded encoder targets; ``error_m`` and
    ``nearest_error_m`` (K,): the backbone deviation (m, largest over the backbone samples)
    of each one's shape from the planned shape; ``shapes``: the chosen counts' shapes
    (planner/core/shape_map.py), ``reverted`` (K,) bool: knots put back to nearest rounding
    by the rate-limit pass."""

    counts: np.ndarray
    nearest: np.ndarray
    error_m: np.ndarray
    nearest_error_m: np.ndarray
    shapes: Shapes
    reverted: np.ndarray


#: Plain Newton steps (no line search) from a statics warm start before a row's residual is
#: checked; rows still above the shape map's tolerance are solved by the damped solver.
NEWTON_STEPS = 2


def _stack_shapes(ctx: Context, counts: np.ndarray, x0: np.ndarray | None) -> Shapes:
    """Shapes for a (N, 9) stack of count rows; ``x0`` a statics warm start (N, 8) or None.

    Statics with a warm start a fraction of a count away: NEWTON_STEPS full Newton steps, then
    the damped solve of ``shapes_for_lengths`` for any row whose max |dV/dx| is still at or
    above ``shape_map.RESIDUAL_TOL`` (the same convergence test)."""
    L = ctx.act.lengths_from_counts(counts)
    sm = ctx.statics
    if sm is None or x0 is None:
        return shapes_for_lengths(ctx, L, x0)
    m = sm.model
    x = np.array(x0, dtype=float)
    for _ in range(NEWTON_STEPS):
        g, H = m.evaluate(sm.gradient, x, L, sm.params)[0], m.evaluate(sm.hessian, x, L, sm.params)[0]
        x -= np.linalg.solve(H, g[:, :, None])[:, :, 0]
    res = np.abs(m.evaluate(sm.gradient, x, L, sm.params)[0]).max(axis=1)
    q_g = np.column_stack([np.full(len(L), sm.s_base), x])
    Q = m.evaluate(sm.effective, q_g)[0]
    T = m.evaluate(sm.tensions_generic, q_g, L, sm.params)[0]
    bad = np.nonzero(~(res < RESIDUAL_TOL))[0]
    problems: list[str] = []
    if len(bad):
        redo = shapes_for_lengths(ctx, L[bad], x0[bad])
        Q[bad], T[bad], x[bad], problems = redo.Q, redo.tension_n, redo.x, redo.problems
    return Shapes(Q, T, x, problems)


def _deviation(ctx: Context, Q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(N,) largest backbone-sample distance (m) of shapes Q (N, 9) from ``reference`` (N, 16, 3)."""
    return np.linalg.norm(ctx.rw.backbone(Q) - reference, axis=-1).max(axis=1)


@dataclass
class _Secants:
    """Each motor's step to its other neighbour, per knot: the shape change ``dQ`` (K, 9
    shape, 9 motors), the statics unknowns' and tensions' changes ``dx`` (K, 8, 9) and ``dT``
    (K, 9, 9) (None kinematic), the bumped shapes ``Qs`` (9, K, 9) and the backbone changes
    ``dP`` (K, 45, 9, m; the fixed origin left out)."""

    dQ: np.ndarray
    dx: np.ndarray | None
    dT: np.ndarray | None
    Qs: np.ndarray
    dP: np.ndarray


def _secants(ctx: Context, base: Shapes, near: np.ndarray, other: np.ndarray, step: np.ndarray) -> _Secants:
    """One secant per motor: the shape change of moving motor m alone to its other
    neighbour; kinematic exactly (q_from_lengths), statics to first order by the
    implicit-function Jacobian at nearest rounding's equilibrium."""
    act, sm = ctx.act, ctx.statics
    K = len(near)
    dl = step / act.counts_per_m[None, :]                                   # (K, 9 motors), m
    tom = act.tendon_of_motor
    dx = dT = None
    if sm is None:
        bumped = np.repeat(near[None], 9, axis=0)                          # (9, K, 9)
        bumped[np.arange(9), :, np.arange(9)] = other.T
        Qs = _stack_shapes(ctx, bumped.reshape(9 * K, 9), None).Q.reshape(9, K, 9)
        dQ = (Qs - base.Q[None]).transpose(1, 2, 0)
    else:
        dx, dQ, dT = _statics_secants(sm, base.x, act.lengths_from_counts(near), dl[:, np.argsort(tom)])
        dx, dQ, dT = dx[:, :, tom], dQ[:, :, tom], dT[:, :, tom]         # last axis: motors
        Qs = (base.Q[:, :, None] + dQ).transpose(2, 0, 1)
    P0 = ctx.rw.backbone(base.Q)[:, 1:]                                   # (K, 15, 3): the origin is fixed
    dP = (ctx.rw.backbone(Qs.reshape(9 * K, 9))[:, 1:].reshape(9, K, -1) - P0.reshape(1, K, -1)).transpose(1, 2, 0)
    return _Secants(dQ, dx, dT, Qs, dP)


def _scores(ctx: Context, base: Shapes, sec: _Secants, ref: np.ndarray) -> np.ndarray:
    """(K, 512) the linear score of every combination: the largest squared backbone-sample
    deviation (m^2) from the planned backbone ``ref`` (K, 16, 3) with the secants summed.
    For the 0/1 choice vector c, |d0 + D c|^2 = |d0|^2 + sum_m (2 d0.D_m + D_m.D_m) c_m +
    sum_{m<n} 2 D_m.D_n c_m c_n, linear in the features PHI (c_m and c_m c_n), so one matrix
    product scores all 512."""
    K = len(base.Q)
    P0 = ctx.rw.backbone(base.Q)[:, 1:]
    d0p = (P0 - ref[:, 1:]).reshape(K, -1, 3)
    Dp = sec.dP.reshape(K, d0p.shape[1], 3, 9)
    G = np.einsum("kpcm,kpcn->kpmn", Dp, Dp)
    iu = np.triu_indices(9, 1)
    W = np.concatenate([2 * np.einsum("kpc,kpcm->kpm", d0p, Dp) + np.einsum("kpmm->kpm", G),
                        2 * G[:, :, iu[0], iu[1]]], axis=2)                 # (K, 15, 45)
    c0 = (d0p ** 2).sum(axis=2)                                             # (K, 15)
    score = np.empty((K, len(COMBINATIONS)))
    for a in range(0, K, CHUNK):
        b = min(K, a + CHUNK)
        score[a:b] = (c0[a:b, :, None] + W[a:b] @ PHI.T).max(axis=1)
    return score


def _ranking(ctx: Context, base: Shapes, sec: _Secants, score: np.ndarray, avail: np.ndarray,
             ex_near: np.ndarray) -> np.ndarray:
    """(K, REFINE) the best combinations of each knot: only motors with another neighbour,
    no limit worse than nearest rounding (scored only at the knots where some combination
    could reach a limit), inside every limit first, then the smaller score."""
    C = COMBINATIONS.astype(float).T                                       # (9, 512)
    ok = ((~avail).astype(float) @ C) == 0
    inside = np.ones_like(ok)
    need = _near_limits(ctx, base, sec.dQ, sec.dT, ex_near)
    for a in range(0, len(need), CHUNK):
        rows = need[a:a + CHUNK]
        qc = base.Q[rows, :, None] + sec.dQ[rows] @ C                       # (k, 9, 512)
        tc = None if sec.dT is None else base.tension_n[rows, :, None] + sec.dT[rows] @ C
        exc = limit_excess(ctx, qc, tc, axis=1)                             # (k, 3 or 12, 512)
        ok[rows] &= (exc <= ex_near[rows, :, None] + 1e-12).all(axis=1)
        inside[rows] = (exc <= 0.0).all(axis=1)
    rank = np.where(ok, score + np.where(inside, 0.0, 1e6), np.inf)          # inside every limit first
    return np.argsort(rank, axis=1, kind="stable")[:, :REFINE]


@dataclass
class _Refined:
    """The exact evaluation of the ranked candidates: ``cand`` (K, R, 9) counts, their shapes
    ``shapes`` (R*K rows), the pick per knot ``r`` (K,), whether it replaces nearest ``pick``
    (K,) and its deviation ``e`` (K,, m; meaningful where picked)."""

    cand: np.ndarray
    shapes: Shapes
    r: np.ndarray
    pick: np.ndarray
    e: np.ndarray


def _refine(ctx: Context, near: np.ndarray, step: np.ndarray, top: np.ndarray, base: Shapes, sec: _Secants,
            ref: np.ndarray, e_near: np.ndarray, ex_near: np.ndarray) -> _Refined:
    """Solve the best few combinations exactly and pick, per knot, one that keeps every limit
    at least as well as nearest and is inside every limit when nearest is not, else deviates
    less by more than IMPROVEMENT_M (nearest itself, combination 0, is skipped)."""
    K = len(near)
    cand = near[:, None, :] + COMBINATIONS[top] * step[:, None, :]          # (K, R, 9)
    flat = cand.transpose(1, 0, 2).reshape(REFINE * K, 9)
    x0 = None
    if sec.dx is not None:    # warm start: nearest's equilibrium moved by the motors' responses
        x0 = (base.x[:, None, :] + np.einsum("kim,krm->kri", sec.dx, COMBINATIONS[top].astype(float)))
        x0 = x0.transpose(1, 0, 2).reshape(REFINE * K, -1)
    ex = _stack_shapes(ctx, flat, x0)
    e_c = _deviation(ctx, ex.Q, np.tile(ref, (REFINE, 1, 1))).reshape(REFINE, K)
    exc_c = limit_excess(ctx, ex.Q, ex.tension_n).reshape(REFINE, K, -1)
    good = (exc_c <= ex_near[None] + 1e-12).all(axis=2) & (top.T != 0)
    inside_c = (exc_c <= 0.0).all(axis=2)
    inside_n = (ex_near <= 0.0).all(axis=1)
    # preference: inside every limit (when nearest is not), then the smaller deviation
    gains = e_c < e_near[None] - IMPROVEMENT_M
    better = good & ((inside_c & ~inside_n[None]) | ((inside_c == inside_n[None]) & gains))
    key = np.where(better, e_c - np.where(inside_c & ~inside_n[None], 1e6, 0.0), np.inf)
    r = np.argmin(key, axis=0)
    pick = np.isfinite(key[r, np.arange(K)])
    return _Refined(cand, ex, r, pick, e_c[r, np.arange(K)])


def _assemble(base: Shapes, ex: Shapes, sel: np.ndarray, pick: np.ndarray) -> Shapes:
    """Nearest rounding's shapes with the picked knots' exact shapes (rows ``sel`` of ``ex``)."""
    Qc = base.Q.copy()
    Tc = None if base.tension_n is None else base.tension_n.copy()
    xc = None if base.x is None else base.x.copy()
    Qc[pick] = ex.Q[sel[pick]]
    if Tc is not None:
        Tc[pick] = ex.tension_n[sel[pick]]
        xc[pick] = ex.x[sel[pick]]
    return Shapes(Qc, Tc, xc, base.problems)


def round_to_counts(ctx: Context, lengths: np.ndarray, Q: np.ndarray | None = None,
                    t_s: np.ndarray | None = None) -> CountRounding:
    """Encoder targets (K, 9, motor order) for commanded tendon lengths ``lengths`` (K, 9, m,
    tendon order) by the count-aware rule of this module's docstring: per knot, the floor/ceil
    count vector whose shape deviates least from the planned shape ``Q`` (K, 9; default the
    shapes of the exact lengths) while keeping every limit at least as well as nearest
    rounding; ``t_s`` (K,) the row times (s) for the rate-limit pass (None: no pass)."""
    act = ctx.act
    L = np.atleast_2d(np.asarray(lengths, dtype=float))
    K = len(L)
    x = act.counts_exact(L)
    near = round_counts(x)
    step = np.where(x - near >= 0.0, 1, -1).astype(np.int64)
    other = near + step
    avail = (x != near) & ~outside_position_limits(act, other)

    sm = ctx.statics
    if Q is None:
        Q = shapes_for_lengths(ctx, L).Q
    # statics: warm-start nearest rounding's equilibria from the planned shapes themselves
    base = _stack_shapes(ctx, near, None if sm is None else ctx.model.evaluate(_x_of_q(sm), Q)[0])
    ref = ctx.rw.backbone(Q)
    e_near = np.linalg.norm(ctx.rw.backbone(base.Q) - ref, axis=-1).max(axis=1)
    ex_near = limit_excess(ctx, base.Q, base.tension_n)
    if not avail.any():
        return CountRounding(near.copy(), near, e_near.copy(), e_near, base, np.zeros(K, dtype=bool))

    sec = _secants(ctx, base, near, other, step)
    top = _ranking(ctx, base, sec, _scores(ctx, base, sec, ref), avail, ex_near)
    got = _refine(ctx, near, step, top, base, sec, ref, e_near, ex_near)
    chosen, err, pick = near.copy(), e_near.copy(), got.pick
    chosen[pick] = got.cand[pick, got.r[pick]]
    err[pick] = got.e[pick]
    reverted = np.zeros(K, dtype=bool)
    if t_s is not None and K > 1:
        chosen, reverted = _rate_pass(act, np.asarray(t_s, dtype=float), chosen, near)
        err[reverted] = e_near[reverted]
        pick = pick & ~reverted
    return CountRounding(chosen, near, err, e_near, _assemble(base, got.shapes, got.r * K + np.arange(K), pick),
                         reverted)


_X_OF_Q: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _x_of_q(sm) -> object:
    """``x_of_q(q) -> x`` (8): the statics solver's unknowns of a calibrated shape q (cached
    CasADi Function per StaticsModel)."""
    import casadi as ca

    if sm not in _X_OF_Q:
        q = ca.SX.sym("q", 9)
        _X_OF_Q[sm] = ca.Function("rounding_x_of_q", [q], [ca.densify(sm.model.geometric_q(q)[1:])])
    return _X_OF_Q[sm]


def _statics_secants(sm, x: np.ndarray, L: np.ndarray, dl: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One Newton step from the solved equilibria ``x`` (K, 8) of lengths ``L`` (K, 9) to
    each of the lengths ``L + dl[:, m] e_tendon(m)``: ``dl`` (K, 9) m per tendon. The step is
    the first-order (implicit-function) response, dx = -H^-1 (g(x, L + dl) - g(x, L)), with
    g(x, L) = 0. Returns the changes of the unknowns dx (K, 8, 9), of the calibrated shape
    dQ (K, 9, 9) and of the tensions dT (K, 9, 9, N), last axis the tendon moved."""
    m = sm.model
    K = len(L)
    H = m.evaluate(sm.hessian, x, L, sm.params)[0]                        # (K, 8, 8)
    Lb = np.repeat(L[None], 9, axis=0)                                    # (9, K, 9)
    Lb[np.arange(9), :, np.arange(9)] += dl.T
    Lb = Lb.reshape(9 * K, 9)
    xb = np.tile(x, (9, 1))
    g = m.evaluate(sm.gradient, xb, Lb, sm.params)[0].reshape(9, K, 8)  # g(x, L) = 0 at the solution
    dx = -np.linalg.solve(H, g.transpose(1, 2, 0))                        # (K, 8, 9)
    x1 = xb + dx.transpose(2, 0, 1).reshape(9 * K, 8)
    q_g = np.column_stack([np.full(9 * K, sm.s_base), x1])
    q_g0 = np.column_stack([np.full(K, sm.s_base), x])
    Q0 = m.evaluate(sm.effective, q_g0)[0]
    T0 = m.evaluate(sm.tensions_generic, q_g0, L, sm.params)[0]
    dQ = (m.evaluate(sm.effective, q_g)[0].reshape(9, K, 9) - Q0[None]).transpose(1, 2, 0)
    dT = (m.evaluate(sm.tensions_generic, q_g, Lb, sm.params)[0].reshape(9, K, 9) - T0[None]).transpose(1, 2, 0)
    return dx, dQ, dT


def _rate_pass(act, t_s: np.ndarray, chosen: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Put rows back to nearest rounding at both ends of every step where a motor moves more
    counts than its rate limit x dt allows (the one rate rule,
    ``planner.core.schedule.rate_breaks``, which acceptance applies) and more than nearest
    rounding moves it, until no such step is left. Returns the counts and which rows were
    put back."""
    jump_near = np.abs(np.diff(near, axis=0))
    c = chosen.copy()
    reverted = np.zeros(len(c), dtype=bool)
    while True:
        jump = np.abs(np.diff(c, axis=0))
        bad = (rate_breaks(act, t_s, c) & (jump > jump_near)).any(axis=1)
        if not bad.any():
            return c, reverted
        rows = np.union1d(np.nonzero(bad)[0], np.nonzero(bad)[0] + 1)
        c[rows] = near[rows]
        reverted[rows] = True


def discretise_count_aware(ctx: Context, t: np.ndarray, lengths: np.ndarray, Q: np.ndarray | None = None
                           ) -> tuple[Schedule, CountRounding]:
    """The schedule (times s, as written, and counts) for commanded lengths (K, 9, m, tendon
    order) at times ``t`` (K,) by the count-aware rule (:func:`round_to_counts`, the rate
    limits checked at the written times), and the rounding's figures; ``Q`` (K, 9) the
    planned shapes the counts should reproduce."""
    t_txt = np.array([float(format_time(x)) for x in t])
    r = round_to_counts(ctx, lengths, Q, t_txt)
    return Schedule(t_s=t_txt, counts=r.counts), r


def rounding_facts(r: CountRounding) -> dict:
    """plan.json ``details.rounding``: the backbone deviation (mm, largest over the knots and
    backbone samples) of the counts as written and of nearest rounding from the planned
    shape, and how many rows differ from nearest rounding."""
    return {"rule": "count-aware", "max_backbone_deviation_mm": round(float(r.error_m.max()) * 1e3, 4),
            "nearest_max_backbone_deviation_mm": round(float(r.nearest_error_m.max()) * 1e3, 4),
            "rows_changed": int((r.counts != r.nearest).any(axis=1).sum())}
