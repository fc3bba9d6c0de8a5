"""Coupled-tendon models of a three-section, nine-tendon robot with non-extensible sections.

Two tip models of the motor displacements, both piecewise constant curvature (PCC) per section:

* ``pcc``: each section's bend is a gain times the net pull of its own three tendons (no
  coupling, no slack, no mechanics): ``theta_j = g_j / r_j * (2/3) sum_k d_jk u(alpha_jk)``.
* ``slack``: an elastic backbone held by tendons that can only pull. The bend vectors
  ``theta`` (3 sections x 2, rad) minimise

      E = sum_j 1/2 (K_j / L_j) |theta_j|^2 + sum_i 1/2 c [d_i + delta_i - s_i(theta)]_+^2,

  where ``s_i = r_j sum_{k <= j} theta_k . u(alpha_i)`` is how much the path of tendon i (of
  section j, running parallel to the backbone through every section k <= j) shortens, ``d_i``
  is its pull at the motor, ``delta_i`` its pretension (> 0) or slack (< 0) at the zero
  reference, ``K_j`` the sections' bending stiffness and ``c`` the tendons' axial stiffness
  (finite c: tendon stretch). A tendon paid out beyond its slack carries nothing; a tip tendon
  bends every section it passes through. Only ratios matter for positions: ``K_1 = 1`` and the
  fit has ``log K_2/K_1``, ``log K_3/K_1`` and ``log K_1/(c r^2)``. Friction along the tendon
  path (hysteresis: the recordings repeat directions and have ``_hold`` samples) makes the
  effective pull lag the command: ``d_i - h * direction_i`` (:func:`with_directions`).

Both map the tip from the robot base frame (z along the straight backbone) to the tracker
frame by a rotation vector and a translation. Units: inputs and outputs in mm, angles in
rad inside, deg in reports; section lengths in mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

N_SEC = 3
N_TEN = 9


@dataclass(frozen=True)
class Geometry:
    """Section lengths and tendon radii (mm), and the nominal tendon angles (rad, 9)."""

    lengths_mm: tuple[float, float, float]
    radii_mm: tuple[float, float, float]
    angles_rad: tuple[float, ...]


# ----------------------------------------------------------------------------------------
# kinematics


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues)."""
    w = np.asarray(w, dtype=float)
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    small = th < 1e-8
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th ** 2 / 24.0, (1.0 - np.cos(ths)) / ths ** 2)
    return np.eye(3) + a * K + b * (K @ K)


def forward(theta: np.ndarray, lengths_mm: np.ndarray, marker_mm: np.ndarray | None = None) -> np.ndarray:
    """Tip positions (n, 3, mm, robot base frame) of bend vectors ``theta`` (n, 3, 2; rad, each
    section's bend angle times its bending direction in its own base frame); with
    ``marker_mm`` (3, tip frame) the tracked point that far from the backbone's end."""
    p, R = forward_pose(theta, lengths_mm)
    return p if marker_mm is None else p + R @ marker_mm


def forward_pose(theta: np.ndarray, lengths_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Backbone end (n, 3, mm) and its frame (n, 3, 3), robot base frame, of ``theta``."""
    n = theta.shape[0]
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    p = np.zeros((n, 3))
    for j in range(N_SEC):
        v = theta[:, j, :]
        th = np.linalg.norm(v, axis=1)
        small = th < 1e-8
        ths = np.where(small, 1.0, th)
        f1 = np.where(small, th / 2.0 - th ** 3 / 24.0, (1.0 - np.cos(ths)) / ths)   # (1-cos)/th
        f2 = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(ths) / ths)                 # sin/th
        L = lengths_mm[j]
        u = np.where(small[:, None], 0.0, v / ths[:, None])
        local = np.column_stack([L * f1 * u[:, 0], L * f1 * u[:, 1], L * f2])
        p = p + np.einsum("nij,nj->ni", R, local)
        w = np.column_stack([-v[:, 1], v[:, 0], np.zeros(n)])
        R = R @ _rotvec_matrix(w)
    return p, R


def with_directions(pull_mm: np.ndarray, eps_mm: float = 0.05) -> np.ndarray:
    """(n, 18): the pulls (n, 9, mm) and each tendon's direction of travel (+1 pulling, -1
    releasing), from the change since the previous row, held while it changes by less than
    ``eps_mm`` (a few servo quanta); 0 before the first move. The ``slack`` model's friction
    makes the effective pull lag the command by ``tendons.friction_mm`` in that direction."""
    out = np.zeros_like(pull_mm)
    last = np.zeros(pull_mm.shape[1])
    for i in range(1, len(pull_mm)):
        step = pull_mm[i] - pull_mm[i - 1]
        last = np.where(np.abs(step) > eps_mm, np.sign(step), last)
        out[i] = last
    return np.hstack([pull_mm, out])


def routing(radii_mm: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(9, 6): path shortening of each tendon (mm) per bend vector component (rad), tendon i
    of section j = i // 3 through sections 0..j at its own angle (parallel routing)."""
    A = np.zeros((N_TEN, 2 * N_SEC))
    for i in range(N_TEN):
        j = i // 3
        u = np.array([math.cos(angles[i]), math.sin(angles[i])])
        for k in range(j + 1):
            A[i, 2 * k:2 * k + 2] = radii_mm[j] * u
    return A


