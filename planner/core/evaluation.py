"""Shape, clearance and contact evaluation of a trajectory in a scene (world frame, m).

Shared by every planning method and by ``tendril verify``, so all of them measure a
trajectory the same way. Allowed contacts (a prickle capsule touching the feature it is
engaging) are excluded from the clearance from their starting knot on.

The clearance rule (:class:`ClearanceRule`, docs/collision.md "Safety distances"): every
scene object must stay ``d_safe_m`` from the robot, an attachable feature (bar, pipe,
handrail: the robot is meant to touch it with its prickles) only ``d_safe_attachable_m``.
The optimal planner keeps these distances at its knots; the acceptance check
(planner/core/acceptance.py) holds every checked configuration to ``RULE_FRACTION`` x
``d_safe_m`` from every object that is not attachable, and refuses only a penetration of
an attachable feature. With a prediction error in the robot file the rule also keeps every
object that is not attachable ``uncertainty_k`` x the prediction error at the capsule away
(m; spread by arc length from the base: docs/margins.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from planner.core.robot_world import RobotInWorld

#: The acceptance check holds each object that is not attachable to this fraction of
#: ``d_safe_m``: the optimal planner keeps the full distance at its knots, but only for the
#: ``contacts_per_knot`` closest contacts of each section and within its cnt_tolerance_m,
#: and between knots the motors move linearly, so a convex object can come closer than at
#: either knot (measured: 6.9 mm at 8 mm on the 60-knot loop-intrusion test plan). With the
#: defaults a plan is refused closer than 4 mm to a panel. A negative clearance is a
#: collision whatever the rule.
RULE_FRACTION = 0.5

#: The default k of the k-sigma clearance (docs/margins.md: the measured cost).
DEFAULT_UNCERTAINTY_K = 2.0


@dataclass(frozen=True)
class SafetyDistances:
    """The two safety distances of a request (m): ``d_safe_m`` to every scene object,
    ``d_safe_attachable_m`` to attachable features (which the prickles are meant to touch;
    below the robot's capture distance so that a contact is possible)."""

    d_safe_m: float = 0.008
    d_safe_attachable_m: float = 0.002
    # the k of the k-sigma part (docs/margins.md): objects that are not attachable are also
    # kept k x the robot file's prediction error at each capsule; 0 switches it off
    uncertainty_k: float = DEFAULT_UNCERTAINTY_K

    def __post_init__(self) -> None:
        # a zero safety distance turns acceptance into penetration-only (issue 21): refused
        for name in ("d_safe_m", "d_safe_attachable_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: expected a positive finite distance in m, got {v!r}")
        k = self.uncertainty_k
        if isinstance(k, bool) or not (isinstance(k, (int, float)) and math.isfinite(k) and k >= 0.0):
            raise ValueError(f"uncertainty_k: expected a finite number >= 0, got {k!r}")

    def to_json(self) -> dict[str, float]:
        return {"d_safe_m": self.d_safe_m, "d_safe_attachable_m": self.d_safe_attachable_m,
                "uncertainty_k": self.uncertainty_k}


def prediction_sigma_m(robot) -> float:
    """The tip's prediction error (m) the k-sigma rule uses: the largest axis of the robot
    file's ``[calibration] robot_model_prediction_rms_mm`` (the error of the file's own
    kinematics, which plans use, when the calibrated model is another), else of its
    ``prediction_rms_mm`` (the error of the distance to an object, the tip error projected on
    the direction to it, has an RMS of at most the largest axis); 0 when the file states none
    (the margin is of the model only)."""
    pe = getattr(robot, "prediction_error", None)
    return 0.0 if pe is None else float(max(pe.planning_rms_m))


@dataclass(frozen=True)
class ClearanceRule:
    """The required clearance (m) per scene object: ``attachable_m`` for the ids in
    ``attachable_ids``, ``default_m`` for every other object. The default rule (all zero)
    only refuses penetration, as plans recorded before the rule existed were checked."""

    default_m: float = 0.0
    attachable_m: float = 0.0
    attachable_ids: tuple[str, ...] = ()
    # the k-sigma part (docs/margins.md): every object that is not attachable is also kept
    # ``uncertainty_k`` x the prediction error at the capsule, :func:`capsule_sigma_m` of the
    # tip's ``prediction_rms_m`` (m, the largest axis of the robot file's RMS; 0: no figure,
    # the margin is of the model only)
    uncertainty_k: float = 0.0
    prediction_rms_m: float = 0.0

    @property
    def sigma_active(self) -> bool:
        """Whether the k-sigma part requires anything (k > 0 and a prediction error)."""
        return self.uncertainty_k > 0.0 and self.prediction_rms_m > 0.0

    def required_at(self, object_id: str | None, sigma_m: np.ndarray | float) -> np.ndarray:
        """The safety distance (m) from ``object_id`` of capsules whose prediction error is
        ``sigma_m`` (m): the larger of :meth:`required_m` and k x sigma for an object that is
        not attachable. NaN sigma gives a NaN requirement (never a pass)."""
        base = self.required_m(object_id)
        sig = np.asarray(sigma_m, float)
        if object_id in self.attachable_ids or not self.sigma_active:
            return np.where(np.isnan(sig), np.nan, base)
        # np.maximum keeps NaN
        return np.maximum(base, self.uncertainty_k * sig)

    def largest_required_m(self) -> float:
        """The largest distance (m) the rule can require from anything (the query margin)."""
        return max(self.default_m, self.attachable_m, self.uncertainty_k * self.prediction_rms_m)

    @classmethod
    def for_features(cls, distances: SafetyDistances, features) -> ClearanceRule:
        """The planner's rule in a scene whose attachable features are ``features`` (objects
        with ``id``): ``d_safe_m`` to every object, ``d_safe_attachable_m`` to those."""
        return cls(distances.d_safe_m, distances.d_safe_attachable_m, tuple(sorted(f.id for f in features)))

    @classmethod
    def for_acceptance(cls, distances: SafetyDistances, features, robot=None) -> ClearanceRule:
        """The acceptance check's rule: ``RULE_FRACTION`` x ``d_safe_m`` to every object that
        is not attachable, and no penetration of an attachable feature (the prickles are meant
        to touch it: a plan that brushes a bar between knots, closer than the planner's
        ``d_safe_attachable_m``, is the contact the task is after); with ``robot`` (a
        RobotDescription) also ``distances.uncertainty_k`` x its prediction error
        (:func:`prediction_sigma_m`) at each capsule from the objects that are not attachable."""
        return cls(RULE_FRACTION * distances.d_safe_m, 0.0, tuple(sorted(f.id for f in features)),
                   distances.uncertainty_k, prediction_sigma_m(robot))

    def required_m(self, object_id: str | None) -> float:
        """The safety distance (m) the robot must keep from ``object_id``."""
        return self.attachable_m if object_id in self.attachable_ids else self.default_m

    def overrides(self) -> dict[str, float]:
        """{object id: safety distance (m)} of the objects whose distance is not ``default_m``."""
        return {i: self.attachable_m for i in self.attachable_ids if self.attachable_m != self.default_m}

    def to_json(self) -> dict:
        return {"d_safe_m": self.default_m, "d_safe_attachable_m": self.attachable_m,
                "attachable_ids": list(self.attachable_ids), "uncertainty_k": self.uncertainty_k,
                "prediction_rms_mm": round(self.prediction_rms_m * 1e3, 6),
                "sigma_along_backbone": SIGMA_SPREAD}

    @classmethod
    def from_json(cls, doc: dict | None) -> ClearanceRule:
        """The rule plan.json records (``clearance_rule``). Raises ValueError when it is
        absent or not a rule a plan is accepted on: ``d_safe_m`` a positive finite distance
        (m), ``d_safe_attachable_m`` a finite distance >= 0 (m), ``attachable_ids`` strings."""
        if not isinstance(doc, dict):
            raise ValueError("expected the clearance rule the plan was accepted on")
        default, attach = float(doc["d_safe_m"]), float(doc["d_safe_attachable_m"])
        if not (math.isfinite(default) and default > 0.0 and math.isfinite(attach) and attach >= 0.0):
            raise ValueError(f"expected d_safe_m > 0 and d_safe_attachable_m >= 0 (finite, m), got "
                             f"{default!r} and {attach!r}")
        ids = doc.get("attachable_ids", [])
        if not isinstance(ids, list) or not all(isinstance(i, str) for i in ids):
            raise ValueError("attachable_ids: expected a list of object ids")
        # a plan recorded before the k-sigma rule has neither key: k = 0, no prediction error
        k, rms = doc.get("uncertainty_k", 0.0), doc.get("prediction_rms_mm", 0.0)
        for name, v in (("uncertainty_k", k), ("prediction_rms_mm", rms)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        spread = doc.get("sigma_along_backbone", SIGMA_SPREAD)
        if spread != SIGMA_SPREAD:
            raise ValueError(f"sigma_along_backbone: expected {SIGMA_SPREAD!r}, got {spread!r}")
        return cls(default, attach, tuple(ids), float(k), float(rms) * 1e-3)

    def words(self) -> str:
        """The rule in words (verify's verdict and the C header's comment)."""
        text = f"every checked configuration at least {self.default_m * 1e3:g} mm from every scene object"
        if self.attachable_ids:
            near = "no penetration of" if self.attachable_m == 0.0 else f"{self.attachable_m * 1e3:g} mm from"
            text += f", except {near} the attachable features {', '.join(self.attachable_ids)}"
        if self.sigma_active:
            text += (f"; and {self.uncertainty_k:g} x the prediction error ({self.prediction_rms_m * 1e3:g} mm at "
                     f"the tip, in proportion to arc length from the base) from every object that is not attachable")
        elif self.uncertainty_k > 0.0:
            text += "; no prediction error in the robot file: the margin is of the model only"
        elif self.prediction_rms_m > 0.0:
            text += (f"; the k-sigma part is off (k = 0; prediction error {self.prediction_rms_m * 1e3:g} mm at the "
                     f"tip)")
        return text


#: How the tip's prediction error is spread along the backbone (plan.json records it):
#: in proportion to the arc length from the base (the rigid mount: error 0) to the capsule's
#: distal end, over the robot's arc length in that configuration (docs/margins.md).
SIGMA_SPREAD = "arc-length-from-base"


def sigma_fractions(model, Q: np.ndarray) -> np.ndarray:
    """(K, C) per capsule the arc length from the base to its distal end over the total arc
    length, for shapes Q (K, 9) (section lengths in Q[:, 0::3], m; capsule layout of the
    model: equal arc pieces per section, section-major)."""
    Q = np.atleast_2d(Q)
    lay = model.layout
    s = Q[:, 0::3]                                         # (K, 3) section lengths
    before = np.concatenate([np.zeros((len(Q), 1)), np.cumsum(s, axis=1)[:, :-1]], axis=1)
    arc = before[:, lay.section] + lay.frac_end[None, :] * s[:, lay.section]
    total = s.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return arc / total


def capsule_sigma_m(model, Q: np.ndarray, rule: ClearanceRule) -> np.ndarray:
    """(K, C) the prediction error (m) at each capsule of shapes Q: ``rule.prediction_rms_m``
    x :func:`sigma_fractions` (NaN where a shape is NaN)."""
    return rule.prediction_rms_m * sigma_fractions(model, Q)


@dataclass
class RuleMargins:
    """Per configuration (K,), the smallest clearance minus required clearance (m) over the
    objects, and the object, its clearance (m) and the capsule realising it (None / nan / -1
    where no object is within the largest required distance). ``sigma``: the smallest
    clearance in units of the prediction error to an object that is not attachable
    (:class:`SigmaMargin`), None without a prediction error."""

    margin: np.ndarray
    object_id: list[str | None]
    distance: np.ndarray
    capsule: np.ndarray
    sigma: SigmaMargin | None = None

    def worst(self) -> int:
        return int(np.argmin(self.margin))


@dataclass(frozen=True)
class SigmaMargin:
    """The smallest clearance over prediction error, d / sigma(capsule), of any checked
    configuration to an object that is not attachable (allowed contacts excluded): the ratio,
    the clearance (m), the prediction error there (m), the configuration, capsule and object
    (ratio inf and index -1 when nothing is within reach of the query)."""

    ratio: float
    distance_m: float
    sigma_m: float
    config: int
    capsule: int
    object_id: str | None
    per_config: np.ndarray | None = field(default=None, compare=False, repr=False)  # (K,) least ratio each


def _query_rows(rw: RobotInWorld, world, Q: np.ndarray, close: np.ndarray, margin: float,
                allowed: AllowedContacts):
    """Yield (configuration, capsule, object id, distance m) of every pair within ``margin``
    (m) at configurations ``close`` of shapes Q, allowed contacts excluded from their start."""
    if not len(close):
        return
    A, B, r = rw.capsules(Q[close])
    for active in (False, True):
        sel = np.array([allowed.active(int(k)) == active for k in close], bool)
        if not sel.any():
            continue
        batch = world.query(A[sel], B[sel], r[sel], margin=margin, exclude=allowed.pairs if active else ())
        knots = close[sel]
        for row in range(len(batch)):
            yield (int(knots[int(batch.knot[row])]), int(batch.capsule[row]),
                   batch.object_ids[batch.object_index[row]], float(batch.distance[row]))


def rule_margins(rw: RobotInWorld, world, Q: np.ndarray, rule: ClearanceRule, clear: Clearance,
                 allowed: AllowedContacts | None = None) -> RuleMargins:
    """The clearance rule's margins of shapes Q (K, 9): only configurations whose clearance
    ``clear`` (from :func:`clearance`, same Q and allowed contacts) is below the largest
    required distance are queried per object; allowed contacts are excluded from their start
    on. Each pair's requirement is :meth:`ClearanceRule.required_at` its capsule's prediction
    error (:func:`capsule_sigma_m`)."""
    K = len(Q)
    need = rule.largest_required_m()
    allowed = allowed or AllowedContacts()
    sig = capsule_sigma_m(rw.model, Q, rule)
    margin = np.full(K, np.inf)
    obj: list[str | None] = [None] * K
    dist = np.full(K, np.nan)
    cap = np.full(K, -1)
    close = np.nonzero(clear.distance < need)[0] if need > 0 else np.zeros(0, int)
    for k, c, o, d in _query_rows(rw, world, Q, close, need, allowed):
        m = d - float(rule.required_at(o, sig[k, c]))
        # NaN is the worst margin and stays (never replaced by a number)
        if not np.isnan(margin[k]) and (np.isnan(m) or m < margin[k]):
            margin[k], obj[k], dist[k], cap[k] = m, o, d, c
    # a configuration without a numeric clearance has no margin either (never a pass)
    margin[np.isnan(clear.distance)] = np.nan
    sigma = sigma_margin(rw, world, Q, rule, clear, allowed, sig) if rule.prediction_rms_m > 0.0 else None
    return RuleMargins(margin, obj, dist, cap, sigma)


def sigma_margin(rw: RobotInWorld, world, Q: np.ndarray, rule: ClearanceRule, clear: Clearance,
                 allowed: AllowedContacts, sig: np.ndarray) -> SigmaMargin:
    """The smallest d / sigma(capsule) to an object that is not attachable. Exact: the ratio
    at each configuration's closest pair, R, bounds it above, and a pair can only do better
    when d < R x sigma_tip (sigma(capsule) <= sigma_tip), so those configurations are queried
    with that margin. A NaN clearance or prediction error gives a NaN ratio."""
    K = len(Q)
    best = SigmaMargin(np.inf, np.inf, np.nan, -1, -1, None)
    if not K:
        return best
    if np.isnan(clear.distance).any() or np.isnan(sig).any():
        k = int(np.nonzero(np.isnan(clear.distance) | np.isnan(sig).any(axis=1))[0][0])
        return SigmaMargin(np.nan, float(clear.distance[k]), np.nan, k, -1, clear.object_id[k])
    caps = np.clip(clear.capsule, 0, sig.shape[1] - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r0 = clear.distance / sig[np.arange(K), caps]
    r0 = np.where([o is None or o in rule.attachable_ids for o in clear.object_id], np.inf, r0)
    k0 = int(np.argmin(r0))
    bound = float(r0[k0])
    if np.isfinite(bound):    # the closest pair's ratio: found again below, kept if not beaten
        c0 = int(caps[k0])
        best = SigmaMargin(bound, float(clear.distance[k0]), float(sig[k0, c0]), k0, c0, clear.object_id[k0])
    # the query's margin is strict: a little above the bound so the bound's own pair is in
    reach = rule.prediction_rms_m * (bound if np.isfinite(bound) else SIGMA_REPORT_REACH) * (1 + 1e-9) + 1e-12
    close = np.nonzero(clear.distance < reach)[0]
    per = np.array(r0, float)          # each configuration's least ratio (an upper bound beyond reach)
    for k, c, o, d in _query_rows(rw, world, Q, close, reach, allowed):
        if o in rule.attachable_ids or not sig[k, c] > 0.0:
            continue
        ratio = d / sig[k, c]
        per[k] = min(per[k], ratio)
        if ratio < best.ratio:
            best = SigmaMargin(float(ratio), d, float(sig[k, c]), k, c, o)
    return dataclasses.replace(best, per_config=per)


#: Without a closest pair to an object that is not attachable, pairs within this many tip
#: prediction errors are searched for the sigma figure (farther: reported as beyond it).
SIGMA_REPORT_REACH = 10.0


# Knots whose nearest pair is an allowed contact are re-queried with this margin (m);
# a knot with nothing closer reports this value, a lower bound of its true clearance.
EXCLUSION_QUERY_MARGIN = 0.1


@dataclass
class AllowedContacts:
    """(capsule index, object id) pairs allowed to touch from knot ``start`` on."""

    pairs: list[tuple[int, str]] = field(default_factory=list)
    start: int = 0

    def active(self, k: int) -> bool:
        return bool(self.pairs) and k >= self.start


@dataclass
class Clearance:
    """Per-knot signed clearance (K,) in m, with the object and capsule realising it."""

    distance: np.ndarray
    object_id: list[str | None]
    capsule: np.ndarray

    def worst(self) -> int:
        return int(np.argmin(self.distance))


def clearance(rw: RobotInWorld, world, Q: np.ndarray, allowed: AllowedContacts | None = None,
              cutoff: float = np.inf) -> Clearance:
    """Minimum signed distance between the capsule chain and the scene at each knot."""
    A, B, r = rw.capsules(Q)
    d, obj, cap = world.min_distance(A, B, r, cutoff=cutoff, return_argmin=True)
    ids = world.object_ids
    obj_ids: list[str | None] = [ids[o] if o >= 0 else None for o in obj]
    if allowed is not None and allowed.pairs:
        pair_set = set(allowed.pairs)
        redo = [k for k in range(len(d)) if allowed.active(k) and (int(cap[k]), obj_ids[k]) in pair_set]
        if redo:
            idx = np.array(redo)
            batch = world.query(A[idx], B[idx], r[idx], margin=EXCLUSION_QUERY_MARGIN, exclude=allowed.pairs)
            for local, k in enumerate(redo):
                rows = np.nonzero(batch.knot == local)[0]
                if len(rows):
                    best = rows[np.argmin(batch.distance[rows])]
                    d[k] = batch.distance[best]
                    obj_ids[k] = batch.object_ids[batch.object_index[best]]
                    cap[k] = batch.capsule[best]
                else:
                    d[k] = min(EXCLUSION_QUERY_MARGIN, cutoff)
                    obj_ids[k] = None
                    cap[k] = -1
    return Clearance(np.asarray(d, dtype=float), obj_ids, np.asarray(cap))


def prickle_capsules(rw: RobotInWorld) -> list[int]:
    """Indices of the capsules that carry prickle hardware (for allowed-contact lists): the
    robot model's own (``TendrilModel.prickle_capsules``, from the hook sets' mounts, the same
    geometry the hooks are placed by), for either design."""
    return rw.model.prickle_capsules()


def max_point_motion(rw: RobotInWorld, Q: np.ndarray) -> np.ndarray:
    """(K-1,) largest displacement (m) of any backbone sample between consecutive knots."""
    P = rw.backbone(Q)
    return np.max(np.linalg.norm(np.diff(P, axis=0), axis=2), axis=1)


# Shape-limit checks allow this much (m, rad) for floating-point round trips through q(L).
LIMIT_TOLERANCE = 1e-9


def section_excess(model, Q: np.ndarray, tol: float = LIMIT_TOLERANCE, stop_tol: float | None = None,
                   axis: int = -1) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The one shape-limit rule (section lengths and bends), used by acceptance, verify and
    the rounding (planner/core/rounding.py): per section j, how far (m) its length is beyond
    ``[length_min - below, length_max + tol]`` and how far (rad) its bend magnitude is above
    ``bend_max + tol`` (signed: negative inside, the margin's opposite) for shapes Q (..., 9),
    ``axis`` the axis of Q holding the 9 values. ``below`` is ``tol``, or for an extensible
    section with ``stop_tol`` (m) the larger of the two (its solid stop: planner/core/
    acceptance.py explains the statics robot's). NaN stays NaN, which every user of these
    excesses treats as beyond the limit (``~(e <= 0)``)."""
    length, bend = [], []
    for j, sec in enumerate(model.robot.sections):
        s, b1, b2 = (np.take(Q, 3 * j + i, axis=axis) for i in range(3))
        below = tol if stop_tol is None or not sec.extensible else max(tol, stop_tol)
        # np.maximum keeps NaN (np.fmax would drop it)
        length.append(np.maximum(sec.length_min_m - below - s, s - sec.length_max_m - tol))
        bend.append(np.hypot(b1, b2) - sec.bend_max_rad - tol)
    return length, bend


def limit_violations(model, Q: np.ndarray, tol: float = LIMIT_TOLERANCE, stop_tol: float | None = None
                     ) -> list[tuple[int, str]]:
    """Shape-limit violations (section lengths and bend magnitudes, :func:`section_excess`)
    of shapes Q (K, 9): for each section and kind, its first knot and what it breaks in
    words, ordered by knot. ``stop_tol`` (m, default ``tol``): the tolerance below an
    extensible section's minimum length, its solid stop. A NaN shape breaks every limit."""
    out: list[tuple[int, str]] = []
    length, bend = section_excess(model, Q, tol, stop_tol)
    for j, sec in enumerate(model.robot.sections):
        s = Q[:, 3 * j]
        bad = np.nonzero(~(length[j] <= 0.0))[0]
        if len(bad):
            k = int(bad[0])
            out.append((k, f"{sec.name} length {s[k] * 1e3:.3f} mm outside "
                           f"[{sec.length_min_m * 1e3:g}, {sec.length_max_m * 1e3:g}] mm"))
        bad = np.nonzero(~(bend[j] <= 0.0))[0]
        if len(bad):
            k = int(bad[0])
            b = np.hypot(Q[k, 3 * j + 1], Q[k, 3 * j + 2])
            out.append((k, f"{sec.name} bend {np.rad2deg(b):.2f} deg above the limit "
                           f"{np.rad2deg(sec.bend_max_rad):g} deg"))
    return sorted(out, key=lambda v: v[0])


def within_limits(model, Q: np.ndarray, tol: float = LIMIT_TOLERANCE, times: np.ndarray | None = None,
                  stop_tol: float | None = None) -> list[str]:
    """:func:`limit_violations` as messages, located by knot index, or by time (s) when
    ``times`` is given."""
    return [f"knot {k}: {words}" if times is None else f"t = {times[k]:.3f} s: {words}"
            for k, words in limit_violations(model, Q, tol, stop_tol)]


def limit_margins(model, Q: np.ndarray) -> dict[str, float]:
    """Smallest distance of any moving section's length (m) and bend magnitude (rad) from its
    limits over shapes Q (K, 9); negative when a limit is broken. The base (fixed length) is
    left out of the length margin."""
    length, bend = np.inf, np.inf
    for j, sec in enumerate(model.robot.sections):
        s = Q[:, 3 * j]
        if sec.length_max_m > sec.length_min_m:
            length = min(length, float(np.min(np.minimum(s - sec.length_min_m, sec.length_max_m - s))))
        bend = min(bend, float(np.min(sec.bend_max_rad - np.hypot(Q[:, 3 * j + 1], Q[:, 3 * j + 2]))))
    return {"length_m": length, "bend_rad": bend}


def refine_times(t: np.ndarray, factor: int) -> np.ndarray:
    """Times subdivided ``factor`` times between consecutive knots (linear)."""
    if len(t) < 2:
        return t.copy()
    frac = np.arange(factor) / factor
    fine = (t[:-1, None] + np.diff(t)[:, None] * frac[None, :]).ravel()
    return np.append(fine, t[-1])
