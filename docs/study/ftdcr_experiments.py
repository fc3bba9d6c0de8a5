"""Terms tried on the FTDCR v4 recordings and not built (docs/calibration.md, "The FTDCR v4").

Each experiment refits the chosen ``slack`` model on train.csv (the mapping from
tendon_pull.csv, as ``tendril calibrate --pull`` does) and scores the lab's held-out val.csv:

* ``shift``: the servo columns shifted in time against the tracker by tau (s), both files;
* ``pull``: whether tendon_pull.csv's rows are already among the fitted ones;
* ``capstan``: a distal tendon's tension falls by exp(-mu * sum of the proximal sections' bend
  angles) where it runs through them (fixed-point on the bends; the fit by finite differences);
* ``bends``: the validation error of the plain fit by pattern group and binned by how far the
  tip drops (the size of the combined bend), and the largest total bend in each file;
* ``stiffening``: each section's bending stiffness K_j (1 + beta |theta_j|^2) (a backbone that
  stiffens at large bends; fixed point on the secant stiffness);
* ``gravity``: a distributed weight along the backbone axis, mu sum_k w_k z_k added to the
  energy (mu > 0 pulls the tip towards +z, a robot hanging tip down; fixed point).

Units: mm (errors: RMS per axis x, y, z; mean tip error; mean tip error with the mean offset
removed), s, dimensionless mu. A study script, slow parts a minute each:

    .venv/bin/python docs/study/ftdcr_experiments.py
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from tendril_model.calibration import tendons as td
from tendril_model.calibration.recordings import Recording, load_recording
from tendril_model.calibration.robot_template import InitOptions, robot_init_text
from tendril_model.calibration.tendon_run import geometry, order_sections, run_model, turned
from tendril_model.description import parse_robot

LAB = Path("tests/data/shared/external/opencr_mujoco_sysid/ftdcr_v4")


def scores(pred: np.ndarray, tip: np.ndarray) -> str:
    e = pred - tip
    aligned = e - e.mean(axis=0)
    rms = ", ".join(f"{x:.2f}" for x in np.sqrt(np.mean(e ** 2, axis=0)))
    return (f"RMS {rms}; mean {np.linalg.norm(e, axis=1).mean():.2f}, "
            f"offset removed {np.linalg.norm(aligned, axis=1).mean():.2f}")


def shifted(rec: Recording, tau: float) -> Recording:
    t = rec.t_s
    return replace(rec, servo_mm=np.column_stack([np.interp(t - tau, t, c) for c in rec.servo_mm.T]))


def main() -> None:
    text = robot_init_text(InitOptions(name="ftdcr_v4", lengths_mm=(60.0, 62.5, 64.0), tendon_radius_mm=4.5,
                                       outer_diameter_mm=11.0))
    robot = parse_robot(tomllib.loads(text), "robot init")
    geom = geometry(robot)
    train, pull, val = (load_recording(LAB / f, f) for f in ("train.csv", "tendon_pull.csv", "val.csv"))
    nominal = [math.degrees(a) for s in robot.sections for a in s.tendon_angles_rad]
    mapping = order_sections(geom, pull, nominal, train)
    geom = turned(geom, mapping)        # the fits' centre (no turn on the v4)

    base = run_model("slack", geom, train, mapping, val, None, 5)
    print("slack as built: CV", np.round(base.cv_scores["rms_xyz_mm"], 2), "| val", base.validation["mean_error_mm"])

    for tau in (-0.2, -0.1, 0.1, 0.2):
        r = run_model("slack", geom, shifted(train, tau), mapping, shifted(val, tau), None, 5)
        print(f"shift {tau:+.1f} s: CV {np.round(r.cv_scores['rms_xyz_mm'], 2)} | "
              f"val mean {r.validation['mean_error_mm']:.2f}")

    p_rows = pull.n
    same = bool(np.array_equal(train.t_s[:p_rows], pull.t_s) and np.array_equal(train.tip_mm[:p_rows], pull.tip_mm))
    print(f"tendon_pull.csv is train.csv's first {p_rows} rows: {same} (so it is fitted already)")

    spec, v0 = base.fit.spec, base.fit.values
    p_train = td.with_directions(mapping.pulls(train.servo_mm))
    p_val = td.with_directions(mapping.pulls(val.servo_mm))
    for mu in (-0.15, 0.1, 0.3):
        v = refit(lambda v, p, mu=mu: capstan_predict(spec, v, geom, p, mu), spec, v0, p_train, train.tip_mm)
        print(f"capstan mu {mu:+.2f}: val {scores(capstan_predict(spec, v, geom, p_val, mu), val.tip_mm)}")

    for beta in (0.3, 1.0, 3.0, 10.0):
        v = refit(lambda v, p, beta=beta: stiffening_predict(spec, v, geom, p, beta), spec, v0, p_train, train.tip_mm)
        print(f"stiffening beta {beta:g}: val {scores(stiffening_predict(spec, v, geom, p_val, beta), val.tip_mm)}")
    for mu in (-2e-5, -1e-5, 1e-5):
        v = refit(lambda v, p, mu=mu: gravity_predict(spec, v, geom, p, mu), spec, v0, p_train, train.tip_mm)
        print(f"gravity mu {mu:+g}: val {scores(gravity_predict(spec, v, geom, p_val, mu), val.tip_mm)}")

    pred = td.predict("slack", spec, v0, geom, p_val)
    labels = np.array(val.labels)
    for group in ("all3_same", "all3_scurve", "all3_spiral"):
        rows = np.array([group in s for s in labels])
        e = pred[rows] - val.tip_mm[rows]
        print(f"val {group} rows: {rows.sum()}, RMS x, y, z {np.round(np.sqrt(np.mean(e ** 2, axis=0)), 2)}, "
              f"mean error {np.linalg.norm(e, axis=1).mean():.2f}")
    total = {}
    for name, p in (("train", p_train), ("val", p_val)):
        theta, _ = td.bends("slack", spec, v0, geom, p)
        total[name] = np.degrees(np.linalg.norm(theta, axis=2)).sum(axis=1)
    print(f"total bend (sum of the three sections' bend angles, slack model): train at most {total['train'].max():.1f}"
          f" deg; val at most {total['val'].max():.1f} deg, {int((total['val'] > total['train'].max()).sum())} val "
          f"rows beyond the training range")
    drop = train.tip_mm[:, 2].max() - val.tip_mm[:, 2]
    for lo, hi in ((0, 10), (10, 20), (20, 30), (30, 40), (40, 60), (60, 1e9)):
        rows = (drop >= lo) & (drop < hi)
        e = pred[rows] - val.tip_mm[rows]
        print(f"val rows whose tip drops {lo}-{hi:g} mm: {rows.sum()}, mean error x, y, z "
              f"{np.round(e.mean(axis=0), 2)}, RMS {np.round(np.sqrt(np.mean(e ** 2, axis=0)), 2)}")


def refit(model, spec: td.Spec, v0: np.ndarray, pull: np.ndarray, tip: np.ndarray, nfev: int = 30) -> np.ndarray:
    """The free parameters of ``spec`` refitted from ``v0`` for ``model(values, pull) -> tips``
    (bounded least squares, finite differences)."""
    free = spec.lower < spec.upper

    def residual(x: np.ndarray) -> np.ndarray:
        v = v0.copy()
        v[free] = x
        return (model(v, pull) - tip).ravel()

    sol = least_squares(residual, v0[free], bounds=(spec.lower[free], spec.upper[free]), x_scale="jac",
                        max_nfev=nfev, diff_step=1e-6)
    v = v0.copy()
    v[free] = sol.x
    return v


def _fixed_point_tips(spec: td.Spec, values: np.ndarray, geom: td.Geometry, pull: np.ndarray, stiffness,
                      force, damping: float) -> np.ndarray:
    """Tips (n, 3, mm) of the slack equilibrium with the section stiffness ``stiffness(x)`` (n, 6)
    and an extra generalised force ``force(x)`` (n, 6) at the bends x, by damped fixed point."""
    b, A, K, c = td._slack_terms(spec, values, geom, pull)
    n = b.shape[0]
    L = np.asarray(geom.lengths_mm, float)
    x = np.zeros((n, 6))
    active = b > 0
    for _ in range(12):
        H = np.einsum("ni,ia,ib->nab", c * active, A, A) + stiffness(x, K)[:, :, None] * np.eye(6)[None]
        new = np.linalg.solve(H, (np.einsum("ni,ia->na", c * active * b, A) + force(x, L))[..., None])[..., 0]
        active = b - new @ A.T > 0
        if np.max(np.abs(new - x)) < 1e-9:
            x = new
            break
        x = damping * x + (1.0 - damping) * new
    R, t = td.frame_transform(spec, values)
    return td.forward(x.reshape(n, 3, 2), L, td.marker(spec, values)) @ R.T + t


def stiffening_predict(spec: td.Spec, values: np.ndarray, geom: td.Geometry, pull: np.ndarray,
                       beta: float) -> np.ndarray:
    """Tips with each section's stiffness K_j (1 + beta |theta_j|^2) (secant)."""
    def stiffness(x: np.ndarray, K: np.ndarray) -> np.ndarray:
        angle = np.linalg.norm(x.reshape(len(x), 3, 2), axis=2)
        return np.repeat(K[None] * (1.0 + beta * angle ** 2), 2, axis=1)
    return _fixed_point_tips(spec, values, geom, pull, stiffness, lambda x, L: 0.0, 0.0)