def slack_equilibrium(pull_mm: np.ndarray, A: np.ndarray, bend_stiffness: np.ndarray,
                      tendon_stiffness: float, active: np.ndarray | None = None,
                      iterations: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Bend vectors (n, 3, 2) minimising the energy of the module docstring, by semismooth
    Newton on the active (taut) set, and that set (n, 9, bool). ``pull_mm`` (n, 9) is
    ``d + delta``; ``bend_stiffness`` (3) is K_j / L_j; ``tendon_stiffness`` is c (both in the
    same arbitrary unit). ``iterations=0`` keeps the given ``active`` set (for derivatives)."""
    n = pull_mm.shape[0]
    active = pull_mm > 0 if active is None else active
    x = np.zeros((n, 2 * N_SEC))
    for _ in range(max(iterations, 1)):
        H, g = _slack_system(pull_mm, A, bend_stiffness, tendon_stiffness, active)
        x = np.linalg.solve(H, g[..., None])[..., 0]
        if iterations == 0:
            break
        new = pull_mm - np.einsum("na,ia->ni", x, A) > 0
        if np.array_equal(new, active):
            break
        active = new
    return x.reshape(n, N_SEC, 2), active


# ----------------------------------------------------------------------------------------
# parameter vectors


@dataclass(frozen=True)
class Spec:
    """One model's parameters: names, units, start values, bounds, prior (mean, sd; sd inf =
    no prior) in display units (deg, mm, log ratios)."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    start: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    prior_mean: np.ndarray
    prior_sd: np.ndarray


def _frame_entries() -> list[tuple[str, str, float, float, float, float, float]]:
    out = [(f"frame.rot_{a}_deg", "deg", 0.0, -180.0, 180.0, 0.0, math.inf) for a in "xyz"]
    out += [(f"frame.{a}_mm", "mm", 0.0, -1e4, 1e4, 0.0, math.inf) for a in "xyz"]
    return out


def model_spec(kind: str, geom: Geometry) -> Spec:
    """The parameter set of ``kind`` ("pcc" or "slack") for ``geom``.

    Tendon angles: the nominal ones, free within +-30 deg with a 10 deg prior (ASSUMED: the
    other lab's generation config lists deltas up to 8 deg); tendon 0 of the base section is
    the gauge (the frame rotation absorbs a common turn). Pretension/slack: prior 0 +- 1 mm
    (ASSUMED). Stiffness ratios: prior 0 +- 1.5 in natural log (ASSUMED: the sections are
    built alike). Radius gains (pcc: bending gains): prior 1 +- 0.3 (ASSUMED).
    """
    e = _frame_entries()
    for i in range(N_TEN):
        a = math.degrees(geom.angles_rad[i])
        sd = 0.0 if i == 0 else 10.0
        e.append((f"tendon{i}.angle_deg", "deg", a, a - 30.0 if i else a, a + 30.0 if i else a, a, sd))
    e += [(f"marker.{a}_mm", "mm", 0.0, -30.0, 30.0, 0.0, 10.0) for a in "xyz"]
    names = ("base", "middle", "tip")
    if kind == "pcc":
        e += [(f"{names[j]}.bending_gain", "", 1.0, 0.1, 5.0, 1.0, math.inf) for j in range(N_SEC)]
    elif kind == "slack":
        e += [(f"tendon{i}.pretension_mm", "mm", 0.0, -5.0, 5.0, 0.0, 1.0) for i in range(N_TEN)]
        e += [(f"{names[j]}.radius_gain", "", 1.0, 0.5, 2.0, 1.0, 0.3) for j in range(N_SEC)]
        e += [(f"{names[j]}.log_stiffness_ratio", "", 0.0, -4.0, 4.0, 0.0, 1.5) for j in (1, 2)]
        e.append(("tendons.log_compliance", "", -3.0, -9.0, 2.0, -3.0, math.inf))
        e.append(("tendons.friction_mm", "mm", 0.05, 0.0, 2.0, 0.0, math.inf))
    else:
        raise ValueError(kind)
    cols = list(zip(*e, strict=True))
    return Spec(tuple(cols[0]), tuple(cols[1]), np.array(cols[2]), np.array(cols[3]), np.array(cols[4]),
                np.array(cols[5]), np.array(cols[6]))


