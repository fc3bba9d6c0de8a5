"""The statics layer: the shape as the minimum of the potential energy (docs/statics.md).

For commanded tendon path lengths ``l_cmd`` (9, m, tendon order: the unstretched lengths
between the actuator package and each tendon's termination) the robot takes the geometric
shape ``q_g`` (docs/model.md §4-6: 9 values ``(s, b_x, b_y)`` per section, m and rad; the
base length is fixed, so 8 unknowns ``x = q_g[1:]``) that minimises

    V = sum_tendons (1/k_i) W(k_i (l_i(q_g) - l_cmd,i))              tendon stretch, k_i = EA / l_cmd,i
      + sum_{middle, tip} [ -F0_j (s_j - s_min,j) + c_j/2 (s_j - s_min,j)^2 ]   spring stacks
      + sum_{middle, tip} (1/k_c) W(k_c (s_min,j - s_j))             springs solid below s_min
      + sum_sections EI_j |b_j|^2 / (2 s_j)                          backbone bending

with ``l(q_g) = M q_g`` (the coupling matrix of docs/model.md §6) and the smooth hinge
``W' = T(f) = (f + sqrt(f^2 + tau^2)) / 2`` (a tension, N: ``max(0, f)`` smoothed over the
width ``tau``): a tendon only pulls, and one paid out beyond the geometry goes slack. ``V`` is
strictly convex in ``q_g``, so its minimiser is unique; damped Newton steps with a backtracking
line search on ``V``, warm-started from the kinematic solution ``M^-1 l_cmd``, find it. The
shape the robot shows is the calibrated one, ``q = calibrated_from_geometric(q_g, cal)``
(docs/model.md §9): as EA -> infinity with every tendon taut, the layer returns
``TendrilModel.q_from_lengths`` exactly.

Units: SI inside (m, rad, N, N m^2, N/m); tensions in N; energies in J.
The parameter vector ``P`` (:data:`STATICS_FIELDS`) is an input of the generic Functions, so the
calibration fit can differentiate with respect to it; :class:`StaticsModel` also binds it to
the robot's values.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tendril_model.description import N_SECTIONS, Statics
from tendril_model.kinematics import NQ, TendrilModel, calibrated_from_geometric

STATICS_FIELDS = ("tendon_stiffness_n", "hinge_width_n", "solid_stiffness_n_per_m",
                  "base_bending_stiffness_nm2", "middle_bending_stiffness_nm2", "tip_bending_stiffness_nm2",
                  "base_spring_rate_n_per_m", "middle_spring_rate_n_per_m", "tip_spring_rate_n_per_m",
                  "base_spring_preload_n", "middle_spring_preload_n", "tip_spring_preload_n")
"""Order of the statics parameter vector P (SI: N, N, N/m, N m^2 x 3, N/m x 3, N x 3)."""
N_P = len(STATICS_FIELDS)
EA, TAU, K_SOLID, EI0, RATE0, PRELOAD0 = 0, 1, 2, 3, 6, 9
NX = NQ - 1                  # unknowns: the base length is fixed
NEWTON_STEPS = 30            # damped Newton iterations (converged long before, see docs/statics.md)
LINE_SEARCH = 10             # backtracking halvings tried per iteration
DEEPEST_HALVING = 50         # the NumPy solve tries further halvings, down to 0.5^49, where none of those meets Armijo
ARMIJO = 1e-4
ROUNDING = 1e-13             # relative decrease of V below which the line search is skipped
S_FLOOR_M = 1e-3             # trial points with a section shorter than this are rejected


def statics_vector(st: Statics) -> np.ndarray:
    """The robot's statics parameters as the SI vector P (:data:`STATICS_FIELDS`)."""
    return np.array([st.tendon_stiffness_n, st.hinge_width_n, st.solid_stiffness_n_per_m,
                     *st.bending_stiffness_nm2, *st.spring_rate_n_per_m, *st.spring_preload_n], dtype=float)


