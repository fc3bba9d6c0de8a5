"""Exact, vectorised signed distance between robot capsules and primitives.

Convention (all kernels): a robot capsule is the segment p0 -> p1 (world, metres) inflated by
r.  The signed distance is ``d = min_t sdf_obj(p0 + t (p1 - p0)) - r`` over t in [0, 1]:
the exact separation distance when apart, the exact (negative) penetration depth while the
capsule axis stays outside the obstacle (d > -r), and minus the depth of the deepest axis
point beyond that.  ``n`` is the unit normal pointing FROM the obstacle TO the robot,
``w_scene`` lies on the obstacle surface, ``w_robot = q - r n`` on the capsule surface (q the
axis point), so that ``w_robot - w_scene = d n``.

All functions take arrays of N pairs and return ``(d, w_robot, w_scene, n)`` with shapes
(N,), (N, 3), (N, 3), (N, 3).
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def _perp(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each row of v (rows may be zero: returns +x then)."""
    a = np.where(np.abs(v[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    p = np.cross(v, a)
    n = np.linalg.norm(p, axis=1, keepdims=True)
    return np.where(n > _EPS, p / np.maximum(n, _EPS), np.array([[1.0, 0, 0]]))


def _finish_local(center, R, q, outside, c_out, c_in, n_out, n_in, sdf, r):
    """Pick the outside/inside closest point and normal (local frame), map to the world."""
    n_l = np.where(outside[:, None], n_out, n_in)
    c_l = np.where(outside[:, None], c_out, c_in)
    q_w = center + np.einsum("nij,nj->ni", R, q)
    c_w = center + np.einsum("nij,nj->ni", R, c_l)
    n_w = np.einsum("nij,nj->ni", R, n_l)
    return _finish(q_w, c_w, n_w, sdf, r)


def _finish(q: np.ndarray, c: np.ndarray, n: np.ndarray, sdf: np.ndarray, r: np.ndarray):
    d = sdf - r
    return d, q - r[:, None] * n, c, n


# ----------------------------------------------------------------------------- sphere
def capsule_sphere(p0, p1, r, center, radius):
    """Capsule (p0, p1, r) against spheres (center, radius)."""
    d = p1 - p0
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", center - p0, d) / np.maximum(dd, _EPS), 0.0, 1.0)
    q = p0 + t[:, None] * d
    v = q - center
    dist = np.linalg.norm(v, axis=1)
    n = np.where(dist[:, None] > _EPS, v / np.maximum(dist, _EPS)[:, None], _perp(d))
    c = center + radius[:, None] * n
    return _finish(q, c, n, dist - radius, r)


# ----------------------------------------------------------------------------- capsule
def closest_segment_segment(p0, p1, q0, q1):
    """Closest points of segments p0-p1 and q0-q1 (Ericson, RTCD 5.1.9), vectorised.
    Returns (s, t, cp, cq)."""
    d1 = p1 - p0
    d2 = q1 - q0
    rr = p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, rr)
    c = np.einsum("ij,ij->i", d1, rr)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    a_ok = a > _EPS
    e_ok = e > _EPS
    s = np.where(
        denom > _EPS * np.maximum(a * e, _EPS),
        np.clip((b * f - c * e) / np.where(denom > 0, denom, 1), 0, 1),
        0.0,
    )
    s = np.where(a_ok, s, 0.0)
    t = np.where(e_ok, (b * s + f) / np.where(e_ok, e, 1), 0.0)
    # clamp t and recompute s
    t_lo = t < 0
    t_hi = t > 1
    s = np.where(t_lo & a_ok, np.clip(-c / np.where(a_ok, a, 1), 0, 1), s)
    s = np.where(t_hi & a_ok, np.clip((b - c) / np.where(a_ok, a, 1), 0, 1), s)
    t = np.clip(t, 0, 1)
    # segment p degenerate: t from projecting p0
    t = np.where(~a_ok & e_ok, np.clip(f / np.where(e_ok, e, 1), 0, 1), t)
    cp = p0 + s[:, None] * d1
    cq = q0 + t[:, None] * d2
    return s, t, cp, cq


def capsule_capsule(p0, p1, r, q0, q1, radius):
    """Robot capsule (p0, p1, r) against obstacle capsules (q0, q1, radius)."""
    _, _, cp, cq = closest_segment_segment(p0, p1, q0, q1)
    v = cp - cq
    dist = np.linalg.norm(v, axis=1)
    fb = np.cross(p1 - p0, q1 - q0)
    fbn = np.linalg.norm(fb, axis=1, keepdims=True)
    fb = np.where(fbn > _EPS, fb / np.maximum(fbn, _EPS), _perp(p1 - p0))
    n = np.where(dist[:, None] > _EPS, v / np.maximum(dist, _EPS)[:, None], fb)
    c = cq + radius[:, None] * n
    return _finish(cp, c, n, dist - radius, r)


# ----------------------------------------------------------------------------- box
def box_sdf_local(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Signed distance of local points x (..., 3) to boxes of half sides h (..., 3)."""
    q = np.abs(x) - h
    out = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    ins = np.minimum(q.max(axis=-1), 0.0)
    return out + ins


def segment_box_local(p0: np.ndarray, p1: np.ndarray, h: np.ndarray):
    """Exact minimiser of the box SDF along local segments (box centred, axis aligned).

    The SDF along the segment is convex and piecewise: quadratic outside the box (breakpoints
    where a coordinate crosses +-h_i) and the max of linear pieces inside.  Every local
    minimum lies at a breakpoint, at a quadratic piece's stationary point, at a kink of |x_i|
    or where two linear pieces cross; all those candidates are evaluated exactly.
    Returns (t, q, sdf)."""
    N = len(p0)
    d = p1 - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        nz = np.abs(d) > _EPS
        inv = np.where(nz, 1.0 / np.where(nz, d, 1.0), 0.0)
        bp = np.concatenate(
            [
                np.zeros((N, 1)),
                np.ones((N, 1)),
                np.where(nz, (h - p0) * inv, 0.0),
                np.where(nz, (-h - p0) * inv, 0.0),
            ],
            axis=1,
        )
    bp = np.sort(np.clip(bp, 0.0, 1.0), axis=1)  # (N, 8)
    lo, hi = bp[:, :-1], bp[:, 1:]  # (N, 7) intervals
    mid = 0.5 * (lo + hi)
    xm = p0[:, None, :] + mid[:, :, None] * d[:, None, :]  # (N, 7, 3)
    s = np.where(xm > h[:, None, :], 1.0, np.where(xm < -h[:, None, :], -1.0, 0.0))
    act = s != 0
    off = p0[:, None, :] - s * h[:, None, :]
    num = -np.sum(np.where(act, off * d[:, None, :], 0.0), axis=2)
    den = np.sum(np.where(act, d[:, None, :] ** 2, 0.0), axis=2)
    tq = np.where(den > _EPS, num / np.where(den > _EPS, den, 1.0), mid)
    tq = np.clip(tq, lo, hi)
    cands = [bp, tq]
    # inside candidates (only matter where the segment meets the box)
    with np.errstate(divide="ignore", invalid="ignore"):
        kink = np.where(nz, -p0 * inv, 0.0)
        cands.append(np.clip(kink, 0, 1))
        cr = []
        for i, j in ((0, 1), (0, 2), (1, 2)):
            for si in (1.0, -1.0):
                for sj in (1.0, -1.0):
                    den2 = si * d[:, i] - sj * d[:, j]
                    ok = np.abs(den2) > _EPS
                    tt = (h[:, i] - h[:, j] - si * p0[:, i] + sj * p0[:, j]) / np.where(ok, den2, 1.0)
                    cr.append(np.where(ok, tt, 0.0))
        cands.append(np.clip(np.stack(cr, axis=1), 0, 1))
    T = np.concatenate(cands, axis=1)  # (N, 8 + 7 + 3 + 12)
    X = p0[:, None, :] + T[:, :, None] * d[:, None, :]
    S = box_sdf_local(X, h[:, None, :])
    k = np.argmin(S, axis=1)
    idx = np.arange(N)
    return T[idx, k], X[idx, k], S[idx, k]


def capsule_box(p0, p1, r, center, R, half):
    """Robot capsule (p0, p1, r) against boxes (center (N,3), rotation R (N,3,3) local->world,
    half sides (N,3)).  Exact (see :func:`segment_box_local`)."""
    lp0 = np.einsum("nji,nj->ni", R, p0 - center)
    lp1 = np.einsum("nji,nj->ni", R, p1 - center)
    _, q, sdf = segment_box_local(lp0, lp1, half)
    qa = np.abs(q) - half
    outside = sdf > _EPS
    c_out = np.clip(q, -half, half)
    v = q - c_out
    vn = np.linalg.norm(v, axis=1, keepdims=True)
    n_out = v / np.maximum(vn, _EPS)
    kax = np.argmax(qa, axis=1)
    idx = np.arange(len(q))
    sg = np.where(q[idx, kax] >= 0, 1.0, -1.0)
    n_in = np.zeros_like(q)
    n_in[idx, kax] = sg
    c_in = q.copy()
    c_in[idx, kax] = sg * half[idx, kax]
    return _finish_local(center, R, q, outside, c_out, c_in, n_out, n_in, sdf, r)


# ----------------------------------------------------------------------------- cylinder
def cylinder_sdf_local(x: np.ndarray, radius: np.ndarray, hl: np.ndarray) -> np.ndarray:
    """Signed distance of local points (..., 3) to cylinders (axis z, radius, half length hl)."""
    rho = np.hypot(x[..., 0], x[..., 1]) - radius
    dz = np.abs(x[..., 2]) - hl
    out = np.hypot(np.maximum(rho, 0), np.maximum(dz, 0))
    return out + np.minimum(np.maximum(rho, dz), 0)


def capsule_cylinder(p0, p1, r, center, R, radius, hl, iters: int = 64):
    """Robot capsule against cylinders (center, R local->world with axis = local z, radius,
    half length hl).  The cylinder SDF along the segment is convex: golden-section search in t
    (``iters`` steps, interval 0.618**iters), then closed-form witness and normal."""
    lp0 = np.einsum("nji,nj->ni", R, p0 - center)
    lp1 = np.einsum("nji,nj->ni", R, p1 - center)
    d = lp1 - lp0
    g = 0.5 * (np.sqrt(5) - 1)
    a = np.zeros(len(lp0))
    b = np.ones(len(lp0))
    c1 = b - g * (b - a)
    c2 = a + g * (b - a)

    def f(t):
        return cylinder_sdf_local(lp0 + t[:, None] * d, radius, hl)

    f1, f2 = f(c1), f(c2)
    for _ in range(iters):
        left = f1 <= f2
        b = np.where(left, c2, b)
        a = np.where(left, a, c1)
        xn = np.where(left, b - g * (b - a), a + g * (b - a))
        fn = f(xn)
        c2, f2, c1, f1 = (
            np.where(left, c1, xn),
            np.where(left, f1, fn),
            np.where(left, xn, c2),
            np.where(left, fn, f2),
        )
    T = np.stack([np.zeros_like(a), np.ones_like(a), 0.5 * (a + b)], axis=1)
    X = lp0[:, None, :] + T[:, :, None] * d[:, None, :]
    S = cylinder_sdf_local(X, radius[:, None], hl[:, None])
    k = np.argmin(S, axis=1)
    idx = np.arange(len(lp0))
    q, sdf = X[idx, k], S[idx, k]
    rho = np.hypot(q[:, 0], q[:, 1])
    radial = np.where(
        rho[:, None] > _EPS,
        np.stack([q[:, 0], q[:, 1], np.zeros_like(rho)], 1) / np.maximum(rho, _EPS)[:, None],
        np.array([[1.0, 0, 0]]),
    )
    zc = np.clip(q[:, 2], -hl, hl)
    rc = np.minimum(rho, radius)
    c_out = np.stack([radial[:, 0] * rc, radial[:, 1] * rc, zc], axis=1)
    v = q - c_out
    vn = np.linalg.norm(v, axis=1, keepdims=True)
    outside = sdf > _EPS
    n_out = v / np.maximum(vn, _EPS)
    drho = rho - radius
    dz = np.abs(q[:, 2]) - hl
    side = drho >= dz
    sz = np.where(q[:, 2] >= 0, 1.0, -1.0)
    n_in = np.where(side[:, None], radial, np.stack([0 * sz, 0 * sz, sz], 1))
    c_in = np.where(
        side[:, None],
        np.stack([radial[:, 0] * radius, radial[:, 1] * radius, q[:, 2]], 1),
        np.stack([q[:, 0], q[:, 1], sz * hl], 1),
    )
    return _finish_local(center, R, q, outside, c_out, c_in, n_out, n_in, sdf, r)
