"""The stage-wise Hessian that IPOPT gets equals the whole-NLP Gauss-Newton + cheap-curvature
Hessian written directly with CasADi AD (an independent construction over the full NLP)."""

import numpy as np
import pytest

from planner.optimal.method import moving_mask
from planner.optimal.params import OptimalOptions
from planner.optimal.problem import OCProblem
from tendril_model import load_default_robot, parse_robot
from tendril_model.description import default_robot_text


@pytest.mark.parametrize("design", ["ring", "opposed"])
def test_stagewise_hessian_matches_reference(design: str) -> None:
    import tomllib

    doc = tomllib.loads(default_robot_text())
    doc["prickles"]["design"] = design
    from tendril_model import TendrilModel

    model = TendrilModel(parse_robot(doc) if design != "ring" else load_default_robot())
    opt = OptimalOptions(knots=24)
    pb = OCProblem(model, opt, moving_mask(opt))
    rng = np.random.default_rng(7)
    f_ref, f_new = pb.hessian_reference, pb.hessian_stagewise
    for _ in range(3):
        args = [rng.uniform(-1.0, 1.0, f_ref.size_in(i)[0]) for i in range(4)]
        args[0][: pb.lay.nx] = np.tile(model.q_reference() + 0.05, pb.lay.N + 1)  # valid lengths
        args[1] = rng.uniform(0.0, 1.0, f_ref.size_in(1)[0])  # weights and flags are non-negative
        args[1][:9] = model.q_reference()
        args[1][-2] = 1.0                                        # terminal active
        args[1][-1] = 0.25                                       # dt, s
        args[2] = np.array([0.7])
        A = f_ref(*args).full()
        B = f_new(*args).full()  # the upper triangle, as IPOPT takes it
        assert np.abs(A).max() > 0
        np.testing.assert_allclose(A, A.T, atol=1e-9 * np.abs(A).max())
        np.testing.assert_allclose(B, np.triu(A), rtol=1e-9, atol=1e-9 * np.abs(A).max())