def gravity_predict(spec: td.Spec, values: np.ndarray, geom: td.Geometry, pull: np.ndarray, mu: float) -> np.ndarray:
    """Tips with mu sum_k w_k z_k (the axial height of each section's midpoint and end, weighted
    by half its length) added to the energy; its gradient by forward differences."""
    def height(x: np.ndarray, L: np.ndarray) -> np.ndarray:
        n, total = len(x), 0.0
        for j in range(3):
            for f in (0.5, 1.0):
                th, Lm = x.reshape(n, 3, 2).copy(), L.copy()
                th[:, j] *= f
                Lm[j] *= f
                th[:, j + 1:], Lm[j + 1:] = 0.0, 0.0
                total = total + 0.5 * L[j] * td.forward(th, Lm)[:, 2]
        return total

    def force(x: np.ndarray, L: np.ndarray, h: float = 1e-6) -> np.ndarray:
        z0 = height(x, L)
        out = np.zeros_like(x)
        for a in range(x.shape[1]):
            x2 = x.copy()
            x2[:, a] += h
            out[:, a] = (height(x2, L) - z0) / h
        return mu * out
    return _fixed_point_tips(spec, values, geom, pull, lambda x, K: np.tile(np.repeat(K, 2), (len(x), 1)), force, 0.5)