def hinge_tension(f: ca.SX, tau: ca.SX) -> ca.SX:
    """Smooth max(0, f): the tension (N) of a tendon whose linear-elastic tension would be f."""
    return 0.5 * (f + ca.sqrt(f**2 + tau**2))


def hinge_energy(f: ca.SX, tau: ca.SX) -> ca.SX:
    """An antiderivative of :func:`hinge_tension` in f (N^2; divide by the stiffness for J)."""
    r = ca.sqrt(f**2 + tau**2)
    return 0.25 * (f**2 + f * r + tau**2 * ca.asinh(f / tau))


def hinge_stretch(T: ca.SX, tau: ca.SX) -> ca.SX:
    """Inverse of :func:`hinge_tension` for T > 0: the linear-elastic tension f giving T."""
    return T - tau**2 / (4 * T)


class StaticsModel:
    """The statics layer of one robot (see the module docstring). Functions, SI:

    Generic (``P`` an input, for the calibration fit):

    * ``energy(x, l_cmd, P) -> V`` (J), ``gradient`` (8), ``hessian`` (8x8) in ``x = q_g[1:]``.
    * ``solve(l_cmd, P) -> (q_g, residual)``: the damped Newton solve (q_g 9, residual = the
      largest |dV/dx| at the end, N or N m).
    * ``polish(x, l_cmd, P) -> q_g``: one Newton step from a solved ``x``; its derivatives with
      respect to ``l_cmd`` and ``P`` are the implicit-function-theorem ones.
    * ``tensions_generic(q_g, l_cmd, P) -> T`` (9, N).

    Bound to the robot's parameters and calibration (``q`` the calibrated shape):

    * ``equilibrium(l_cmd) -> (q, T, residual)``; ``equilibrium_jacobian(l_cmd) -> dq_dl`` (9x9,
      by the implicit function theorem); ``residual(q, l_cmd) -> r`` (8: the equilibrium
      condition dV/dx, zero at equilibrium, for an optimiser's constraints);
      ``tensions(q, l_cmd) -> T``; ``commanded_lengths(q) -> (l_cmd, T)``: the inverse, the
      lengths that hold ``q`` (T < 0 anywhere but the base: ``q`` is not reachable).
    """

    def __init__(self, model: TendrilModel, params: np.ndarray | None = None,
                 newton_steps: int = NEWTON_STEPS) -> None:
        self.model = model
        robot = model.robot
        self.params = statics_vector(robot.statics) if params is None else np.asarray(params, dtype=float)
        if self.params.shape != (N_P,):
            raise ValueError(f"statics parameters: expected {N_P} values ({', '.join(STATICS_FIELDS)})")
        self.tension_max_n = robot.statics.tension_max_n
        self.base_pretension_n = robot.statics.base_pretension_n
        self.newton_steps = newton_steps
        self.M = model.M
        self.s_base = float(model.geometric_q(ca.DM(model.q_zero))[0])
        self.s_min = np.array([s.length_min_m for s in robot.sections])
        self._build_generic()
        self._build_bound()

    # ------------------------------------------------------------------------------------
    # the energy

    def geometric(self, x: ca.SX) -> ca.SX:
        """q_g (9) from the unknowns x (8): the base length is fixed."""
        return ca.vertcat(self.s_base, x)

    def tensions_expr(self, q_g: ca.SX, l_cmd: ca.SX, P: ca.SX) -> ca.SX:
        """Tendon tensions (9, N) at shape q_g for commanded lengths l_cmd."""
        k = P[EA] / l_cmd
        return hinge_tension(k * (ca.DM(self.M) @ q_g - l_cmd), P[TAU])

    def tendon_energy_expr(self, x: ca.SX, l_cmd: ca.SX, P: ca.SX) -> ca.SX:
        """The tendons' stretch energy (J)."""
        k = P[EA] / l_cmd
        return ca.sum1(hinge_energy(k * (ca.DM(self.M) @ self.geometric(x) - l_cmd), P[TAU]) / k)

    def body_energy_expr(self, x: ca.SX, P: ca.SX) -> ca.SX:
        """Springs, solid stop and backbone bending (J): everything but the tendons."""
        q_g = self.geometric(x)
        V = 0
        for j in range(N_SECTIONS):
            s, b2 = q_g[3 * j], q_g[3 * j + 1] ** 2 + q_g[3 * j + 2] ** 2
            V += P[EI0 + j] * b2 / (2 * s)
            if j == 0:
                continue                       # the base has a fixed length and no springs
            ds = s - self.s_min[j]
            V += -P[PRELOAD0 + j] * ds + 0.5 * P[RATE0 + j] * ds**2
            V += hinge_energy(-P[K_SOLID] * ds, P[TAU]) / P[K_SOLID]
        return V

    def energy_expr(self, x: ca.SX, l_cmd: ca.SX, P: ca.SX) -> ca.SX:
        """The potential energy V (J) of the module docstring."""
        return self.tendon_energy_expr(x, l_cmd, P) + self.body_energy_expr(x, P)

    def _build_generic(self) -> None:
        x = ca.SX.sym("x", NX)
        l_cmd = ca.SX.sym("l_cmd", NQ)
        P = ca.SX.sym("P", N_P)
        q_g = ca.SX.sym("q_g", NQ)
        V = self.energy_expr(x, l_cmd, P)
        g = ca.gradient(V, x)
        H = ca.hessian(V, x)[0]
        self.energy = ca.Function("statics_energy", [x, l_cmd, P], [V], ["x", "l_cmd", "P"], ["V"])
        self.gradient = ca.Function("statics_gradient", [x, l_cmd, P], [g], ["x", "l_cmd", "P"], ["g"])
        self.hessian = ca.Function("statics_hessian", [x, l_cmd, P], [H], ["x", "l_cmd", "P"], ["H"])
        self.tensions_generic = ca.Function("statics_tensions", [q_g, l_cmd, P],
                                            [self.tensions_expr(q_g, l_cmd, P)], ["q_g", "l_cmd", "P"], ["T"])
        x_star, res = self._newton(l_cmd, P)
        self.solve = ca.Function("statics_solve", [l_cmd, P], [self.geometric(x_star), res],
                                 ["l_cmd", "P"], ["q_g", "residual"])
        self._grad_hess = ca.Function("statics_grad_hess", [x, l_cmd, P], [g, H], ["x", "l_cmd", "P"], ["g", "H"])
        # the calibrated shape q (the planner's) of a geometric configuration q_g
        self.effective = ca.Function("statics_effective", [q_g], [calibrated_from_geometric(
            q_g, ca.DM(self.model.calibration))], ["q_g"], ["q"])
        self.polish = ca.Function("statics_polish", [x, l_cmd, P], [self.geometric(x - ca.solve(H, g))],
                                  ["x", "l_cmd", "P"], ["q_g"])

    def _newton(self, l_cmd: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Damped Newton from the kinematic solution; returns x and max |dV/dx| at the end."""
        x = self.model.geometric_from_lengths(l_cmd)[1:]
        for _ in range(self.newton_steps):
            g = self.gradient(x, l_cmd, P)
            d = -ca.solve(self.hessian(x, l_cmd, P), g)
            V0, slope = self.energy(x, l_cmd, P), ca.dot(g, d)
            alpha = ca.SX(0.0)
            for i in reversed(range(LINE_SEARCH)):       # largest step meeting Armijo wins
                a = 0.5**i
                trial = x + a * d
                shortest = ca.fmin(trial[2], trial[5])   # middle and tip lengths
                ok = ca.logic_and(shortest > S_FLOOR_M,
                                  self.energy(trial, l_cmd, P) <= V0 + ARMIJO * a * slope)
                alpha = ca.if_else(ok, a, alpha)
            # below the rounding of V the Armijo test is noise: take the full Newton step
            alpha = ca.if_else(-slope < ROUNDING * (1 + ca.fabs(V0)), 1.0, alpha)
            x = x + alpha * d
        return x, ca.mmax(ca.fabs(self.gradient(x, l_cmd, P)))

    # ------------------------------------------------------------------------------------
    # bound to the robot

    def _build_bound(self) -> None:
        m = self.model
        l_cmd = ca.SX.sym("l_cmd", NQ)
        q = ca.SX.sym("q", NQ)
        x = ca.SX.sym("x", NX)
        P = ca.DM(self.params)
        cal = ca.DM(m.calibration)
        q_g, res = self.solve(l_cmd, P)
        T = self.tensions_expr(q_g, l_cmd, P)
        self.equilibrium = ca.Function("statics_equilibrium", [l_cmd], [calibrated_from_geometric(q_g, cal), T, res],
                                       ["l_cmd"], ["q", "T", "residual"])
        q_lin = calibrated_from_geometric(self.polish(x, l_cmd, P), cal)
        jac_x = ca.Function("statics_jac_x", [x, l_cmd], [ca.jacobian(q_lin, l_cmd)])
        self.equilibrium_jacobian = ca.Function("statics_equilibrium_jacobian", [l_cmd],
                                                [jac_x(q_g[1:], l_cmd)], ["l_cmd"], ["dq_dl"])
        qg_of_q = m.geometric_q(q)
        self.residual = ca.Function("statics_residual", [q, l_cmd], [self.gradient(qg_of_q[1:], l_cmd, P)],
                                    ["q", "l_cmd"], ["r"])
        self.tensions = ca.Function("statics_tensions_q", [q, l_cmd], [self.tensions_expr(qg_of_q, l_cmd, P)],
                                    ["q", "l_cmd"], ["T"])
        l_inv, T_inv = self._inverse(qg_of_q, P)
        self.commanded_lengths = ca.Function("statics_commanded_lengths", [q], [l_inv, T_inv], ["q"],
                                             ["l_cmd", "T"])

    def _inverse(self, q_g: ca.SX, P: ca.DM) -> tuple[ca.SX, ca.SX]:
        """Commanded lengths (9, m) and tensions (9, N) that hold the geometric shape q_g.

        Equilibrium: M[:, 1:]^T T = -dV_body/dx (springs, stop, bending; 8 equations, 9 tensions).
        The middle's and tip's tensions are unique; the base's three carry two moments, so
        their common part is free and set so that the least base tension is the robot's
        ``base_pretension_n``. Then each tendon's stretch from its tension, exactly:
        l_cmd = l / (1 + f / EA) with f = hinge_stretch(T).
        """
        x = ca.SX.sym("x", NX)
        F = ca.Function("body_force", [x], [ca.gradient(self.body_energy_expr(x, P), x)])(q_g[1:])
        A = self.M[:, 1:].T                               # 8 x 9
        null = np.linalg.svd(A)[2][-1]
        null = null / null[np.argmax(np.abs(null))]   # the base tendons' common mode, entries >= 0
        T0 = -ca.DM(np.linalg.pinv(A)) @ F               # dV/dx = M[:, 1:]^T T + F = 0
        base = [i for i in range(NQ) if abs(null[i]) > 1e-9]
        t = ca.mmax(ca.vertcat(*[(self.base_pretension_n - T0[i]) / null[i] for i in base]))
        T = T0 + ca.DM(null) * t
        f = hinge_stretch(ca.fmax(T, P[TAU]), P[TAU])
        return (ca.DM(self.M) @ q_g) / (1 + f / P[EA]), T

    # ------------------------------------------------------------------------------------
    # numeric: many knots at once

    def solve_numeric(self, l_cmd: np.ndarray, P: np.ndarray | None = None, x0: np.ndarray | None = None,
                      tol: float = 1e-10, max_steps: int = 100) -> tuple[np.ndarray, np.ndarray]:
        """The damped Newton of :attr:`solve` on K knots at once, in NumPy around the same
        CasADi energy, gradient and Hessian (mapped), stopping once max |dV/dx| < ``tol``.

        ``l_cmd`` (K, 9) m; ``P`` the parameters (default: the robot's); ``x0`` (K, 8) a warm
        start (default: the kinematic solution). Returns q_g (K, 9) and the residual (K,).
        """
        m = self.model
        L = np.atleast_2d(np.asarray(l_cmd, dtype=float))
        P = self.params if P is None else np.asarray(P, dtype=float)
        x = (np.linalg.solve(self.M, L.T).T[:, 1:] if x0 is None else np.array(x0, dtype=float))
        res = np.full(len(L), np.inf)
        for _ in range(max_steps):
            g, H = m.evaluate(self._grad_hess, x, L, P)
            res = np.abs(g).max(axis=1)
            todo = res >= tol
            if not todo.any():
                break
            d = -np.linalg.solve(H[todo], g[todo][:, :, None])[:, :, 0]
            x[todo] += self._line_search(x[todo], d, g[todo], L[todo], P)[:, None] * d
        return np.column_stack([np.full(len(L), self.s_base), x]), res

    def _line_search(self, x: np.ndarray, d: np.ndarray, g: np.ndarray, L: np.ndarray, P: np.ndarray,
                     first_halving: int = 0, V0: np.ndarray | None = None) -> np.ndarray:
        """Per knot the largest 0.5^i (``first_halving`` <= i < ``first_halving`` + LINE_SEARCH)
        meeting Armijo on V. A knot where none does (a stiff, kinked energy: a very stiff section
        next to a tendon at its slack hinge makes the Newton step far too long) tries the next
        halvings, down to 0.5^(DEEPEST_HALVING - 1), so the iteration cannot stall on a
        descent direction; 0 only then."""
        K = len(x)
        a = 0.5 ** np.arange(first_halving, first_halving + LINE_SEARCH)
        trial = (x[None] + a[:, None, None] * d[None]).reshape(-1, NX)
        if V0 is None:
            V0 = self.model.evaluate(self.energy, x, L, P)[0][:, 0]
        Vt = self.model.evaluate(self.energy, trial, np.tile(L, (LINE_SEARCH, 1)), P)[0][:, 0].reshape(LINE_SEARCH, K)
        ok = (Vt <= V0[None] + ARMIJO * a[:, None] * np.einsum("ki,ki->k", g, d)[None]) \
            & (np.minimum(trial[:, 2], trial[:, 5]).reshape(LINE_SEARCH, K) > S_FLOOR_M)
        first = np.argmax(ok, axis=0)
        tiny = -np.einsum("ki,ki->k", g, d) < ROUNDING * (1 + np.abs(V0))
        alpha = np.where(tiny, 1.0, np.where(ok.any(axis=0), a[first], 0.0))
        stuck = ~tiny & ~ok.any(axis=0)
        deeper = first_halving + LINE_SEARCH
        if stuck.any() and deeper < DEEPEST_HALVING:
            alpha[stuck] = self._line_search(x[stuck], d[stuck], g[stuck], L[stuck], P, deeper, V0[stuck])
        return alpha

    def equilibrium_numeric(self, l_cmd: np.ndarray, x0: np.ndarray | None = None
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q (K, 9) calibrated shape, T (K, 9) N, residual (K,)) for K commanded length rows;
        ``x0`` (K, 8) an optional warm start (geometric unknowns, see :meth:`solve_numeric`)."""
        q, T, res, _ = self.equilibrium_state(l_cmd, x0)
        return q, T, res

    def equilibrium_state(self, l_cmd: np.ndarray, x0: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`equilibrium_numeric`, plus the solved unknowns x = q_g[1:] (K, 8), the warm
        start of a neighbouring solve."""
        q_g, res = self.solve_numeric(l_cmd, x0=x0)
        m = self.model
        q = m.evaluate(self.effective, q_g)[0]
        T = m.evaluate(self.tensions_generic, q_g, np.atleast_2d(l_cmd), self.params)[0]
        return q, T, res, q_g[:, 1:]

    def tension_violations(self, T: np.ndarray) -> list[str]:
        """Messages for tensions (K, 9, N) above the robot's ``tension_max_n``; empty when none."""
        T = np.atleast_2d(T)
        over = np.argwhere(T > self.tension_max_n)
        return [f"knot {k}: tendon {i} tension {T[k, i]:.3g} N > tension_max_n {self.tension_max_n:g} N"
                for k, i in over]
