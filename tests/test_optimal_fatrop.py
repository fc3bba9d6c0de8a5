"""The OCP lifted for FATROP (planner.optimal.fatrop) is the reference OCP's problem: the
layout maps are inverse to each other, the lifted objective and rows equal the reference
problem's at the same point, its Jacobian, gradient and Lagrangian gradient equal CasADi's AD
of its own objective and rows, its Hessian equals the Gauss-Newton + cheap-curvature formula
written as one whole-vector expression; and FATROP and IPOPT, solving the same plans to a
tight tolerance, agree on status, collision iterations and objective."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from planner.optimal.fatrop import StageProblem
from planner.optimal.method import moving_mask
from planner.optimal.params import IpoptSettings, ProblemSettings, TaskSettings
from planner.optimal.problem import OCProblem, Parameters
from tendril_model import TendrilModel, load_default_robot


@pytest.fixture(scope="module")
def model() -> TendrilModel:
    return TendrilModel(load_default_robot())


def _point(pb: OCProblem, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A reference decision vector (fixed components at q0, pinned rates zero) and parameters."""
    lay, model = pb.lay, pb.model
    q0 = model.q_reference()
    X = q0[:, None] + rng.uniform(0.0, 0.05, (9, lay.N + 1)) * pb.moving[:, None]
    X[:, 0] = q0
    U = rng.uniform(-0.01, 0.01, (9, lay.N))
    if not pb.moving[0:3].any():
        U[0:3] = 0.0
    S = rng.uniform(0.0, 0.01, (lay.M, lay.N + 1))
    p = {name: rng.uniform(-1.0, 1.0, b.n) for name, b in lay.parameters.blocks.items()}
    p.update(q0=q0, ref_weight=rng.uniform(0.0, 1.0, lay.N + 1), mu=3.0, terminal_active=1.0,
             target_tol=0.002, dt=0.25, qref=q0[:, None] + rng.uniform(0.0, 0.05, (9, lay.N + 1)),
             hook_select=np.eye(pb.H)[1])
    slots = p["slots"].reshape(-1, lay.M * (lay.N + 1), order="F")
    slots[6] = rng.uniform(-0.5, 0.5, slots.shape[1])      # some clearance hinges active
    slots[7] = rng.uniform(0.0, 1.0, slots.shape[1])
    p["slots"] = slots.ravel(order="F")
    return lay.join(X, U, S), lay.parameter_vector(Parameters(**p))


@pytest.mark.parametrize("move_base", [False, True])
def test_layout_maps_are_inverse(model: TendrilModel, move_base: bool) -> None:
    pb = OCProblem(model, ProblemSettings(knots=9, compiled=False), moving_mask(TaskSettings(move_base=move_base)))
    sp = StageProblem(pb, build_solver=False)
    z, _ = _point(pb, np.random.default_rng(1))
    w = sp.to_stage(z)
    assert w.size == sp.n
    np.testing.assert_array_equal(sp.from_stage(w, pb.model.q_reference()), z)
    # the lags hold the previous two strain rates
    X, U, _ = pb.lay.split(z)
    lag1 = w[sp.ix[3, sp.nq:sp.nq + sp.nf]]
    np.testing.assert_array_equal(lag1, U[sp.free, 2])
    np.testing.assert_array_equal(w[sp.ix[3, sp.nq + sp.nf:]], U[sp.free, 1])


