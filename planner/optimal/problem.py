"""The optimal-control problem, built once as a parametric CasADi NLP (docs/ocp.md sections 1-4).

Knots k = 0..N with a step dt (a parameter: one built problem serves every horizon). State
x_k = q_k (9: per section s, b_x, b_y; SI); control u_k = the nine tendon path strain
rates (1/s), piecewise constant. Dynamics are the exact discrete map of tendril_model
(``TendrilModel.step``: L' = L exp(u dt), q' = M^-1 L'), imposed as multiple-shooting
gaps. Everything that changes between solves (initial state, reference, collision slots,
penalty, trust region centre and size) is a parameter or a bound: the NLP is never
rebuilt.

Robot-frame quantities only: the caller transforms contact normals and witness points
from the world into the robot base frame before filling the slots.

Collision slots: M per knot, each bound to one moving section (``slot_sections``) and
holding the linearised signed distance
``n . (p(q_k, sigma, section) - w) >= rhs - t`` with t >= 0 penalised (L1, weight mu),
and a hinge-squared clearance reward on the same linearised margin up to ``rhs + buffer``.

The file reads in the order of CasADi's race_car.py: layout (variables, parameters and
constraint blocks, named once), stage kinematics, objective terms, dynamics, path
constraints, collision slots, boundary conditions, solver; then the numeric helpers.
"""

from __future__ import annotations

import functools
import operator
from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

from planner.core.schedule import motor_speed_m_per_s
from planner.optimal.costs import knot_coefficients, knot_residual, terminal_residual
from planner.optimal.hessian import linear_gauss_newton, reference_hessian, stagewise_hessian
from planner.optimal.hessian import stage_functions as hessian_stage_functions
from planner.optimal.jacobian import constraint_vector, stagewise_gradient, stagewise_jacobian
from planner.optimal.jacobian import stage_functions as jacobian_stage_functions
from planner.optimal.keys import problem_key
from planner.optimal.layout import Block, Stack
from planner.optimal.params import Q_SCALE, ProblemSettings
from tendril_model import Actuation, TendrilModel
from tendril_model.compiled import compiled_group

SLOT_WIDTH = 8  # one collision slot's parameters: n (3), w (3), rhs, sigma


# ----------------------------------------------------------------------------- layout
@dataclass
class Parameters:
    """Numeric values of every NLP parameter (robot frame, SI); ``Layout.parameters`` names
    the same fields, in this order, with their sizes."""

    q0: np.ndarray            # (9,) initial state; also the value of the fixed components
    ref: np.ndarray           # (3, N+1) tip reference, m
    ref_weight: np.ndarray    # (N+1,) tracking weight per knot
    qref: np.ndarray          # (9, N+1) shape reference
    slots: np.ndarray         # (SLOT_WIDTH, M (N+1)) collision slots, knot after knot
    mu: float                 # L1 penalty per metre of slack
    hook_select: np.ndarray   # (H,) one-hot: the engaging hook
    target: np.ndarray        # (6,) hook point (m) and lever * hook direction (ProblemSettings)
    target_tol: float         # terminal distance tolerance, m
    terminal_active: float    # 1 for attach, 0 for circumnutation
    dt: float                 # knot step, s