def capstan_predict(spec: td.Spec, values: np.ndarray, geom: td.Geometry, pull: np.ndarray, mu: float) -> np.ndarray:
    """Tips (n, 3, mm) of the slack model with the force a tendon delivers to section k scaled by
    exp(-mu * the bend angles of the sections below k), the bends found by fixed point."""
    b, A, K, c = td._slack_terms(spec, values, geom, pull)
    n = b.shape[0]
    x = np.zeros((n, 6))
    active = b > 0
    for _ in range(6):
        angle = np.linalg.norm(x.reshape(n, 3, 2), axis=2)
        w = np.repeat(np.exp(-mu * (np.cumsum(angle, axis=1) - angle)), 2, axis=1)      # (n, 6)
        for _ in range(20):
            Aw = A[None] * w[:, None, :]
            H = np.einsum("ni,nia,ib->nab", c * active, Aw, A) + np.diag(np.repeat(K, 2))[None]
            x = np.linalg.solve(H, np.einsum("ni,nia->na", c * active * b, Aw)[..., None])[..., 0]
            taut = b - x @ A.T > 0
            if np.array_equal(taut, active):
                break
            active = taut
    R, t = td.frame_transform(spec, values)
    return td.forward(x.reshape(n, 3, 2), np.asarray(geom.lengths_mm, float), td.marker(spec, values)) @ R.T + t


if __name__ == "__main__":
    main()
