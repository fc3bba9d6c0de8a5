"""The one acceptance check, run on the schedule as it will be written, by ``plan`` and by
``tendril verify`` alike, and the assembly of a PlanResult around it.

Acceptance (:func:`accept_schedule`): the integer counts' position and rate limits; the
counts turned back into tendon lengths and shapes through the model, at ``FINE_FACTOR`` x
the row resolution (motors interpolated linearly between rows, as the hardware does, and
refined where the robot moves more than the thinnest capsule's radius between checks); the
shape limits (section lengths and bends) and the clearance to the scene at every checked
configuration: no penetration, and every object kept at its safety distance (the clearance
rule, planner.core.evaluation.ClearanceRule: attachable features closer than the rest).
Every figure a message quotes is the one the metrics report. SI inside
(m, rad, s); world frame for clearance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.special import erfc

from planner.core.attachment import attachment_shortfall
from planner.core.contacts import ContactEvent, first_contact, hook_feature_distances
from planner.core.evaluation import (
    SIGMA_REPORT_REACH,
    AllowedContacts,
    Clearance,
    ClearanceRule,
    RuleMargins,
    clearance,
    limit_margins,
    max_point_motion,
    rule_margins,
    within_limits,
)
from planner.core.failures import JUMP_KINDS, Failure, has_kind
from planner.core.metrics import compute_metrics
from planner.core.plan_types import Context, PlanRequest, PlanResult
from planner.core.rounding import discretise_count_aware, rounding_facts, stop_tolerance
from planner.core.schedule import Schedule, StartState, violations
from planner.core.shape_map import Shapes, lengths_for_shapes, shapes_for_lengths, tendon_name

FINE_FACTOR = 4
MAX_FINE_CONFIGURATIONS = 200_000


class Unverifiable(RuntimeError):
    """The motion between rows is too large to check densely (more than the cap)."""


def _fine_times(t: np.ndarray, motion: np.ndarray, r_min: float, factor: int) -> np.ndarray:
    """Subdivide each interval ``factor`` times, and more where the robot moves more than
    ``r_min`` per check (each interval by its own motion)."""
    per = np.maximum(factor, np.ceil(motion / r_min).astype(int) * factor)
    if per.sum() > MAX_FINE_CONFIGURATIONS:
        raise Unverifiable(f"the motion between rows needs {int(per.sum())} checked configurations "
                           f"(cap {MAX_FINE_CONFIGURATIONS})")
    parts = [t[i] + (t[i + 1] - t[i]) * np.arange(n) / n for i, n in enumerate(per)]
    return np.append(np.concatenate(parts), t[-1]) if parts else t.copy()


def fine_configurations(ctx: Context, t: np.ndarray, lengths: np.ndarray, factor: int = FINE_FACTOR,
                        rows: Shapes | None = None) -> tuple[np.ndarray, Shapes]:
    """Times (F,) and the shapes there (planner/core/shape_map.py) at ``factor`` x the rows'
    resolution, tendon lengths interpolated linearly between rows as the motors move; an
    interval where a backbone point moves more than the smallest capsule radius between checks
    is subdivided further, on its own. Every row time is among the returned times. ``rows``:
    the rows' shapes when already known; a statics robot's fine solves are warm-started from
    them. Raises Unverifiable above MAX_FINE_CONFIGURATIONS."""
    if len(t) > 1:
        r_min = min(s.outer_radius_m for s in ctx.model.robot.sections)
        rows = rows if rows is not None else shapes_for_lengths(ctx, lengths, t=t)
        # bound the motion of a sub-interval by the row-to-row motion (near-linear map)
        tf = _fine_times(t, max_point_motion(ctx.rw, rows.Q), r_min, factor)
    else:
        tf = t.copy()
    Lf = np.column_stack([np.interp(tf, t, lengths[:, i]) for i in range(lengths.shape[1])])
    x0 = None
    if rows is not None and rows.x is not None:
        x0 = np.column_stack([np.interp(tf, t, rows.x[:, i]) for i in range(rows.x.shape[1])])
    return tf, shapes_for_lengths(ctx, Lf, x0, t=tf)


def tension_check(ctx: Context, t: np.ndarray, T: np.ndarray) -> tuple[list[str], dict]:
    """The tensions (F, 9, N, tendon order) at the checked configurations at times ``t`` (s):
    problems (a tendon above ``tension_max_n``, or a negative tension) and the figures
    (largest tension, least middle/tip tension, slack tendons: below ``hinge_width_n``, fine
    for the shape, reported)."""
    st = ctx.model.robot.statics
    problems: list[str] = []
    for i in range(T.shape[1]):
        # NaN is above the limit (the first test), never within it
        for bad, words in ((~(T[:, i] <= st.tension_max_n), f"above tension_max_n {st.tension_max_n:g} N"),
                           (T[:, i] < 0.0, "negative")):
            k = np.nonzero(bad)[0]
            if len(k):
                problems.append(Failure("tension", f"tension: {tendon_name(ctx.model, i)} {T[k[0], i]:.4g} N at "
                                        f"t = {t[k[0]]:.3f} s {words} ({len(k)} checked configurations)"))
    slack = T < st.hinge_width_n
    facts: dict = {"max_tension_n": round(float(T.max()), 4), "min_tension_n": round(float(T[:, 3:].min()), 4),
                   "tension_max_n": st.tension_max_n, "slack_configurations": int(slack.any(axis=1).sum()),
                   "first_slack": None}
    if slack.any():
        k, i = (int(v) for v in np.argwhere(slack)[0])
        facts["first_slack"] = f"{tendon_name(ctx.model, i)} at t = {t[k]:.3f} s ({T[k, i]:.2g} N)"
    return problems, facts


@dataclass
class Acceptance:
    """The verdict on a schedule and the figures behind it (SI; clearance in the world frame).

    ``min_clearance_m`` is the smallest signed clearance over every checked configuration
    (allowed contacts excluded), ``limit_margin`` the smallest distance of any moving
    section's length (m) and bend (rad) from its limit over the configurations after the
    first row (the zero reference sits on the length limits by definition). A statics robot
    also has ``tension`` (the figures of :func:`tension_check`) and ``row_tension_n`` (rows, 9,
    N, tendon order: the tensions the statics model predicts at the schedule's rows).
    """

    ok: bool
    problems: list[str] = field(default_factory=list)
    checked_configurations: int = 0
    min_clearance_m: float = float("inf")
    limit_margin: dict[str, float] = field(default_factory=dict)
    t_fine: np.ndarray | None = None
    clearance: Clearance | None = None
    tension: dict | None = None
    row_tension_n: np.ndarray | None = None
    rule: ClearanceRule | None = None
    rule_margin: RuleMargins | None = None
    dense: bool = True
    touch: dict = field(default_factory=dict)

    @property
    def collision_free(self) -> bool:
        """Whether the check saw every configuration clear of the scene: checked densely,
        something checked, and the smallest clearance above 0 (NaN and a refused schedule's
        unchecked infinity are not)."""
        return self.dense and self.checked_configurations > 0 and bool(self.min_clearance_m > 0.0) \
            and not has_kind(self.problems, ("collision",))

    def facts(self) -> dict:
        """The figures ``verify`` prints and plan.json records (mm and deg for people)."""
        out: dict = {"checked_configurations": self.checked_configurations,
                     "min_clearance_mm": round(self.min_clearance_m * 1e3, 3)}
        if self.rule_margin is not None and len(self.rule_margin.margin):
            m = float(np.min(self.rule_margin.margin))
            # the smallest clearance beyond each object's safety distance (inf: nothing that close)
            out["min_safety_margin_mm"] = round(m * 1e3, 3) if np.isfinite(m) else None
        out.update(sigma_facts(self.rule, self.rule_margin))
        out.update({k: (None if v is None else float(f"{v:.3g}")) for k, v in self.touch.items()})
        if self.limit_margin:
            # + 0.0 turns a rounded -0.0 into 0.0
            out["min_length_margin_mm"] = round(self.limit_margin["length_m"] * 1e3, 4) + 0.0
            out["min_bend_margin_deg"] = round(float(np.rad2deg(self.limit_margin["bend_rad"])), 4) + 0.0
        if self.tension is not None:
            out["shape_model"] = "statics"
            out.update(self.tension)
        return out


def capsule_words(model, capsule: int) -> str:
    """A capsule index in words: "the middle section's 4th capsule"."""
    lay = model.layout
    if not 0 <= capsule < len(lay.section):
        return f"capsule {capsule}"
    j = int(lay.section[capsule])
    i = int(capsule - np.nonzero(lay.section == j)[0][0]) + 1
    nth = {1: "st", 2: "nd", 3: "rd"}.get(i if i < 20 else i % 10, "th")
    return f"the {model.robot.sections[j].name} section's {i}{nth} capsule"


def sigma_facts(rule: ClearanceRule | None, margins: RuleMargins | None) -> dict:
    """The clearance in units of the prediction error (docs/margins.md) for plan.json and
    verify: the rule's k and tip error, and the smallest d / sigma to an object that is not
    attachable with where it is; ``margin_of`` says "model only" without a prediction error."""
    if rule is None:
        return {}
    out: dict = {"uncertainty_k": rule.uncertainty_k, "prediction_rms_mm": round(rule.prediction_rms_m * 1e3, 6),
                 "margin_of": "prediction error" if rule.prediction_rms_m > 0.0 else "model only"}
    sm = margins.sigma if margins is not None else None
    if sm is not None:
        finite = bool(np.isfinite(sm.ratio))
        out["min_clearance_sigma"] = round(sm.ratio, 3) if finite else None
        if finite:
            out["min_sigma_clearance_mm"] = round(sm.distance_m * 1e3, 3)
            out["min_sigma_object"] = sm.object_id
            out["min_sigma_capsule"] = sm.capsule
            out["min_sigma_configuration"] = sm.config
    return out


def touch_probability(t_rows: np.ndarray, tf: np.ndarray, margins: RuleMargins | None) -> dict:
    """The probability that the robot touches an object that is not attachable, from the
    prediction error and the clearance profile (docs/margins.md): the clearance error at a
    capsule is taken as Gaussian with the capsule's sigma (zero mean). ``p_touch_correlated``:
    one error for the whole motion (a calibration error is systematic), so the plan touches
    iff it touches at its least ratio r: Phi(-r). ``p_touch_independent_rows``: the errors of
    different schedule row intervals independent (fully correlated within one), 1 - prod
    (1 - Phi(-r_i)) over the intervals' least ratios: the pessimistic figure. Ratios beyond
    the sigma search's reach count as their upper bound (over-estimating the probability)."""
    sm = margins.sigma if margins is not None else None
    if sm is None or sm.per_config is None or not len(tf):
        return {}
    if not np.isfinite(sm.ratio):
        return {"p_touch_correlated": None if np.isnan(sm.ratio) else 0.0,
                "p_touch_independent_rows": None if np.isnan(sm.ratio) else 0.0}
    row = np.clip(np.searchsorted(t_rows, tf, side="right") - 1, 0, max(len(t_rows) - 1, 0))
    least = np.full(max(len(t_rows), 1), np.inf)
    np.minimum.at(least, row, sm.per_config)
    p = 0.5 * erfc(least[np.isfinite(least)] / np.sqrt(2.0))
    return {"p_touch_correlated": float(0.5 * erfc(sm.ratio / np.sqrt(2.0))),
            "p_touch_independent_rows": float(-np.expm1(np.sum(np.log1p(-np.minimum(p, 1.0 - 1e-300)))))}


def sigma_words(facts: dict, model) -> str:
    """The margin in units of the prediction error in words, from :func:`sigma_facts`'s
    figures: "9.1 mm = 2.3 sigma at the middle section's 4th capsule (to panel_3; rule k = 2,
    sigma 5.24 mm at the tip)", or that the margin is of the model only."""
    if "margin_of" not in facts:
        return "not measured (no schedule was checked)"
    if facts.get("margin_of") != "prediction error":
        return "of the model only (the robot file states no prediction error)"
    ratio = facts.get("min_clearance_sigma")
    rule = f"rule k = {facts.get('uncertainty_k', 0):g}, sigma {facts.get('prediction_rms_mm', 0):g} mm at the tip"
    pe = model.robot.prediction_error
    if pe is not None and pe.robot_model_rms_m is not None:
        rule += (f"; sigma is this robot file's own kinematics' error, the {pe.model} model it was calibrated "
                 f"with predicts {max(pe.rms_m) * 1e3:g} mm")
    elif pe is not None and pe.robot_model_reproduces_fit is False:
        rule += f"; sigma is the {pe.model} model's, which this robot file's kinematics do not reproduce"
    if ratio is None:
        return f"beyond {SIGMA_REPORT_REACH:g} sigma from every object that is not attachable ({rule})"
    p = facts.get("p_touch_correlated")
    touch = "" if p is None else f"; P(touch) {p:.2g} one error for the motion, " \
        f"{facts.get('p_touch_independent_rows', float('nan')):.2g} independent between rows"
    return (f"{facts['min_sigma_clearance_mm']:.1f} mm = {ratio:.1f} sigma at "
            f"{capsule_words(model, int(facts['min_sigma_capsule']))} (to {facts['min_sigma_object']}; {rule}"
            f"{touch})")


def rule_problems(tf: np.ndarray, rule: ClearanceRule, margins: RuleMargins) -> list[str]:
    """The clearance rule's refusal (one message, the worst configuration) when some checked
    configuration at times ``tf`` (s) comes closer to an object than the rule allows; a
    penetration is reported as a collision instead."""
    if not len(margins.margin):
        return []
    k = margins.worst()
    m, d, o = float(margins.margin[k]), float(margins.distance[k]), margins.object_id[k]
    if np.isnan(m):
        return [Failure("clearance", f"clearance at t = {tf[k]:.3f} s: capsule {int(margins.capsule[k])} has no "
                        f"numeric distance to {o} (NaN); the acceptance requires {rule.required_m(o) * 1e3:g} mm")]
    if not m < 0.0 or not d > 0.0:
        return []
    n = int(np.sum(margins.margin < 0.0))
    kind = "attachable feature" if o in rule.attachable_ids else "object"
    need = d - m
    why = "" if abs(need - rule.required_m(o)) < 1e-12 else \
        f" ({rule.uncertainty_k:g} x the prediction error there)"
    return [Failure("clearance", f"clearance at t = {tf[k]:.3f} s: capsule {int(margins.capsule[k])} is "
                    f"{d * 1e3:.2f} mm from {kind} {o}, closer than the {need * 1e3:.4g} mm{why} the "
                    f"acceptance requires ({n} checked configurations)")]


def collision_problems(tf: np.ndarray, clear: Clearance) -> list[Failure]:
    """The one clearance (penetration) rule: every checked configuration at times ``tf`` (s)
    has a clearance above 0 m; NaN is a failure (no numeric distance is no evidence)."""
    if not len(clear.distance):
        return []
    k = clear.worst()
    dmin = float(clear.distance[k])
    if dmin > 0.0:
        return []
    if np.isnan(dmin):
        return [Failure("collision", f"collision at t = {tf[k]:.3f} s: capsule {int(clear.capsule[k])} has no numeric "
                        f"clearance to the scene (NaN)")]
    return [Failure("collision", f"collision at t = {tf[k]:.3f} s: capsule {int(clear.capsule[k])} penetrates "
                    f"{clear.object_id[k]} by {-dmin * 1e3:.2f} mm")]


def accept_schedule(ctx: Context, sched: Schedule, allowed: AllowedContacts, factor: int = FINE_FACTOR,
                    rule: ClearanceRule | None = None, start: StartState | None = None) -> Acceptance:
    """The acceptance check of a schedule (counts as written): the start state (``start``,
    default :func:`planned_start`: a kinematic robot's home, all zeros at t = 0), limits in counts, then shape limits,
    clearance (and for a statics robot the tensions) of the shapes the counts command
    (planner/core/shape_map.py), densely between rows. ``rule``: the safety distance of each
    object (default ``ctx.clearance_rule``, the request's). Failures are typed
    (planner/core/failures.py); every comparison treats NaN as a failure."""
    rule = rule if rule is not None else ctx.clearance_rule
    problems: list[str] = list(violations(ctx.act, sched, start or planned_start(ctx, sched)))
    lengths = ctx.act.lengths_from_counts(sched.counts)
    rows = shapes_for_lengths(ctx, lengths, t=sched.t_s)
    problems += [Failure("shape", p) for p in rows.problems]
    if has_kind(problems, JUMP_KINDS):
        # a schedule that jumps is already refused; checking its jumps densely could need
        # millions of configurations, so its clearance is reported at the rows only
        cl = clearance(ctx.rw, ctx.world, rows.Q, allowed)
        return Acceptance(False, problems, len(rows.Q), float(cl.distance.min()), limit_margins(ctx.model, rows.Q),
                          sched.t_s, cl, row_tension_n=rows.tension_n, dense=False)
    try:
        tf, fine = fine_configurations(ctx, sched.t_s, lengths, factor, rows)
    except Unverifiable as exc:
        return Acceptance(False, [*problems, Failure("unverifiable", f"unverifiable: {exc}")], dense=False)
    Qf = fine.Q
    problems += [Failure("shape", p) for p in fine.problems]
    problems += [Failure("limit", f"limit: {p}")
                 for p in within_limits(ctx.model, Qf, times=tf, stop_tol=stop_tolerance(ctx))]
    tension = None
    if fine.tension_n is not None:
        found, tension = tension_check(ctx, tf, fine.tension_n)
        problems += found
    fine_allowed = AllowedContacts(allowed.pairs, int(np.searchsorted(tf, sched.t_s[allowed.start]))
                                   if allowed.pairs else 0)
    clear = clearance(ctx.rw, ctx.world, Qf, fine_allowed)
    dmin = float(clear.distance.min())
    problems += collision_problems(tf, clear)
    margins = rule_margins(ctx.rw, ctx.world, Qf, rule, clear, fine_allowed)
    problems += rule_problems(tf, rule, margins)
    # the zero reference (the first row) sits on the length limits by definition
    moving = Qf[tf > tf[0]] if len(tf) > 1 else Qf
    return Acceptance(not problems, problems, len(tf), dmin, limit_margins(ctx.model, moving), tf, clear,
                      tension, rows.tension_n, rule, margins, touch=touch_probability(sched.t_s, tf, margins))


def planned_start(ctx: Context, sched: Schedule) -> StartState:
    """The start state a plan's schedule is accepted from: the robot's home (all zeros at
    t = 0) for a kinematic robot; a statics robot's first row holds its straight start shape
    against the springs' pretension, which needs counts off the zero reference, so its plan
    declares that row as the start state (the robot is brought there before the schedule
    runs; plan.json ``start_state``)."""
    if ctx.statics is None or not len(sched.t_s):
        return StartState()
    return StartState(float(sched.t_s[0]), tuple(int(c) for c in sched.counts[0]), True)


def time_to_touch(ctx: Context, t: np.ndarray, Q: np.ndarray) -> float | None:
    """Time (s) of the first knot at which some prickle hook tip is within the capture distance
    of an attachable feature's surface, whichever way the hook faces (the robot meets a
    support; a *contact*, ``time_to_contact_s``, also needs the hook to face it); None if
    never. Every attachable feature of the scene counts, for either task."""
    if not ctx.features or len(t) == 0:
        return None
    P, D = ctx.rw.prickles(Q)
    capture = ctx.model.robot.prickles.capture_distance_m
    near = np.zeros(len(t), bool)
    for f in ctx.features:
        surface, _ = hook_feature_distances(P, D, f)
        near |= (surface <= capture).any(axis=1)
    k = np.nonzero(near)[0]
    return float(t[k[0]]) if len(k) else None


def finish(ctx: Context, req: PlanRequest, t: np.ndarray, Q: np.ndarray, lengths: np.ndarray | None, status: str,
           message: str, attachment: dict | None, contacts: list[ContactEvent], allowed: AllowedContacts,
           solve_time: float, reference_tip: np.ndarray | None = None, extra: dict | None = None) -> PlanResult:
    """Turn the planned shapes ``Q`` into commanded lengths (planner/core/shape_map.py;
    ``lengths``: the kinematic lengths a method commands directly, or None), round them to
    counts by the count-aware rule (planner/core/rounding.py),
    accept the schedule on its counts, and assemble the result: ``ok`` only when the method
    succeeded, every shape is reachable and :func:`accept_schedule` passes the schedule;
    otherwise no schedule is kept and the message says why."""
    extra = dict(extra or {})
    shortfall = attachment_shortfall(attachment) if attachment is not None else None
    if shortfall and status == "ok":
        status, message = "infeasible", "; ".join(m for m in (shortfall, message) if m)
    lengths, tension, unreachable = lengths_for_shapes(ctx, Q, t, kinematic_lengths=lengths)
    if unreachable:
        status = "infeasible"
        message = "; ".join(m for m in (*unreachable, message) if m)
    t_round = time.perf_counter()
    sched, rounding = discretise_count_aware(ctx, t, lengths, Q)
    extra["rounding"] = rounding_facts(rounding)
    extra.setdefault("timing", {})["rounding_s"] = time.perf_counter() - t_round
    t_accept = time.perf_counter()
    start = planned_start(ctx, sched)
    if start.declared:
        extra["start_state"] = start.to_json()
    verdict = accept_schedule(ctx, sched, allowed, start=start)
    extra["acceptance"] = verdict.facts()
    extra["acceptance"]["margin"] = sigma_words(extra["acceptance"], ctx.model)
    extra.setdefault("timing", {})["acceptance_s"] = time.perf_counter() - t_accept
    if verdict.problems:
        # the acceptance problems first when they are what refuses the plan
        parts = [*verdict.problems, message] if status == "ok" else [message, *verdict.problems]
        status = "infeasible" if status == "ok" else status
        message = "; ".join(p for p in parts if p)
    clear = clearance(ctx.rw, ctx.world, Q, allowed)  # per knot, for plots and the report
    attached = attachment is not None and status == "ok" and bool(attachment.get("engaged", True))
    first = first_contact(contacts)
    metrics = compute_metrics(t, ctx.rw.tip(Q), lengths, clear.distance, ctx.rw.entry_direction, attached,
                              None if first is None else first.t_s, solve_time)
    # the figures of the acceptance check, so messages, metrics and verify agree
    metrics["time_to_touch_s"] = time_to_touch(ctx, t, Q)
    metrics["min_clearance_m"] = verdict.min_clearance_m
    # the smallest clearance in prediction errors (None: no prediction error, or nothing near)
    metrics["min_clearance_sigma"] = extra["acceptance"].get("min_clearance_sigma")
    metrics["collision_free"] = verdict.collision_free
    if verdict.limit_margin:
        metrics["min_length_margin_m"] = verdict.limit_margin["length_m"]
        metrics["min_bend_margin_rad"] = verdict.limit_margin["bend_rad"]
    return PlanResult(request=req, t=t, Q=Q, status=status, message=message, rw=ctx.rw, lengths=lengths,
                      tip=ctx.rw.tip(Q), backbone=ctx.rw.backbone(Q), clearance=clear, metrics=metrics,
                      attachment=attachment, contacts=contacts, schedule=sched if status == "ok" else None,
                      allowed=allowed, reference_tip=reference_tip, extra=extra, tension_n=tension,
                      schedule_tension_n=verdict.row_tension_n if status == "ok" else None)