class Layout:
    """Every parameter, decision variable and constraint block of the NLP, named once.

    ``order`` ("blocks" or "stages", planner.optimal.layout) places the decision variables
    and the constraints; parameters are always block after block.
    """

    def __init__(self, N: int, M: int, H: int, bend_blocks: tuple[tuple[int, str], ...],
                 order: str = "blocks") -> None:
        self.N, self.M, self.H = N, M, H
        self.bend_blocks = bend_blocks  # (section index, constraint block name) of each bending section
        self.parameters = Stack([
            Block("q0", 9), Block("ref", 3, N + 1), Block("ref_weight", 1, N + 1), Block("qref", 9, N + 1),
            Block("slots", SLOT_WIDTH * M, N + 1), Block("mu", 1), Block("hook_select", H), Block("target", 6),
            Block("target_tol", 1), Block("terminal_active", 1), Block("dt", 1)])
        if list(self.parameters.blocks) != [f.name for f in fields(Parameters)]:
            raise AssertionError("Layout.parameters and Parameters must name the same fields in the same order")
        self.variables = Stack([Block("x", 9, N + 1), Block("u", 9, N), Block("slack", M, N + 1)], order)
        self.constraints = Stack([
            Block("gap", 9, N), *(Block(name, 1, N + 1) for _, name in bend_blocks), Block("rate", 9, N),
            Block("terminal", 1, 1, first_knot=N), Block("collision", M, N + 1)], order)
        # rows whose curvature enters the Gauss-Newton Hessian: all but the collision slots
        self.curved_rows = np.sort(np.concatenate([self.constraints.flat(b) for b in self.constraints.blocks
                                                   if b != "collision"]))

    @property
    def n(self) -> int:
        return self.variables.n

    def parameter_vector(self, p: Parameters) -> np.ndarray:
        return self.parameters.join({name: getattr(p, name) for name in self.parameters.blocks})

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(X (9, N+1), U (9, N), S (M, N+1)) of a decision vector."""
        v = self.variables.split(z)
        return v["x"], v["u"], v["slack"]

    def join(self, X: np.ndarray, U: np.ndarray, S: np.ndarray) -> np.ndarray:
        return self.variables.join({"x": X, "u": U, "slack": S})


class OCProblem:
    """The NLP, its solvers (a cold IPOPT and a warm-started IPOPT), bounds and helpers."""

    def __init__(self, model: TendrilModel, settings: ProblemSettings, moving: np.ndarray,
                 order: str = "blocks") -> None:
        self.model = model
        self.settings = settings
        self.moving = np.asarray(moving, bool)  # (9,) which q components may change
        N = settings.knots - 1
        per = settings.contacts_per_knot
        # each slot belongs to one section; a fixed section gets none (nothing can move it)
        self.slot_sections = np.array([j for j in range(3) if self.moving[3 * j:3 * j + 3].any()
                                       for _ in range(per)], dtype=int)
        self.H = len(model.prickle_names)
        # the limits pulled in by the worst effect of rounding to counts (docs/acceptance.md)
        self.limits = Actuation(model).planning_limits
        bends = tuple((j, f"bend_{model.robot.sections[j].name}") for j in range(3) if self.moving[3 * j + 1])
        self.lay = Layout(N, len(self.slot_sections), self.H, bends, order)
        self.z = ca.MX.sym("z", self.lay.n)
        self.p = ca.MX.sym("p", self.lay.parameters.n)
        v, par = self.lay.variables.symbolic(self.z), self.lay.parameters.symbolic(self.p)
        self._stage_functions()
        # every per-knot SX function the NLP maps, interpreted (for CasADi's AD: the NLP's own
        # objective and constraints) and compiled where possible (the derivatives IPOPT calls)
        self.stage_functions = {"stage": self.stage_fn, **jacobian_stage_functions(self),
                                **hessian_stage_functions(self)}
        key = problem_key(self, knots=False, solver_options=False, tag="ocp stages")
        self.fast_functions, self.compile_report = (compiled_group(self.stage_functions, "ocp_stages", key=key)
                                                    if settings.compiled else (self.stage_functions, None))
        margins = self.stage_fn.map(N + 1)(v["x"], par["q0"], self._slots(par))[1]
        residuals, r_clear = self._objective_terms(v, par)
        # FATROP: the same problem lifted stage by stage (planner.optimal.fatrop); IPOPT stays
        # the fallback (no C compiler) and the reference
        self.stage_problem, self.solver_name, self.solver_note = None, "ipopt", ""
        if settings.solver == "fatrop":
            from planner.optimal.fatrop import StageProblem

            stage = StageProblem(self)
            if stage.solver is None:
                self.solver_note = f"fatrop unavailable, IPOPT used: {stage.compile_report.reason}"
            else:
                self.stage_problem, self.solver_name = stage, "fatrop"
        self._solvers(residuals, r_clear, v, par, margins)

    # ---------------------------------------------------------------- stage kinematics
    def _slots(self, par: dict[str, ca.MX]) -> ca.MX:
        """The slot parameters as (SLOT_WIDTH, M (N+1)): one column per slot, knot after knot."""
        return ca.reshape(par["slots"], SLOT_WIDTH, self.lay.M * (self.lay.N + 1))

    def _stage_functions(self) -> None:
        """``stage_fn(q, q_fixed, slots) -> (tip (3), linearised margins (M))`` and
        ``hook_fn(q, q_fixed) -> (6, H)`` (hook points and lever * directions), per knot.

        They see the fixed components of q as the parameter q_fixed (= q0), so their
        derivatives (and Hessian blocks) with respect to those components vanish. One stage
        function per knot, so the tip and the slot points share the chain frames.
        """
        m, M = self.model, self.lay.M
        q = ca.SX.sym("q", 9)
        q_fix = ca.SX.sym("q_fixed", 9)
        mov = ca.DM(self.moving.astype(float))
        q_eff = mov * q + (1 - mov) * q_fix
        slot = ca.SX.sym("slot", SLOT_WIDTH, M)
        lin = []
        for i in range(M):
            n_i, w_i, sig = slot[0:3, i], slot[3:6, i], slot[7, i]
            p = m.section_frame[int(self.slot_sections[i])](q_eff, sig)[0]
            lin.append(ca.dot(n_i, p - w_i) - slot[6, i])
        self.stage_fn = ca.Function("stage", [q, q_fix, slot], [m.tip_pose(q_eff)[0], ca.vertcat(*lin)])
        P_hooks, D_hooks = m.prickles(q_eff)
        lever = self.settings.terminal_direction_lever_m
        self.hook_fn = ca.Function("hook_stage", [q, q_fix], [ca.vertcat(P_hooks, lever * D_hooks)])
        # the nonlinear cost residuals of a knot and of the last knot (planner.optimal.costs)
        self.residual_knot, self.residual_terminal = knot_residual(self), terminal_residual(self)

    # ---------------------------------------------------------------- objective
    def _objective_terms(self, v: dict, par: dict) -> tuple[dict[str, ca.MX], ca.MX]:
        """The named least-squares residuals r_i, each scaled by sqrt(weight / count) so that
        J_i = |r_i|^2 and a Gauss-Newton Hessian 2 J_r^T J_r is available (docs/ocp.md
        section 3), and the clearance reward's residual (a hinge on the linearised margin
        beyond the safety distance, up to the buffer). The nonlinear ones (tracking,
        clearance, terminal) are planner.optimal.costs' per-knot functions, mapped."""
        w, N, M = self.settings.weights, self.lay.N, self.lay.M
        X, U, dt = v["x"], v["u"], par["dt"]
        qs = ca.DM(Q_SCALE)
        track, clear = self.residual_knot.map(N + 1)(X, par["q0"], self._slots(par), par["ref"], par["ref_weight"],
                                                     ca.DM(knot_coefficients(w, N, M)))
        shape = (X - par["qref"]) / ca.repmat(qs, 1, N + 1)
        d2u = (U[:, 2:] - 2 * U[:, 1:-1] + U[:, :-2]) / dt**2 / w.jerk_scale_per_s3
        residuals = {
            "tracking": ca.vec(track),
            "shape": np.sqrt(w.shape / (N + 1)) * ca.vec(shape),
            "jerk": np.sqrt(w.jerk / max(N - 2, 1)) * ca.vec(d2u),
            "effort": np.sqrt(w.effort / N) * ca.vec(U / w.effort_scale_per_s),
            # the hook point must meet the target (_terminal_row), the direction should
            "terminal": self.residual_terminal(X[:, N], par["q0"], par["hook_select"], par["target"],
                                               par["terminal_active"]),
        }
        return residuals, ca.vec(clear)

    # ---------------------------------------------------------------- constraints
    # The rows (dynamics gaps, bends, motor rates, collision slots, terminal) are defined once,
    # per knot, in planner.optimal.jacobian (constraint_vector, stagewise_jacobian).

    def _constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg of every block; the motor-rate rows are set per solve (constraint_bounds)."""
        lay, inf = self.lay, np.inf
        margin = self.settings.bend_margin_rad
        lower = {"gap": 0.0, "rate": -inf, "terminal": -inf, "collision": 0.0}
        upper = {"gap": 0.0, "rate": inf, "terminal": 0.0, "collision": inf}
        for j, name in lay.bend_blocks:
            # IPOPT relaxes inequality bounds by ~1e-8 (relative); keep clear of the (rounding-
            # aware) planning limit
            lower[name], upper[name] = -inf, (self.limits.bend_max_rad[j] - margin) ** 2
        return lay.constraints.join(lower), lay.constraints.join(upper)

    # ---------------------------------------------------------------- solver
    def _ipopt_options(self) -> tuple[dict, dict]:
        """The cold and the warm solver's options (ProblemSettings.ipopt)."""
        s, ip = self.settings, self.settings.ipopt
        base = {"print_time": False, "ipopt.print_level": ip.print_level, "ipopt.sb": "yes", "calc_lam_p": False,
                "ipopt.max_iter": ip.max_iter, "ipopt.tol": ip.tol,
                "ipopt.acceptable_tol": ip.acceptable_tol, "ipopt.acceptable_iter": ip.acceptable_iter,
                "ipopt.linear_solver": ip.linear_solver, "expand": s.expand,
                "ipopt.mumps_pivot_order": ip.mumps_pivot_order, "ipopt.mumps_scaling": ip.mumps_scaling,
                "ipopt.mumps_permuting_scaling": ip.mumps_permuting_scaling,
                "ipopt.honor_original_bounds": "yes" if ip.honor_original_bounds else "no",
                "ipopt.obj_scaling_factor": s.objective_scaling_per_knot * (self.lay.N + 1)}
        cold = {**base, "ipopt.bound_push": ip.cold_bound_push, "ipopt.bound_frac": ip.cold_bound_frac,
                "ipopt.mu_init": ip.mu_init}
        warm = {**base, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": ip.mu_init,
                "ipopt.warm_start_bound_push": ip.warm_start_push,
                "ipopt.warm_start_mult_bound_push": ip.warm_start_push,
                "ipopt.warm_start_slack_bound_push": ip.warm_start_push}
        return cold, warm

    def _solvers(self, residuals: dict, r_clear: ca.MX, v: dict, par: dict, margins: ca.MX) -> None:
        """The objective, the two IPOPT solvers and the evaluation functions (``margins``: the
        linearised collision margins (M, N+1), m)."""
        z, p, lay = self.z, self.p, self.lay
        terms = {name: ca.sumsqr(r) for name, r in residuals.items()}
        J_cost = functools.reduce(operator.add, terms.values())
        J_clear = ca.sumsqr(r_clear)
        J_slack = par["mu"] * ca.sum1(ca.sum2(v["slack"])) / self.settings.slack_scale_m
        g_all = constraint_vector(self, self.stage_functions)
        f = J_cost + J_clear + J_slack
        # the problem's own objective and rows, interpreted: CasADi's AD of these is what the
        # tests check the stage-wise derivatives against
        self.reference_nlp = ca.Function("nlp_reference", [z, p], [f, g_all], ["x", "p"], ["f", "g"])
        self.lbg, self.ubg = self._constraint_bounds()
        cold, warm = self._ipopt_options()
        if self.settings.hessian == "gauss-newton":
            # Gauss-Newton for the costs (Jacobian products, positive semi-definite) plus the
            # exact curvature of the cheap constraints (dynamics, bends, rates, terminal); the
            # collision slots' curvature, the expensive part, is left out, as in TrajOpt's
            # convexification.
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", lay.constraints.n)
            self._reference_parts = (lam_f, lam_g, ca.vertcat(*residuals.values(), r_clear), g_all)
            self.hessian_stagewise = stagewise_hessian(self, self.fast_functions, lam_f, lam_g)
            cold["hess_lag"] = warm["hess_lag"] = self.hessian_stagewise
        # the constraint Jacobian and the objective gradient, knot by knot (planner.optimal.jacobian)
        self.jacobian_stagewise = stagewise_jacobian(self, self.fast_functions)
        diagonal, jerk = linear_gauss_newton(self)
        self.gradient_stagewise = stagewise_gradient(self, self.fast_functions, diagonal, jerk)
        # IPOPT evaluates f and g from the same (compiled) stage functions as their derivatives
        # (0.11 -> 0.05 s of function time in the default attach's first solve); it needs no AD
        # of them (every derivative is given; the bound multipliers are IPOPT's own)
        if self.settings.expand:               # compiled functions do not expand to SX
            nlp = {"x": z, "p": p, "f": f, "g": g_all}
        else:
            nlp = {"x": z, "p": p, "f": self.gradient_stagewise(z, p)[0],
                   "g": constraint_vector(self, self.fast_functions)}
            for opts in (cold, warm):
                opts.update(calc_lam_x=False, no_nlp_grad=True)
        cold["jac_g"] = warm["jac_g"] = self.jacobian_stagewise
        cold["grad_f"] = warm["grad_f"] = self.gradient_stagewise
        self._ipopt_problem = (nlp, cold, warm)
        if self.stage_problem is None:      # built now (a FATROP problem builds them if it needs them)
            _ = self.solver_cold, self.solver_warm
        self.objective = ca.Function("objective", [z, p], [J_cost, J_clear, J_slack])
        self.cost_terms = ca.Function("cost_terms", [z, p], list(terms.values()), ["z", "p"], list(terms))
        self.margins_fn = ca.Function("margins", [z, p], [margins])

    @functools.cached_property
    def solver_cold(self) -> ca.Function:
        """IPOPT from a cold start (the loop's first solve)."""
        nlp, cold, _ = self._ipopt_problem
        return ca.nlpsol("ocp_cold", "ipopt", nlp, cold)

    @functools.cached_property
    def solver_warm(self) -> ca.Function:
        """IPOPT warm-started from the previous solve's point and multipliers."""
        nlp, _, warm = self._ipopt_problem
        return ca.nlpsol("ocp_warm", "ipopt", nlp, warm)

    @functools.cached_property
    def hessian_reference(self) -> ca.Function:
        """The stage-wise Hessian written as one whole-NLP AD expression, for checking it
        (planner.optimal.hessian.reference_hessian); built on first use (0.3 s at 200 knots)."""
        lam_f, lam_g, r_all, g_all = self._reference_parts
        return reference_hessian(self.z, self.p, lam_f, lam_g, r_all, g_all, self.lay.curved_rows)

    # ---------------------------------------------------------------- numbers
    def motor_speed_limit(self, dt: float) -> np.ndarray:
        """Per tendon (tendon order) pay-out speed limit in m/s with one count of margin per step."""

        act = Actuation(self.model)
        return motor_speed_m_per_s(act, dt)[act.motor_of_tendon]

    def constraint_bounds(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg for knot step ``dt`` (s): the motor-rate rows allow v_max dt per step."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        rows = self.lay.constraints.flat("rate")
        lim = np.tile(self.motor_speed_limit(dt) * dt, self.lay.N)
        lbg[rows] = -lim
        ubg[rows] = lim
        return lbg, ubg

    def bounds(self, qbar: np.ndarray, trust: float, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: shape limits intersected with the trust box |q - qbar| <= trust * Q_SCALE."""
        lay = self.lay
        lo_q = np.tile(self.limits.q_lower[:, None], (1, lay.N + 1))
        hi_q = np.tile(self.limits.q_upper[:, None], (1, lay.N + 1))
        box = trust * Q_SCALE[:, None]
        lo = np.maximum(lo_q, qbar - box)
        hi = np.minimum(hi_q, qbar + box)
        hi = np.maximum(hi, lo)
        fixed = ~self.moving
        lo[fixed, :] = q0[fixed, None]
        hi[fixed, :] = q0[fixed, None]
        lo[:, 0] = q0
        hi[:, 0] = q0
        u_max = self.model.robot.strain_rate_max_per_s
        lo_u = np.full((9, lay.N), -u_max)
        hi_u = np.full((9, lay.N), u_max)
        # fixed sections' own tendons must not move; their strain rates are then zero only
        # if every distal section is fixed too, so only the base (most proximal) is pinned
        if not self.moving[0:3].any():
            lo_u[0:3] = 0.0
            hi_u[0:3] = 0.0
        lbx = lay.join(lo, lo_u, np.zeros((lay.M, lay.N + 1)))
        ubx = lay.join(hi, hi_u, np.full((lay.M, lay.N + 1), np.inf))
        return lbx, ubx

    def solve(self, z0: np.ndarray, params: Parameters, lbx: np.ndarray, ubx: np.ndarray, warm: dict | None):
        """One NLP solve; returns (z, f, stats, multipliers). FATROP starts from z0 alone (its
        interface takes no multipliers) and returns none (``warm`` stays None for it)."""
        lbg, ubg = self.constraint_bounds(params.dt)
        if self.stage_problem is not None:
            z, f, stats = self.stage_problem.solve(z0, self.lay.parameter_vector(params), params.q0, lbx, ubx,
                                                   lbg, ubg)
            return z, f, stats, None
        args = {"x0": z0, "p": self.lay.parameter_vector(params), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        solver = self.solver_cold
        if warm is not None:
            args["lam_x0"] = warm["lam_x"]
            args["lam_g0"] = warm["lam_g"]
            solver = self.solver_warm
        sol = solver(**args)
        stats = solver.stats()
        mult = {"lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_g"]).ravel()}
        return np.asarray(sol["x"]).ravel(), float(sol["f"]), stats, mult

    def with_feasible_slacks(self, z: np.ndarray, params: Parameters) -> np.ndarray:
        """z with each slack set to the violation of its linearised collision constraint."""
        margins = np.asarray(self.margins_fn(z, self.lay.parameter_vector(params)))
        out = np.array(z, dtype=float, copy=True)
        out[self.lay.variables.flat("slack")] = np.maximum(0.0, -margins).ravel(order="F")
        return out

    def controls_from_states(self, X: np.ndarray, dt: float) -> np.ndarray:
        """The exact strain rates between consecutive states: log(L_{k+1} / L_k) / dt."""
        L = self.model.evaluate(self.model.tendon_lengths, X.T)[0]
        return (np.diff(np.log(L), axis=0) / dt).T
