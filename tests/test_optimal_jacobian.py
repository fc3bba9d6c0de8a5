"""The stage-wise constraint Jacobian and objective gradient that IPOPT gets equal CasADi's
automatic differentiation of the whole NLP's constraint vector and objective (an independent
construction), in both orders of the decision variables and constraints; and the stage rows
are the model's own dynamics and motor-rate formulas, evaluated numerically."""

import casadi as ca
import numpy as np
import pytest

from planner.optimal.method import moving_mask
from planner.optimal.params import ProblemSettings, TaskSettings
from planner.optimal.problem import OCProblem, Parameters
from tendril_model import TendrilModel, load_default_robot


def _point(pb: OCProblem, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random decision vector with valid tendon lengths and a random parameter vector."""
    lay, model = pb.lay, pb.model
    X = model.q_reference()[:, None] + rng.uniform(0.0, 0.05, (9, lay.N + 1))
    U = rng.uniform(-0.01, 0.01, (9, lay.N))
    S = rng.uniform(0.0, 0.01, (lay.M, lay.N + 1))
    p = {name: rng.uniform(-1.0, 1.0, b.n) for name, b in lay.parameters.blocks.items()}
    p.update(q0=model.q_reference(), ref_weight=rng.uniform(0.0, 1.0, lay.N + 1), mu=3.0,
             terminal_active=1.0, target_tol=0.002, dt=0.25)  # dt, s
    # slot offsets near the robot so that some clearance hinges are active
    slots = p["slots"].reshape(-1, lay.M * (lay.N + 1), order="F")
    slots[6] = rng.uniform(-0.5, 0.5, slots.shape[1])
    p["slots"] = slots.ravel(order="F")
    return lay.join(X, U, S), lay.parameter_vector(Parameters(**p))


@pytest.mark.parametrize("order", ["blocks", "stages"])
def test_stagewise_jacobian_and_gradient_match_automatic_differentiation(order: str) -> None:
    model = TendrilModel(load_default_robot())
    pb = OCProblem(model, ProblemSettings(knots=12, expand=False), moving_mask(TaskSettings()), order=order)
    z, p = pb.z, pb.p
    ref = pb.reference_nlp          # the problem's own objective and rows, interpreted
    f_expr, g_expr = ref(z, p)
    jac_ref = ca.Function("jac_ref", [z, p], [ca.jacobian(g_expr, z)])
    grad_ref = ca.Function("grad_ref", [z, p], [ca.gradient(f_expr, z)])
    rng = np.random.default_rng(3)
    for _ in range(3):
        zv, pv = _point(pb, rng)
        g_new, J_new = pb.jacobian_stagewise(zv, pv)
        f_new, G_new = pb.gradient_stagewise(zv, pv)
        A = jac_ref(zv, pv).full()
        f_ref, g_ref = ref(zv, pv)
        np.testing.assert_allclose(np.asarray(g_new).ravel(), np.asarray(g_ref).ravel(), atol=1e-12)
        assert np.abs(A).max() > 0
        np.testing.assert_allclose(J_new.full(), A, rtol=1e-10, atol=1e-10 * np.abs(A).max())
        G = grad_ref(zv, pv).full().ravel()
        np.testing.assert_allclose(float(f_new), float(f_ref), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(G_new).ravel(), G, rtol=1e-9, atol=1e-9 * np.abs(G).max())


def test_stage_rows_are_the_model_dynamics_and_motor_rates() -> None:
    """The gap and rate rows evaluated numerically from the model's own step and tendon-length
    functions (not the NLP's expressions)."""
    model = TendrilModel(load_default_robot())
    pb = OCProblem(model, ProblemSettings(knots=8, expand=False), moving_mask(TaskSettings()))
    lay = pb.lay
    zv, pv = _point(pb, np.random.default_rng(5))
    g = lay.constraints.split(np.asarray(pb.jacobian_stagewise(zv, pv)[0]).ravel())
    X, U, _ = lay.split(zv)
    dt = 0.25
    step = np.stack([np.asarray(model.step(X[:, k], U[:, k], dt)).ravel() for k in range(lay.N)], axis=1)
    np.testing.assert_allclose(g["gap"], X[:, 1:] - step, atol=1e-14)
    L = np.stack([np.asarray(model.tendon_lengths(X[:, k])).ravel() for k in range(lay.N)], axis=1)
    np.testing.assert_allclose(g["rate"], L * np.expm1(U * dt), rtol=1e-9, atol=1e-15)
    for j, name in lay.bend_blocks:
        np.testing.assert_allclose(g[name].ravel(), X[3 * j + 1] ** 2 + X[3 * j + 2] ** 2, rtol=1e-12)
