"""Sequential convex collision avoidance around the OCP (TrajOpt-style, docs/ocp.md section 4).

Each outer iteration queries the collision world along the current trajectory, keeps the
M worst contacts per knot, writes them into the NLP's fixed parameter slots (robot side
symbolic, contact data frozen), and re-solves the NLP, warm-started, inside a trust region.
Steps are accepted on the ratio of the true merit improvement (true signed distances) to
the model's predicted improvement; the L1 penalty grows when constraints stay violated.
World-frame contact data are converted to the robot base frame before they enter slots.
Every setting is a ``SolverSettings`` field; progress goes to the ``progress`` callback.
Units: SI (m, s); merits are in objective units (O(1), see planner.optimal.params).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.core.evaluation import RULE_FRACTION, ClearanceRule, capsule_sigma_m
from planner.core.robot_world import RobotInWorld
from planner.optimal.params import SCPResult, SCPStatus, SolverSettings
from planner.optimal.problem import SLOT_WIDTH, OCProblem, Parameters


@dataclass
class ContactSet:
    """Per knot, up to M contacts: true distance (m), slot parameters (robot frame)."""

    distance: np.ndarray      # (M, N+1), +inf where unused
    slots: np.ndarray         # (SLOT_WIDTH, M (N+1))
    d_safe: np.ndarray        # (M, N+1)
    query_time_s: float


class CollisionLinearizer:
    """Turns collision-world contacts along a trajectory into OCP slot parameters."""

    def __init__(self, problem: OCProblem, rw: RobotInWorld, world, settings: SolverSettings,
                 d_safe_overrides: dict[str, float] | None = None, sigma_rule: ClearanceRule | None = None) -> None:
        """``d_safe_overrides``: {object id: safety distance (m)} of the objects kept at other
        than ``settings.d_safe_m`` (the attachable features, ClearanceRule.overrides).
        ``sigma_rule``: the acceptance rule whose k-sigma part the plan keeps (docs/margins.md):
        each contact with an object that is not attachable targets at least k x its capsule's
        prediction error plus the headroom the acceptance leaves below ``d_safe_m``
        (1 - RULE_FRACTION of it, for the approach between knots)."""
        self.problem = problem
        self.rw = rw
        self.world = world
        self.settings = settings
        self.d_safe_of = dict(d_safe_overrides or {})
        self.sigma_rule = sigma_rule if sigma_rule is not None and sigma_rule.sigma_active else None
        self.headroom_m = (1.0 - RULE_FRACTION) * settings.d_safe_m
        lay = problem.model.layout
        self.cap_section = lay.section
        self.cap_f0 = lay.frac_start
        self.cap_f1 = lay.frac_end

    def contacts(self, X: np.ndarray) -> ContactSet:
        """The worst contacts per knot and moving section along states X (9, N+1), as slots."""
        t0 = time.perf_counter()
        prm = self.settings
        M, N1 = self.problem.lay.M, self.problem.lay.N + 1
        A, B, r = self.rw.capsules(X.T)
        sig_need = 0.0 if self.sigma_rule is None else \
            self.sigma_rule.uncertainty_k * self.sigma_rule.prediction_rms_m + self.headroom_m
        margin = max([prm.d_safe_m, sig_need, *self.d_safe_of.values()]) + self.problem.settings.clearance_buffer_m
        batch = self.world.query(A, B, r, margin=margin)
        dist = np.full((M, N1), np.inf)
        dsafe = np.full((M, N1), prm.d_safe_m)
        slots = np.zeros((SLOT_WIDTH, M * N1))
        slots[6, :] = -1.0  # inactive: n = 0, rhs = -1 -> trivially satisfied
        if len(batch):
            rows, knots, slot_i, secs = self._pick(batch)
            cols = slot_i + M * knots
            slots[:, cols], ds = self._slot_values(X, A, B, r, batch, rows, knots, secs)
            dist[slot_i, knots] = batch.distance[rows]
            dsafe[slot_i, knots] = ds
        return ContactSet(dist, slots, dsafe, time.perf_counter() - t0)

    def _pick(self, batch) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per knot and moving section, its slots' worth of the closest contacts: (query rows,
        knots, slot indices within the knot, sections)."""
        sec_of_cap = self.cap_section[batch.capsule]
        order = np.lexsort((batch.distance, sec_of_cap, batch.knot))
        slot_sec = self.problem.slot_sections
        slot_start = {j: int(np.nonzero(slot_sec == j)[0][0]) for j in np.unique(slot_sec)}
        slot_count = {j: int(np.sum(slot_sec == j)) for j in slot_start}
        used: dict[tuple[int, int], int] = {}
        picked: list[tuple[int, int, int, int]] = []  # (row, knot, slot, section)
        for row in order:
            k = int(batch.knot[row])
            j = int(self.cap_section[int(batch.capsule[row])])
            if j not in slot_start:
                continue  # a fixed section: nothing to linearise
            n_used = used.get((k, j), 0)
            if n_used >= slot_count[j]:
                continue
            used[(k, j)] = n_used + 1
            picked.append((int(row), k, slot_start[j] + n_used, j))
        out = np.array(picked, dtype=int).reshape(-1, 4)
        return out[:, 0], out[:, 1], out[:, 2], out[:, 3]

    def _slot_values(self, X, A, B, r, batch, rows, knots, secs) -> tuple[np.ndarray, np.ndarray]:
        """(SLOT_WIDTH, len(rows)) slot parameters (robot frame) and each contact's d_safe (m)."""
        prm = self.settings
        caps = batch.capsule[rows]
        n = batch.normal[rows]
        rc = r[knots, caps]
        axis_pt = batch.witness_robot[rows] + rc[:, None] * n
        a, b = A[knots, caps], B[knots, caps]
        ab = b - a
        tau = np.clip(np.einsum("ij,ij->i", axis_pt - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300),
                      0.0, 1.0)
        sigma = self.cap_f0[caps] + tau * (self.cap_f1[caps] - self.cap_f0[caps])
        obj = [batch.object_ids[i] for i in batch.object_index[rows]]
        ds = np.array([self.d_safe_of.get(o, prm.d_safe_m) for o in obj])
        if self.sigma_rule is not None and len(rows):
            rule = self.sigma_rule
            sig = capsule_sigma_m(self.problem.model, X.T, rule)[knots, caps]
            plain = np.array([o not in rule.attachable_ids for o in obj], bool)
            ds = np.where(plain, np.maximum(ds, rule.uncertainty_k * sig + self.headroom_m), ds)
        Rt = self.rw.rotation.T
        n_r = n @ Rt.T
        w_r = (batch.witness_scene[rows] - self.rw.position) @ Rt.T
        # The slot measures the arc point p(q, sigma); choose its right-hand side so that
        # at the linearisation point the slot's margin equals the true distance minus
        # d_safe exactly (the arc point and the capsule axis differ by the chord error).
        p_arc = np.zeros((len(rows), 3))
        model = self.problem.model
        for j in np.unique(secs):
            sel = secs == j
            p_arc[sel] = model.evaluate(model.section_frame[j], X.T[knots[sel]], sigma[sel, None])[0]
        lin_now = np.einsum("ij,ij->i", n_r, p_arc - w_r)
        values = np.vstack([n_r.T, w_r.T, lin_now - batch.distance[rows] + ds, sigma])
        return values, ds