def bends(kind: str, spec: Spec, values: np.ndarray, geom: Geometry, pull_mm: np.ndarray,
          active: np.ndarray | None = None, iterations: int = 30) -> tuple[np.ndarray, np.ndarray | None]:
    """Bend vectors (n, 3, 2, rad) of tendon pulls ``pull_mm`` (n, 9, section-major, + = pull, mm;
    or (n, 18) with the directions of :func:`with_directions`)
    and, for ``slack``, the taut set (n, 9)."""
    v = dict(zip(spec.names, values, strict=True))
    angles = np.radians([v[f"tendon{i}.angle_deg"] for i in range(N_TEN)])
    r = np.asarray(geom.radii_mm, dtype=float)
    if kind == "pcc":
        gains = np.array([v[f"{s}.bending_gain"] for s in SECTIONS])
        U = np.column_stack([np.cos(angles), np.sin(angles)])                 # (9, 2)
        w = (2.0 / 3.0) * np.repeat(gains / r, 3)[None, :] * pull_mm[:, :N_TEN]   # (n, 9)
        return np.einsum("nsk,skc->nsc", w.reshape(-1, N_SEC, 3), U.reshape(N_SEC, 3, 2)), None
    return slack_equilibrium(*_slack_terms(spec, values, geom, pull_mm), active, iterations)


