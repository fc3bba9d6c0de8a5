"""Sequential convex collision avoidance around the OCP (TrajOpt-style, ocp.md section 4).

Each outer iteration queries the collision world along the current trajectory, keeps the
M worst contacts per knot, writes them into the NLP's fixed parameter slots (robot side
symbolic, contact data frozen), and re-solves the NLP, warm-started, inside a trust region.
Steps are accepted on the ratio of the true merit improvement (true signed distances) to
the model's predicted improvement; the L1 penalty grows when constraints stay violated.
World-frame contact data are converted to the robot base frame before they enter slots.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planner.core.robot_world import RobotInWorld
from planner.optimal.params import SCPParameters, SCPStatus
from planner.optimal.problem import SLACK_SCALE_M, SLOT_WIDTH, OCProblem, Parameters


@dataclass
class ContactSet:
    """Per knot, up to M contacts: true distance (m), slot parameters (robot frame)."""

    distance: np.ndarray      # (M, N+1), +inf where unused
    slots: np.ndarray         # (SLOT_WIDTH, M (N+1))
    d_safe: np.ndarray        # (M, N+1)
    query_time_s: float


@dataclass
class SCPResult:
    status: SCPStatus
    z: np.ndarray
    iterations: int
    solves: int
    merit: float
    max_violation_m: float
    min_distance_m: float
    time_query_s: float
    time_solve_s: float
    history: list[dict] = field(default_factory=list)


class CollisionLinearizer:
    """Turns collision-world contacts along a trajectory into OCP slot parameters."""

    def __init__(self, problem: OCProblem, rw: RobotInWorld, world, params: SCPParameters,
                 target_feature: str | None = None) -> None:
        self.problem = problem
        self.rw = rw
        self.world = world
        self.params = params
        self.target = target_feature
        lay = problem.model.layout
        self.cap_section = lay.section
        self.cap_f0 = lay.frac_start
        self.cap_f1 = lay.frac_end

    def contacts(self, X: np.ndarray) -> ContactSet:
        t0 = time.perf_counter()
        prm = self.params
        M, N1 = self.problem.lay.M, self.problem.lay.N + 1
        A, B, r = self.rw.capsules(X.T)
        margin = prm.d_safe_m + prm.clearance_buffer_m
        batch = self.world.query(A, B, r, margin=margin)
        dist = np.full((M, N1), np.inf)
        dsafe = np.full((M, N1), prm.d_safe_m)
        slots = np.zeros((SLOT_WIDTH, M * N1))
        slots[6, :] = -1.0  # inactive: n = 0, rhs = -1 -> trivially satisfied
        if len(batch):
            sec_of_cap = self.cap_section[batch.capsule]
            order = np.lexsort((batch.distance, sec_of_cap, batch.knot))
            Rt = self.rw.rotation.T
            slot_sec = self.problem.slot_sections
            slot_start = {j: int(np.nonzero(slot_sec == j)[0][0]) for j in np.unique(slot_sec)}
            slot_count = {j: int(np.sum(slot_sec == j)) for j in slot_start}
            used: dict[tuple[int, int], int] = {}
            picked: list[tuple[int, int, int, int]] = []  # (row, knot, slot, section)
            for row in order:
                k = int(batch.knot[row])
                c = int(batch.capsule[row])
                j = int(self.cap_section[c])
                if j not in slot_start:
                    continue  # a fixed section: nothing to linearise
                n_used = used.get((k, j), 0)
                if n_used >= slot_count[j]:
                    continue
                used[(k, j)] = n_used + 1
                picked.append((int(row), k, slot_start[j] + n_used, j))
            rows = np.array([p[0] for p in picked], dtype=int)
            knots = np.array([p[1] for p in picked], dtype=int)
            cols = np.array([p[2] for p in picked], dtype=int) + M * knots
            secs = np.array([p[3] for p in picked], dtype=int)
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
            ds = np.array([prm.d_safe_target_m if o == self.target else prm.d_safe_m for o in obj])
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
            slots[0:3, cols] = n_r.T
            slots[3:6, cols] = w_r.T
            slots[6, cols] = lin_now - batch.distance[rows] + ds
            slots[7, cols] = sigma
            slot_i = cols - M * knots
            dist[slot_i, knots] = batch.distance[rows]
            dsafe[slot_i, knots] = ds
        return ContactSet(dist, slots, dsafe, time.perf_counter() - t0)


def true_merit(problem: OCProblem, z: np.ndarray, p: Parameters, cs: ContactSet, mu: float,
               buffer_m: float, clearance_weight: float) -> tuple[float, float]:
    """cost + clearance reward + mu * sum of true violations; returns (merit, max violation m)."""
    cost, _, _ = problem.objective(z, p.vector())
    viol = np.maximum(0.0, cs.d_safe - cs.distance)
    viol[~np.isfinite(viol)] = 0.0
    gap = np.maximum(0.0, cs.d_safe + buffer_m - cs.distance)
    gap[~np.isfinite(gap)] = 0.0
    M, N1 = cs.distance.shape
    reward = clearance_weight * float(np.sum((gap / buffer_m) ** 2)) / (M * N1)
    return float(cost) + reward + mu * float(viol.sum()) / SLACK_SCALE_M, float(viol.max(initial=0.0))


def model_merit(problem: OCProblem, z: np.ndarray, p: Parameters) -> float:
    """The subproblem's objective at z with the slacks projected onto their bounds (IPOPT may
    return them a hair below zero)."""
    lay = problem.lay
    zc = z.copy()
    zc[lay.nx + lay.nu:] = np.maximum(zc[lay.nx + lay.nu:], 0.0)
    return float(sum(float(v) for v in problem.objective(zc, p.vector())))


def solve_scp(problem: OCProblem, lin: CollisionLinearizer, params: Parameters, z0: np.ndarray,
              prm: SCPParameters, progress: Callable[[str], None] | None = None) -> SCPResult:
    """Run the outer loop from the initial guess z0; returns the best accepted iterate."""
    t_start = time.perf_counter()
    lay = problem.lay
    z = z0.copy()
    X, _, _ = lay.split(z)
    cs = lin.contacts(X)
    t_query = cs.query_time_s
    t_solve = 0.0
    mu = prm.initial_merit_coeff
    increases = 0
    trust = prm.initial_trust_box_size
    params.slots = cs.slots
    params.mu = mu
    merit, viol = true_merit(problem, z, params, cs, mu, prm.clearance_buffer_m, problem.opt.weights.clearance)
    warm = None
    history: list[dict] = []
    status = SCPStatus.ITERATION_LIMIT
    solves = 0
    it = 0
    for it in range(1, prm.max_iterations + 1):
        params.slots = cs.slots
        params.mu = mu
        X, _, _ = lay.split(z)
        lbx, ubx = problem.bounds(X, trust, params.q0)
        ts = time.perf_counter()
        z_start = problem.with_feasible_slacks(np.clip(z, lbx, ubx), params)
        z_new, f_model, stats, mult = problem.solve(z_start, params, lbx, ubx, warm)
        t_solve += time.perf_counter() - ts
        solves += 1
        ok_solve = bool(stats.get("success")) or stats.get("return_status") == "Solved_To_Acceptable_Level"
        if not ok_solve:
            history.append({"iteration": it, "solver": stats.get("return_status"), "trust": trust})
            trust *= prm.trust_shrink_ratio
            warm = None
            if trust < prm.min_trust_box_size:
                status = SCPStatus.SOLVER_FAILED
                break
            continue
        X_new, _, _ = lay.split(z_new)
        cs_new = lin.contacts(X_new)
        t_query += cs_new.query_time_s
        merit_new, viol_new = true_merit(problem, z_new, params, cs_new, mu, prm.clearance_buffer_m,
                                         problem.opt.weights.clearance)
        predicted = merit - model_merit(problem, z_new, params)
        actual = merit - merit_new
        ratio = actual / predicted if predicted > 1e-12 else (1.0 if actual >= -1e-12 else -1.0)
        accepted = ratio > prm.improve_ratio_threshold or (predicted <= 1e-12 and actual >= -1e-12)
        history.append({"iteration": it, "merit": merit_new, "predicted": predicted, "actual": actual,
                        "ratio": ratio, "accepted": bool(accepted), "trust": trust, "mu": mu,
                        "max_violation_m": viol_new, "min_distance_m": float(np.min(cs_new.distance)),
                        "ipopt_iterations": int(stats.get("iter_count", -1))})
        if progress:
            pen = max(0.0, -float(np.min(cs_new.distance)))
            progress(f"collision iteration {it}: merit {merit_new:.5g}, max penetration {pen * 1e3:.2f} mm, "
                     f"violation {viol_new * 1e3:.2f} mm, trust {trust:.3g}"
                     + ("" if accepted else " (rejected)"))
        small = predicted < prm.min_approx_improve or predicted < prm.min_approx_improve_frac * abs(merit)
        if accepted:
            z, cs, merit, viol = z_new, cs_new, merit_new, viol_new
            warm = mult
            trust = min(trust * prm.trust_expand_ratio, 4.0)
        else:
            trust *= prm.trust_shrink_ratio
        if small or trust < prm.min_trust_box_size:
            if viol <= prm.cnt_tolerance_m:
                status = SCPStatus.CONVERGED
                break
            if increases >= prm.max_merit_coeff_increases:
                status = SCPStatus.PENALTY_LIMIT
                break
            mu *= prm.merit_coeff_increase_ratio
            increases += 1
            trust = max(trust, prm.initial_trust_box_size * 0.1)
            merit, viol = true_merit(problem, z, params, cs, mu, prm.clearance_buffer_m,
                                     problem.opt.weights.clearance)
    del t_start
    return SCPResult(status=status, z=z, iterations=it, solves=solves, merit=merit, max_violation_m=viol,
                     min_distance_m=float(np.min(cs.distance)), time_query_s=t_query, time_solve_s=t_solve,
                     history=history)