def true_merit(problem: OCProblem, z: np.ndarray, p: Parameters, cs: ContactSet) -> tuple[float, float]:
    """cost + clearance reward + mu * sum of true violations; returns (merit, max violation m)."""
    ps = problem.settings
    buffer_m = ps.clearance_buffer_m
    cost, _, _ = problem.objective(z, problem.lay.parameter_vector(p))
    viol = np.maximum(0.0, cs.d_safe - cs.distance)
    viol[~np.isfinite(viol)] = 0.0
    gap = np.maximum(0.0, cs.d_safe + buffer_m - cs.distance)
    gap[~np.isfinite(gap)] = 0.0
    M, N1 = cs.distance.shape
    reward = ps.weights.clearance * float(np.sum((gap / buffer_m) ** 2)) / (M * N1)
    return float(cost) + reward + p.mu * float(viol.sum()) / ps.slack_scale_m, float(viol.max(initial=0.0))


def model_merit(problem: OCProblem, z: np.ndarray, p: Parameters) -> float:
    """The subproblem's objective at z with the slacks projected onto their bounds (IPOPT may
    return them a hair below zero)."""
    zc = np.array(z, dtype=float, copy=True)
    slack = problem.lay.variables.flat("slack")
    zc[slack] = np.maximum(zc[slack], 0.0)
    return float(sum(float(v) for v in problem.objective(zc, problem.lay.parameter_vector(p))))


@dataclass
class _Iterate:
    """The loop's accepted point: decision vector, its contacts, true merit and violation (m)."""

    z: np.ndarray
    cs: ContactSet
    merit: float
    viol: float