def _slack_terms(spec: Spec, values: np.ndarray, geom: Geometry,
                 pull_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(d + delta (n, 9), routing A (9, 6), K_j / L_j (3), c) of the slack model."""
    v = dict(zip(spec.names, values, strict=True))
    angles = np.radians([v[f"tendon{i}.angle_deg"] for i in range(N_TEN)])
    L = np.asarray(geom.lengths_mm, dtype=float)
    r = np.asarray(geom.radii_mm, dtype=float)
    r_eff = r * np.array([v[f"{s}.radius_gain"] for s in SECTIONS])
    K = np.array([1.0, math.exp(v["middle.log_stiffness_ratio"]), math.exp(v["tip.log_stiffness_ratio"])])
    c = 1.0 / (math.exp(v["tendons.log_compliance"]) * r[0] ** 2)
    delta = np.array([v[f"tendon{i}.pretension_mm"] for i in range(N_TEN)])
    d, direction = pull_mm[:, :N_TEN], pull_mm[:, N_TEN:]
    if direction.shape[1]:
        d = d - v["tendons.friction_mm"] * direction
    return d + delta, routing(r_eff, angles), K / L * L[0], c


def _slack_system(b: np.ndarray, A: np.ndarray, K: np.ndarray, c: float,
                  active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H (n, 6, 6) and g (n, 6) of the equilibrium H x = g for a given taut set."""
    n = b.shape[0]
    W = c * active
    AA = np.einsum("ia,ib->iab", A, A).reshape(N_TEN, -1)
    H = np.einsum("ni,ij->nj", W, AA).reshape(n, 2 * N_SEC, 2 * N_SEC)   # einsum: no BLAS threads
    H += np.diag(np.repeat(K, 2))
    return H, np.einsum("ni,ia->na", W * b, A)


SECTIONS = ("base", "middle", "tip")


def frame_transform(spec: Spec, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), t (3, mm)): tracker = R robot + t."""
    v = dict(zip(spec.names, values, strict=True))
    R = _rotvec_matrix(np.radians([v["frame.rot_x_deg"], v["frame.rot_y_deg"], v["frame.rot_z_deg"]]))
    return R, np.array([v["frame.x_mm"], v["frame.y_mm"], v["frame.z_mm"]])


def predict(kind: str, spec: Spec, values: np.ndarray, geom: Geometry, pull_mm: np.ndarray) -> np.ndarray:
    """Tips (n, 3, mm, tracker frame) of tendon pulls ``pull_mm`` (n, 9 or 18: see :func:`bends`)."""
    theta, _ = bends(kind, spec, values, geom, pull_mm)
    R, t = frame_transform(spec, values)
    return forward(theta, np.asarray(geom.lengths_mm, dtype=float), marker(spec, values)) @ R.T + t


def marker(spec: Spec, values: np.ndarray) -> np.ndarray:
    """The tracked point in the tip frame (3, mm)."""
    v = dict(zip(spec.names, values, strict=True))
    return np.array([v["marker.x_mm"], v["marker.y_mm"], v["marker.z_mm"]])


def predict_jacobian(kind: str, spec: Spec, values: np.ndarray, geom: Geometry, pull_mm: np.ndarray,
                     step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Tips (n, 3, mm) and their Jacobian (n, 3, n_params) per display unit. Frame parameters
    are differentiated on the fixed shape; the others through the bend vectors: ``pcc``'s are
    linear in the pulls (forward differences), ``slack``'s by the implicit function theorem on
    H x = g with the taut set held (the model is smooth within a set of taut tendons, so this is
    its derivative there); the tip's derivative in the bend vectors by forward differences."""
    L = np.asarray(geom.lengths_mm, dtype=float)
    theta, active = bends(kind, spec, values, geom, pull_mm)
    mk = marker(spec, values)
    end, R_tip = forward_pose(theta, L)
    p = end + R_tip @ mk
    R, t = frame_transform(spec, values)
    m = p @ R.T + t
    J = np.zeros(m.shape + (len(values),))
    dp_dx = _shape_jacobian(theta, L, p, mk)
    x = theta.reshape(len(theta), -1)
    if kind == "slack":
        H, g = _slack_system(*_slack_terms(spec, values, geom, pull_mm), active)
        Hinv = np.linalg.inv(H)
    for k, name in enumerate(spec.names):
        if spec.lower[k] == spec.upper[k]:
            continue
        h = step * max(1.0, abs(values[k]))
        v = values.copy()
        v[k] += h
        if name.startswith("marker."):
            J[:, :, k] = R_tip[:, :, "xyz".index(name[7])] @ R.T
            continue
        if name.startswith("frame."):
            if name.endswith("_mm"):
                J[:, "xyz".index(name[6]), k] = 1.0
                continue
            R2, _ = frame_transform(spec, v)
            J[:, :, k] = (p @ (R2 - R).T) / h
            continue
        if kind == "slack":
            H2, g2 = _slack_system(*_slack_terms(spec, v, geom, pull_mm), active)
            dx = np.einsum("nab,nb->na", Hinv, (g2 - g) - np.einsum("nab,nb->na", H2 - H, x)) / h
            J[:, :, k] = np.einsum("nia,na->ni", dp_dx, dx) @ R.T
            continue
        th2, _ = bends(kind, spec, v, geom, pull_mm)
        J[:, :, k] = np.einsum("nia,na->ni", dp_dx, (th2.reshape(len(x), -1) - x) / h) @ R.T
    return m, J


def _shape_jacobian(theta: np.ndarray, L: np.ndarray, p: np.ndarray, mk: np.ndarray, h: float = 1e-7) -> np.ndarray:
    """d tip / d bend vector (n, 3, 6), robot frame, by forward differences."""
    n = theta.shape[0]
    flat = theta.reshape(n, -1)
    out = np.zeros((n, 3, flat.shape[1]))
    for a in range(flat.shape[1]):
        t2 = flat.copy()
        t2[:, a] += h
        out[:, :, a] = (forward(t2.reshape(theta.shape), L, mk) - p) / h
    return out
