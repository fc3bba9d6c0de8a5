"""Reference vectors (../shared/vectors/kinematics_v1.json, mm) against the closed-form model (SI)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tendril_model import TendrilModel

VECTORS = Path(__file__).resolve().parent / "data" / "shared" / "vectors" / "kinematics_v1.json"
MM = 1e-3


@pytest.fixture(scope="module")
def vectors() -> dict[str, Any]:
    return json.loads(VECTORS.read_text())


def q_si(case: dict[str, Any]) -> np.ndarray:
    q = np.array(case["section_q"], dtype=float).ravel()
    q[0::3] *= MM
    return q


def test_vector_file_matches_default_robot(vectors: dict[str, Any], model: TendrilModel) -> None:
    assert vectors["format"] == "tendril-kinematics-vectors/1"
    assert vectors["units"] == {"length": "mm", "angle": "rad"}
    assert len(vectors["cases"]) == 40
    for j, sec in enumerate(model.robot.sections):
        assert sec.tendon_radius_m == pytest.approx(vectors["tendon_radius_mm"][j] * MM, rel=1e-15)
        np.testing.assert_allclose(np.degrees(sec.tendon_angles_rad), vectors["tendon_angles_deg"][j],
                                   atol=1e-12)


def test_all_cases(vectors: dict[str, Any], model: TendrilModel) -> None:
    cases = vectors["cases"]
    Q = np.array([q_si(c) for c in cases])
    p, R = model.evaluate(model.tip_pose, Q)
    (P,) = model.evaluate(model.backbone, Q)
    (L,) = model.evaluate(model.tendon_lengths, Q)
    p_ref = np.array([c["tip_position_mm"] for c in cases])
    R_ref = np.array([c["tip_rotation"] for c in cases])
    P_ref = np.array([c["backbone_mm_at_fifths"] for c in cases])  # (40, 15, 3)
    L_ref = np.array([c["tendon_length_mm"] for c in cases])
    assert P.shape == (40, 3, 15)
    np.testing.assert_allclose(p / MM, p_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(R, R_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(L / MM, L_ref, rtol=0, atol=1e-9)
    # Interior backbone points of the reference come from the integrator's dense output and
    # carry ~1e-12 relative error (up to 1.1e-9 mm at ~1 m); section ends agree to ~1e-10 mm.
    np.testing.assert_allclose(P.transpose(0, 2, 1) / MM, P_ref, rtol=0, atol=2e-9)
    np.testing.assert_allclose(P[:, :, 4::5].transpose(0, 2, 1) / MM, P_ref[:, 4::5], rtol=0, atol=5e-10)


def test_compiled_twin_agrees_with_vm(vectors: dict[str, Any], model: TendrilModel) -> None:
    Q = np.array([q_si(c) for c in vectors["cases"]])
    slow = model.evaluate(model.bundle(), Q)
    fast = model.evaluate_fast(model.bundle(), Q)
    for a, b in zip(slow, fast, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