@pytest.mark.parametrize("move_base", [False, True])
def test_lifted_problem_equals_reference_problem(model: TendrilModel, move_base: bool) -> None:
    """Objective and every reference row at the same point; the lifted gap rows vanish where
    the reference gaps do."""
    pb = OCProblem(model, ProblemSettings(knots=9, compiled=False), moving_mask(TaskSettings(move_base=move_base)))
    sp = StageProblem(pb, build_solver=False)
    fn = sp.nlp_functions
    scale = pb.settings.objective_scaling_per_knot * (pb.lay.N + 1)
    g_ref_fn = pb.reference_nlp
    rng = np.random.default_rng(2)
    for _ in range(3):
        z, p = _point(pb, rng)
        w = sp.to_stage(z)
        f_ref = float(sum(np.asarray(v).item() for v in pb.objective(z, p)))
        np.testing.assert_allclose(float(fn["nlp_f"](w, p)) / scale, f_ref, rtol=1e-12)
        g = np.asarray(fn["nlp_g"](w, p)).ravel()
        g_ref = pb.lay.constraints.split(np.asarray(g_ref_fn(z, p)[1]).ravel())
        gap = g[sp.r_gap]                                       # (N, nx)
        np.testing.assert_allclose(gap[:, :sp.nq], g_ref["gap"][sp.mov].T, atol=1e-14)
        np.testing.assert_allclose(gap[:, sp.nq:], 0.0, atol=0)  # the lags are consistent
        path, nb, nh = g[sp.r_path], sp.nb, len(sp.held)
        for i, (_, name) in enumerate(pb.lay.bend_blocks):
            np.testing.assert_allclose(path[:, i], g_ref[name][0, :-1], rtol=1e-13)
            np.testing.assert_allclose(g[sp.r_last][i], g_ref[name][0, -1], rtol=1e-13)
        np.testing.assert_allclose(path[:, nb:nb + nh], g_ref["gap"][sp.held].T, atol=1e-14)
        np.testing.assert_allclose(path[:, nb + nh:nb + nh + sp.nf], g_ref["rate"][sp.free].T, rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(path[:, nb + nh + sp.nf:], g_ref["collision"][:, :-1].T, rtol=1e-12, atol=1e-15)
        last = g[sp.r_last]
        np.testing.assert_allclose(last[nb], g_ref["terminal"][0, 0], rtol=1e-12)
        np.testing.assert_allclose(last[nb + 1:], g_ref["collision"][:, -1], rtol=1e-12, atol=1e-15)
    if move_base:
        assert len(sp.held) == 1 and sp.nf == 9      # the base length, held by its free tendons


def test_lifted_derivatives_match_automatic_differentiation(model: TendrilModel) -> None:
    pb = OCProblem(model, ProblemSettings(knots=9, compiled=False), moving_mask(TaskSettings()))
    sp = StageProblem(pb, build_solver=False)
    fn = sp.nlp_functions
    w, p = ca.MX.sym("w", sp.n), ca.MX.sym("p", pb.lay.parameters.n)
    lam_f, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam", sp.m)
    f, g = fn["nlp"](w, p)
    scale = pb.settings.objective_scaling_per_knot * (pb.lay.N + 1)
    # the Gauss-Newton + cheap-curvature Hessian as one whole-vector expression: residuals of
    # every stage stacked, curvature of every row but the collision slots
    par = pb.lay.parameters.symbolic(p)
    N, M, nx, nu = sp.N, sp.M, sp.nx, sp.nu
    W = ca.reshape(w[:N * (nx + nu)], nx + nu, N)
    xN, sN = w[N * (nx + nu):N * (nx + nu) + nx], w[N * (nx + nu) + nx:]
    slots = ca.reshape(par["slots"], pb.stage_fn.size1_in(2), M * (N + 1))
    coef = ca.DM(sp.coefficients())
    jerk_on = ca.DM([[0.0 if k < 2 else 1.0 for k in range(N)]])
    R = sp.stage["fs_r"].map(N)(W[:nx, :], W[nx:, :], ca.horzcat(W[:nx, 1:], xN), par["q0"], slots[:, :M * N],
                                 par["dt"], par["ref"][:, :N], par["ref_weight"][:, :N], par["qref"][:, :N], jerk_on,
                                 par["mu"], coef)
    r_N = sp.stage["fl_r"](xN, sN, par["q0"], slots[:, M * N:], par["dt"], par["ref"][:, N], par["ref_weight"][:, N],
                           par["qref"][:, N], par["mu"], par["hook_select"], par["target"], par["target_tol"],
                           par["terminal_active"], coef)
    r_all = ca.vertcat(ca.vec(R), r_N)
    collision = np.concatenate([sp.r_path[:, -M:].ravel(), sp.r_last[-M:]])
    curved = np.setdiff1d(np.arange(sp.m), collision).tolist()
    Jr = ca.jacobian(r_all, w)
    H_ref = 2 * lam_f * scale * ca.mtimes(Jr.T, Jr) + ca.hessian(ca.dot(lam[curved], g[curved]), w)[0]
    ref = ca.Function("ref", [w, p, lam_f, lam], [ca.jacobian(g, w), ca.gradient(f, w),
                                                  ca.gradient(lam_f * f + ca.dot(lam, g), w), H_ref])
    rng = np.random.default_rng(4)
    for _ in range(2):
        z, pv = _point(pb, rng)
        wv = sp.to_stage(z) + rng.uniform(-1e-3, 1e-3, sp.n)    # lags off their values too
        lf, lv = 0.7, rng.uniform(-1.0, 1.0, sp.m)
        A, G, GL, H = (np.asarray(v.full()) for v in ref(wv, pv, lf, lv))
        _, J = fn["nlp_jac_g"](wv, pv)
        np.testing.assert_allclose(J.full(), A, rtol=1e-10, atol=1e-10 * np.abs(A).max())
        np.testing.assert_allclose(np.asarray(fn["nlp_grad_f"](wv, pv)).ravel(), G.ravel(), rtol=1e-9,
                                   atol=1e-9 * np.abs(G).max())
        gl, h = fn["nlp_hess_l"](wv, pv, lf, lv)
        np.testing.assert_allclose(np.asarray(gl).ravel(), GL.ravel(), rtol=1e-9, atol=1e-9 * np.abs(GL).max())
        assert np.abs(H).max() > 0
        np.testing.assert_allclose(h.full(), H, rtol=1e-9, atol=1e-9 * np.abs(H).max())
        # and the Hessian is block diagonal over the stages (what FATROP reads of it)
        blocks = np.zeros_like(H, dtype=bool)
        for k in range(N):
            blocks[k * (nx + nu):(k + 1) * (nx + nu), k * (nx + nu):(k + 1) * (nx + nu)] = True
        blocks[N * (nx + nu):, N * (nx + nu):] = True
        assert np.abs(H[~blocks]).max() == 0.0


def _plan(solver: str, knots: int, tol: float):
    from planner.core.plan_types import PlanRequest
    from planner.methods import plan
    from planner.optimal.params import OptimalOptions
    from scenes.loaders import load_scene

    ip = dataclasses.replace(IpoptSettings(), tol=tol, acceptable_tol=tol)
    req = PlanRequest(scene=load_scene("builtin:iss-rack"), robot=load_default_robot(), task="attach",
                      method="optimal", optimal=OptimalOptions(problem=ProblemSettings(knots=knots, solver=solver,
                                                                                       ipopt=ip)))
    return plan(req)


def test_fatrop_and_ipopt_give_the_same_plan() -> None:
    """The attach plan at 50 knots, both solvers to tolerance 1e-7: same status, collision
    iterations and (within 1e-6) merit; FATROP actually ran."""
    a, b = _plan("ipopt", 50, 1e-7), _plan("fatrop", 50, 1e-7)
    sa, sb = a.extra["scp"], b.extra["scp"]
    assert sb["solver"] == "fatrop" and sa["solver"] == "ipopt"
    assert a.status == b.status == "ok"
    assert sa["iterations"] == sb["iterations"]
    assert abs(sa["merit"] - sb["merit"]) <= 1e-6 * abs(sa["merit"])
    assert a.Q.shape == b.Q.shape and np.max(np.abs(a.Q - b.Q)) < 1e-4    # m and rad: the same motion


def test_fatrop_falls_back_to_ipopt_without_a_compiler(model: TendrilModel, monkeypatch) -> None:
    monkeypatch.setenv("TENDRIL_NO_JIT", "1")
    pb = OCProblem(model, ProblemSettings(knots=9, solver="fatrop"), moving_mask(TaskSettings()))
    assert pb.solver_name == "ipopt" and pb.stage_problem is None
    assert "no C compiler" in pb.solver_note
