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
an attachable feature.
"""

from __future__ import annotations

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


@dataclass(frozen=True)
class SafetyDistances:
    """The two safety distances of a request (m): ``d_safe_m`` to every scene object,
    ``d_safe_attachable_m`` to attachable features (which the prickles are meant to touch;
    below the robot's capture distance so that a contact is possible)."""

    d_safe_m: float = 0.008
    d_safe_attachable_m: float = 0.002

    def __post_init__(self) -> None:
        # a zero safety distance turns acceptance into penetration-only (issue 21): refused
        for name in ("d_safe_m", "d_safe_attachable_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: expected a positive finite distance in m, got {v!r}")

    def to_json(self) -> dict[str, float]:
        return {"d_safe_m": self.d_safe_m, "d_safe_attachable_m": self.d_safe_attachable_m}


@dataclass(frozen=True)
class ClearanceRule:
    """The required clearance (m) per scene object: ``attachable_m`` for the ids in
    ``attachable_ids``, ``default_m`` for every other object. The default rule (all zero)
    only refuses penetration, as plans recorded before the rule existed were checked."""

    default_m: float = 0.0
    attachable_m: float = 0.0
    attachable_ids: tuple[str, ...] = ()

    @classmethod
    def for_features(cls, distances: SafetyDistances, features) -> ClearanceRule:
        """The planner's rule in a scene whose attachable features are ``features`` (objects
        with ``id``): ``d_safe_m`` to every object, ``d_safe_attachable_m`` to those."""
        return cls(distances.d_safe_m, distances.d_safe_attachable_m, tuple(sorted(f.id for f in features)))

    @classmethod
    def for_acceptance(cls, distances: SafetyDistances, features) -> ClearanceRule:
        """The acceptance check's rule: ``RULE_FRACTION`` x ``d_safe_m`` to every object that
        is not attachable, and no penetration of an attachable feature (the prickles are meant
        to touch it: a plan that brushes a bar between knots, closer than the planner's
        ``d_safe_attachable_m``, is the contact the task is after)."""
        return cls(RULE_FRACTION * distances.d_safe_m, 0.0, tuple(sorted(f.id for f in features)))

    def required_m(self, object_id: str | None) -> float:
        """The safety distance (m) the robot must keep from ``object_id``."""
        return self.attachable_m if object_id in self.attachable_ids else self.default_m

    def overrides(self) -> dict[str, float]:
        """{object id: safety distance (m)} of the objects whose distance is not ``default_m``."""
        return {i: self.attachable_m for i in self.attachable_ids if self.attachable_m != self.default_m}

    def to_json(self) -> dict:
        return {"d_safe_m": self.default_m, "d_safe_attachable_m": self.attachable_m,
                "attachable_ids": list(self.attachable_ids)}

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
        return cls(default, attach, tuple(ids))

    def words(self) -> str:
        """The rule in words (verify's verdict and the C header's comment)."""
        text = f"every checked configuration at least {self.default_m * 1e3:g} mm from every scene object"
        if self.attachable_ids:
            near = "no penetration of" if self.attachable_m == 0.0 else f"{self.attachable_m * 1e3:g} mm from"
            text += f", except {near} the attachable features {', '.join(self.attachable_ids)}"
        return text


@dataclass
class RuleMargins:
    """Per configuration (K,), the smallest clearance minus required clearance (m) over the
    objects, and the object, its clearance (m) and the capsule realising it (None / nan / -1
    where no object is within the largest required distance)."""

    margin: np.ndarray
    object_id: list[str | None]
    distance: np.ndarray
    capsule: np.ndarray

    def worst(self) -> int:
        return int(np.argmin(self.margin))


def rule_margins(rw: RobotInWorld, world, Q: np.ndarray, rule: ClearanceRule, clear: Clearance,
                 allowed: AllowedContacts | None = None) -> RuleMargins:
    """The clearance rule's margins of shapes Q (K, 9): only configurations whose clearance
    ``clear`` (from :func:`clearance`, same Q and allowed contacts) is below the largest
    required distance are queried per object; allowed contacts are excluded from their start on."""
    K = len(Q)
    need = max(rule.default_m, rule.attachable_m)
    margin = np.full(K, np.inf)
    obj: list[str | None] = [None] * K
    dist = np.full(K, np.nan)
    cap = np.full(K, -1)
    close = np.nonzero(clear.distance < need)[0] if need > 0 else np.zeros(0, int)
    if len(close):
        A, B, r = rw.capsules(Q[close])
        allowed = allowed or AllowedContacts()
        for active in (False, True):
            sel = np.array([allowed.active(int(k)) == active for k in close], bool)
            if not sel.any():
                continue
            batch = world.query(A[sel], B[sel], r[sel], margin=need,
                                exclude=allowed.pairs if active else ())
            knots = close[sel]
            for row in range(len(batch)):
                k = int(knots[int(batch.knot[row])])
                o = batch.object_ids[batch.object_index[row]]
                m = float(batch.distance[row]) - rule.required_m(o)
                # NaN is the worst margin and stays (never replaced by a number)
                if not np.isnan(margin[k]) and (np.isnan(m) or m < margin[k]):
                    margin[k], obj[k], dist[k], cap[k] = m, o, float(batch.distance[row]), int(batch.capsule[row])
    # a configuration without a numeric clearance has no margin either (never a pass)
    margin[np.isnan(clear.distance)] = np.nan
    return RuleMargins(margin, obj, dist, cap)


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
