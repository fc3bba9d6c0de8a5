"""Tendon pay-out <-> motor encoder counts.

Pay-out (m) of a tendon is its path length minus its length at the zero reference (every
extensible section at its zero-reference length, all straight). Counts are relative to
the zero reference: ``counts_m = sign * counts_per_m[m] * payout[tendon of motor m]``.
Rounding is deterministic: round half up, ``floor(x + 0.5)``.
Schedules are per motor (motor index order 0..8); tendon order is section-major.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from tendril_model.kinematics import TendrilModel


def round_counts(x: np.ndarray) -> np.ndarray:
    """Deterministic rounding to integer counts: half up, independent of platform.

    ``x - floor(x)`` is exact in floating point, unlike ``floor(x + 0.5)``, which rounds
    0.49999999999999994 up.
    """
    x = np.asarray(x, dtype=float)
    f = np.floor(x)
    return (f + (x - f >= 0.5)).astype(np.int64)


@dataclass(frozen=True)
class RoundingMargins:
    """Worst-case shape change (per section) that rounding every motor to whole counts can cause.

    ``length_m`` (3,): section length, m; ``bend_rad`` (3,): bend magnitude |b|, rad. A plan
    that keeps every length and bend this far inside its limit stays inside after rounding.
    """

    length_m: np.ndarray
    bend_rad: np.ndarray


@dataclass(frozen=True)
class PlanningLimits:
    """The shape limits a planner should aim inside so that the rounded schedule still holds
    the robot's limits: ``q_lower``/``q_upper`` (9,) (m for lengths, rad for the bend
    components' box) and ``bend_max_rad`` (3,) for the bend magnitude, each pulled in by the
    rounding margins. A fixed-length section (the base) keeps its exact length."""

    q_lower: np.ndarray
    q_upper: np.ndarray
    bend_max_rad: np.ndarray


# The Jacobian of q(L) varies with the configuration only through the calibration's
# length-dependent bending gain; the margins take its worst sample and this factor on top.
ROUNDING_MARGIN_SAFETY = 1.25


@dataclass(frozen=True)
class Actuation:
    """Motor-side mapping for one robot. Lengths in m, rates in counts/s."""

    model: TendrilModel

    @property
    def robot(self):  # noqa: ANN201 - the RobotDescription
        return self.model.robot

    @property
    def motor_of_tendon(self) -> np.ndarray:
        return np.array(self.robot.motor_of_tendon())

    @property
    def tendon_of_motor(self) -> np.ndarray:
        return np.argsort(self.motor_of_tendon)

    @property
    def counts_per_m(self) -> np.ndarray:
        """Per motor (motor order), counts per metre of pay-out, with the count sign."""
        return self.robot.motors.count_sign * np.array(self.robot.motors.counts_per_m)

    @property
    def rate_limit(self) -> np.ndarray:
        """Per motor count-rate limit (counts/s)."""
        return np.array(self.robot.motors.rate_limit_counts_per_s)

    def zero_lengths(self) -> np.ndarray:
        """Tendon path lengths (m, tendon order) at the zero reference."""
        return self.model.evaluate(self.model.tendon_lengths, self.model.q_reference())[0][0]

    def payout_from_lengths(self, L: np.ndarray) -> np.ndarray:
        """(K, 9) tendon lengths (tendon order) -> (K, 9) pay-out per motor (motor order), m."""
        L = np.atleast_2d(L)
        return (L - self.zero_lengths())[:, self.tendon_of_motor]

    def lengths_from_payout(self, P: np.ndarray) -> np.ndarray:
        """(K, 9) pay-out per motor (m) -> (K, 9) tendon lengths in tendon order (m)."""
        P = np.atleast_2d(P)
        return P[:, self.motor_of_tendon] + self.zero_lengths()

    def counts_exact(self, L: np.ndarray) -> np.ndarray:
        """Unrounded counts (K, 9) from tendon lengths (K, 9)."""
        return self.payout_from_lengths(L) * self.counts_per_m

    def counts_from_lengths(self, L: np.ndarray) -> np.ndarray:
        """Integer encoder targets (K, 9), motor order, deterministic rounding."""
        return round_counts(self.counts_exact(L))

    def lengths_from_counts(self, counts: np.ndarray) -> np.ndarray:
        """Tendon lengths (K, 9, tendon order, m) from counts (K, 9, motor order)."""
        return self.lengths_from_payout(np.atleast_2d(counts) / self.counts_per_m)

    def counts_from_q(self, Q: np.ndarray) -> np.ndarray:
        return self.counts_from_lengths(self.model.evaluate(self.model.tendon_lengths, Q)[0])

    def q_from_counts(self, counts: np.ndarray) -> np.ndarray:
        return self.model.evaluate(self.model.q_from_lengths, self.lengths_from_counts(counts))[0]

    @cached_property
    def rounding_margins(self) -> RoundingMargins:
        """How far rounding to counts can move each section's length (m) and bend (rad).

        Rounding moves motor m by at most half a count, so tendon path length j by
        dL_j = 0.5 / |counts_per_m| of its motor. To first order a shape component moves by
        dq_i = sum_j |dq_i/dL_j| dL_j (the exact Jacobian of the model's ``q_from_lengths``);
        the bend magnitude by at most hypot(dq_bx, dq_by). The Jacobian is sampled at the
        reference and at the corners of the length/bend box, and the largest value, times
        ROUNDING_MARGIN_SAFETY, is returned.
        """
        m = self.model
        L = ca.SX.sym("L", 9)
        jac = ca.Function("dq_dL", [L], [ca.jacobian(m.q_from_lengths(L), L)])
        dL = (0.5 / np.abs(self.counts_per_m))[self.motor_of_tendon]  # tendon order
        worst = np.zeros(9)
        for q in self._sample_configurations():
            J = np.asarray(jac(m.evaluate(m.tendon_lengths, q)[0][0]))
            worst = np.maximum(worst, np.abs(J) @ dL)
        worst *= ROUNDING_MARGIN_SAFETY
        return RoundingMargins(length_m=worst[0::3].copy(), bend_rad=np.hypot(worst[1::3], worst[2::3]))

    @cached_property
    def planning_limits(self) -> PlanningLimits:
        """The robot's shape limits pulled in by :attr:`rounding_margins`."""
        m, r = self.model, self.rounding_margins
        lo, hi = m.q_lower.copy(), m.q_upper.copy()
        bend = np.array([s.bend_max_rad for s in self.robot.sections]) - r.bend_rad
        for j, sec in enumerate(self.robot.sections):
            if sec.length_max_m > sec.length_min_m:
                lo[3 * j] += r.length_m[j]
                hi[3 * j] -= r.length_m[j]
            lo[3 * j + 1:3 * j + 3] = -bend[j]
            hi[3 * j + 1:3 * j + 3] = bend[j]
        return PlanningLimits(lo, hi, bend)

    def _sample_configurations(self) -> list[np.ndarray]:
        """The reference and the corners of every section's length range x bend directions."""
        m = self.model
        out = [m.q_reference()]
        for frac in (0.0, 1.0):
            for ang in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
                q = np.zeros(9)
                for j, sec in enumerate(self.robot.sections):
                    q[3 * j] = sec.length_min_m + frac * (sec.length_max_m - sec.length_min_m)
                    q[3 * j + 1:3 * j + 3] = sec.bend_max_rad * np.array([np.cos(ang), np.sin(ang)])
                out.append(q)
        return out

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per motor (lower, upper) count limits implied by the section length and bend limits.

        Tendon (j, i) has length sum_{k<=j} s_g,k - R_j b_g,k . n_ji, so over the feasible box
        (s within its limits, |b| <= bend max) it spans sum_k [s_min - R|b|max, s_max + R|b|max].
        """
        m = self.model
        lo_len = np.zeros(9)
        hi_len = np.zeros(9)
        secs = self.robot.sections
        geometric_range = _geometric_length_ranges(m)
        for j in range(3):
            for k in range(j + 1):
                sk = secs[k]
                cal = sk.calibration
                s_lo, s_hi = geometric_range[k]
                # g_b is affine in s, so its smallest value over the length range is at an end
                bend = sk.bend_max_rad / min(cal.bending_gain_at(sk.length_min_m),
                                             cal.bending_gain_at(sk.length_max_m))
                lo_len[3 * j:3 * j + 3] += s_lo - secs[j].tendon_radius_m * bend
                hi_len[3 * j:3 * j + 3] += s_hi + secs[j].tendon_radius_m * bend
        c_lo = self.counts_exact(lo_len)[0]
        c_hi = self.counts_exact(hi_len)[0]
        lo = np.minimum(c_lo, c_hi)
        hi = np.maximum(c_lo, c_hi)
        # rounding is monotone, so the rounded limits contain every rounded feasible count
        return round_counts(lo), round_counts(hi)


def _geometric_length_ranges(model: TendrilModel) -> np.ndarray:
    """Per section (3, 2) the geometric length range (m) the tendons see over the shown length
    limits, through the model's own inverse map (``geometric_q``, docs/model.md §9). With the
    coupling a section's geometric length depends on its own shown length and its distal
    neighbour's, affinely, so the extremes are at the corners of the length box."""
    secs = model.robot.sections
    q = ca.SX.sym("q", 9)
    geometric = ca.Function("geometric_q", [q], [model.geometric_q(q)])
    corners = np.zeros((9, 2 ** len(secs)))
    for i, lengths in enumerate(itertools.product(*[(s.length_min_m, s.length_max_m) for s in secs])):
        corners[0::3, i] = lengths
    s_g = np.asarray(geometric(corners))[0::3]          # (3, corners): the function maps over columns
    return np.column_stack([s_g.min(axis=1), s_g.max(axis=1)])
