"""Tendon pay-out <-> motor encoder counts.

Pay-out (m) of a tendon is its path length minus its length at the zero reference (every
extensible section at its zero-reference length, all straight). Counts are relative to
the zero reference: ``counts_m = sign * counts_per_m[m] * payout[tendon of motor m]``.
Rounding is deterministic: round half up, ``floor(x + 0.5)``.
Schedules are per motor (motor index order 0..8); tendon order is section-major.
"""

from __future__ import annotations

from dataclasses import dataclass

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

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per motor (lower, upper) count limits implied by the section length and bend limits.

        Tendon (j, i) has length sum_{k<=j} s_g,k - R_j b_g,k . n_ji, so over the feasible box
        (s within its limits, |b| <= bend max) it spans sum_k [s_min - R|b|max, s_max + R|b|max].
        """
        m = self.model
        lo_len = np.zeros(9)
        hi_len = np.zeros(9)
        secs = self.robot.sections
        for j in range(3):
            for k in range(j + 1):
                sk = secs[k]
                cal = sk.calibration
                z, g_e = cal.zero_length_m, cal.extension_gain
                s_lo = z + (sk.length_min_m - z) / g_e
                s_hi = z + (sk.length_max_m - z) / g_e
                # g_b is affine in s, so its smallest value over the length range is at an end
                bend = sk.bend_max_rad / min(cal.bending_gain_at(sk.length_min_m),
                                             cal.bending_gain_at(sk.length_max_m))
                lo_len[3 * j:3 * j + 3] += s_lo - secs[j].tendon_radius_m * bend
                hi_len[3 * j:3 * j + 3] += s_hi + secs[j].tendon_radius_m * bend
        del m
        c_lo = self.counts_exact(lo_len)[0]
        c_hi = self.counts_exact(hi_len)[0]
        lo = np.minimum(c_lo, c_hi)
        hi = np.maximum(c_lo, c_hi)
        # rounding is monotone, so the rounded limits contain every rounded feasible count
        return round_counts(lo), round_counts(hi)
