"""The stage-wise Hessian that IPOPT gets equals the whole-NLP Gauss-Newton + cheap-curvature
Hessian written directly with CasADi AD (an independent construction over the full NLP), in
both orders of the decision variables and constraints (block after block, knot after knot)."""

import numpy as np
import pytest

from planner.optimal.method import moving_mask
from planner.optimal.params import ProblemSettings, TaskSettings
from planner.optimal.problem import OCProblem, Parameters
from tendril_model import load_default_robot, parse_robot
from tendril_model.description import default_robot_text


@pytest.mark.parametrize(("design", "order"), [("ring", "blocks"), ("opposed", "blocks"), ("ring", "stages")])
def test_stagewise_hessian_matches_reference(design: str, order: str) -> None:
    import tomllib

    doc = tomllib.loads(default_robot_text())
    doc["prickles"]["design"] = design
    from tendril_model import TendrilModel

    model = TendrilModel(parse_robot(doc) if design != "ring" else load_default_robot())
    pb = OCProblem(model, ProblemSettings(knots=24, expand=False), moving_mask(TaskSettings()), order=order)
    lay = pb.lay
    rng = np.random.default_rng(7)
    f_ref, f_new = pb.hessian_reference, pb.hessian_stagewise
    for _ in range(3):
        args = [rng.uniform(-1.0, 1.0, f_ref.size_in(i)[0]) for i in range(4)]
        X, U, S = lay.split(args[0])
        args[0] = lay.join(np.tile((model.q_reference() + 0.05)[:, None], lay.N + 1), U, S)  # valid lengths
        # weights and flags are non-negative
        p = {name: rng.uniform(0.0, 1.0, b.n) for name, b in lay.parameters.blocks.items()}
        p.update(q0=model.q_reference(), terminal_active=1.0, dt=0.25)  # dt, s
        args[1] = lay.parameter_vector(Parameters(**p))
        args[2] = np.array([0.7])
        A = f_ref(*args).full()
        B = f_new(*args).full()  # the upper triangle, as IPOPT takes it
        assert np.abs(A).max() > 0
        np.testing.assert_allclose(A, A.T, atol=1e-9 * np.abs(A).max())
        np.testing.assert_allclose(B, np.triu(A), rtol=1e-9, atol=1e-9 * np.abs(A).max())