def _report(progress: Callable[[str], None] | None, it: int, merit: float, viol: float, cs: ContactSet,
            trust: float, accepted: bool) -> None:
    if progress:
        pen = max(0.0, -float(np.min(cs.distance)))
        progress(f"collision iteration {it}: merit {merit:.5g}, max penetration {pen * 1e3:.2f} mm, "
                 f"violation {viol * 1e3:.2f} mm, trust {trust:.3g}" + ("" if accepted else " (rejected)"))


def _step_quality(prm: SolverSettings, predicted: float, actual: float) -> tuple[float, bool]:
    """(actual / predicted improvement, accepted?); changes within the noise floor count as none."""
    eps = prm.merit_noise_floor
    ratio = actual / predicted if predicted > eps else (1.0 if actual >= -eps else -1.0)
    return ratio, ratio > prm.improve_ratio_threshold or (predicted <= eps and actual >= -eps)


def solve_scp(problem: OCProblem, lin: CollisionLinearizer, params: Parameters, z0: np.ndarray,
              prm: SolverSettings, progress: Callable[[str], None] | None = None) -> SCPResult:
    """Run the outer loop from the initial guess z0; returns the best accepted iterate.

    ``params`` and ``z0`` are not changed: each solve gets a copy of ``params`` with the
    current collision slots and penalty."""
    lay = problem.lay
    cs = lin.contacts(lay.split(z0)[0])
    t_query, t_solve = cs.query_time_s, 0.0
    mu, increases, trust = prm.initial_merit_coeff, 0, prm.initial_trust_box_size
    p = dataclasses.replace(params, slots=cs.slots, mu=mu)
    cur = _Iterate(np.array(z0, dtype=float, copy=True), cs, *true_merit(problem, z0, p, cs))
    warm, history, status, solves, it = None, [], SCPStatus.ITERATION_LIMIT, 0, 0
    for it in range(1, prm.max_iterations + 1):
        p = dataclasses.replace(params, slots=cur.cs.slots, mu=mu)
        lbx, ubx = problem.bounds(lay.split(cur.z)[0], trust, p.q0)
        ts = time.perf_counter()
        z_start = problem.with_feasible_slacks(np.clip(cur.z, lbx, ubx), p)
        z_new, _, stats, mult = problem.solve(z_start, p, lbx, ubx, warm)
        t_solve += time.perf_counter() - ts
        solves += 1
        if not (bool(stats.get("success")) or stats.get("return_status") == "Solved_To_Acceptable_Level"):
            history.append({"iteration": it, "solver": stats.get("return_status"), "trust": trust})
            trust *= prm.trust_shrink_ratio
            warm = None
            if trust < prm.min_trust_box_size:
                status = SCPStatus.SOLVER_FAILED
                break
            continue
        cs_new = lin.contacts(lay.split(z_new)[0])
        t_query += cs_new.query_time_s
        merit_new, viol_new = true_merit(problem, z_new, p, cs_new)
        predicted = cur.merit - model_merit(problem, z_new, p)
        actual = cur.merit - merit_new
        ratio, accepted = _step_quality(prm, predicted, actual)
        history.append({"iteration": it, "merit": merit_new, "predicted": predicted, "actual": actual,
                        "ratio": ratio, "accepted": bool(accepted), "trust": trust, "mu": mu,
                        "max_violation_m": viol_new, "min_distance_m": float(np.min(cs_new.distance)),
                        "ipopt_iterations": int(stats.get("iter_count", -1))})
        _report(progress, it, merit_new, viol_new, cs_new, trust, accepted)
        small = predicted < prm.min_approx_improve or predicted < prm.min_approx_improve_frac * abs(cur.merit)
        if accepted:
            cur, warm = _Iterate(z_new, cs_new, merit_new, viol_new), mult
            trust = min(trust * prm.trust_expand_ratio, prm.max_trust_box_size)
        else:
            trust *= prm.trust_shrink_ratio
        if small or trust < prm.min_trust_box_size:
            if cur.viol <= prm.cnt_tolerance_m:
                status = SCPStatus.CONVERGED
                break
            if increases >= prm.max_merit_coeff_increases:
                status = SCPStatus.PENALTY_LIMIT
                break
            mu *= prm.merit_coeff_increase_ratio
            increases += 1
            trust = max(trust, prm.initial_trust_box_size * prm.trust_reset_fraction)
            cur.merit, cur.viol = true_merit(problem, cur.z, dataclasses.replace(p, mu=mu), cur.cs)
    return SCPResult(status=status, z=cur.z, iterations=it, solves=solves, merit=cur.merit, max_violation_m=cur.viol,
                     min_distance_m=float(np.min(cur.cs.distance)), time_query_s=t_query, time_solve_s=t_solve,
                     history=history, params=dataclasses.replace(params, slots=cur.cs.slots, mu=mu))
