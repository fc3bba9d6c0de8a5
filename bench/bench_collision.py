"""Benchmark: batched capsule-chain queries against the default rack (builtin:iss-rack).

Times ``CollisionWorld.query`` for 200 knots x 40 capsules (margin 0.05 m), plus
``min_distance`` and ``in_collision``; reports the median over repeats (ms per batch) and
capsule-object narrow-phase queries per second.  Robot poses are circumnutating-ish capsule
chains entering along the base axis (simple constant-curvature geometry, metres).
"""

from __future__ import annotations

import time

import numpy as np

from scenes import CollisionWorld, build_iss_rack

K_KNOTS = 200
N_CAPS = 40
MARGIN = 0.05
TARGET_MS = 30.0


def _arc(p: np.ndarray, R: np.ndarray, length: float, kappa: float, phi: float, n: int):
    """Points of a constant-curvature arc (n segments) starting at p with frame R (z tangent)."""
    s = np.linspace(0.0, length, n + 1)
    if abs(kappa) < 1e-9:
        loc = np.stack([0 * s, 0 * s, s], axis=1)
    else:
        loc = np.stack([(1 - np.cos(kappa * s)) / kappa, 0 * s, np.sin(kappa * s) / kappa], axis=1)
    c, si = np.cos(phi), np.sin(phi)
    Rz = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]])
    pts = p + (R @ Rz @ loc.T).T
    th = kappa * length
    Ry = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    return pts, R @ Rz @ Ry @ Rz.T


def robot_chains(scene, k: int = K_KNOTS, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, radius) for k circumnutating poses: base 0.616 m (12 capsules, slight bend),
    middle 0.29-0.50 m (16) and tip 0.10-0.21 m (12), bend phase sweeping with the knot."""
    rng = np.random.default_rng(seed)
    base = scene.base_pose
    A = np.empty((k, N_CAPS, 3))
    B = np.empty((k, N_CAPS, 3))
    for i in range(k):
        phase = 2 * np.pi * i / k * 3
        amp = 0.5 + 0.5 * np.sin(2 * np.pi * i / k)
        pts0, R0 = _arc(base.position_m, base.rotation, 0.616, 0.05 * amp, phase, 12)
        lm = 0.29 + 0.2 * (i / k)
        pts1, R1 = _arc(pts0[-1], R0, lm, 2.0 * amp + 0.2 * rng.random(), phase, 16)
        lt = 0.10 + 0.1 * (i / k)
        pts2, _ = _arc(pts1[-1], R1, lt, 4.0 * amp, phase + 0.5, 12)
        P = np.concatenate([pts0, pts1[1:], pts2[1:]])
        A[i] = P[:-1]
        B[i] = P[1:]
    radius = np.concatenate([np.full(12, 0.007), np.full(16, 0.004), np.full(12, 0.00375)])
    return A, B, radius


def _median_ms(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(ts))


def main(repeats: int = 11) -> dict:
    """Run the benchmark, print a table and return the figures (ms per batch, queries/s)."""
    scene = build_iss_rack(0)
    t0 = time.perf_counter()
    world = CollisionWorld(scene)
    build_ms = 1000 * (time.perf_counter() - t0)
    a, b, r = robot_chains(scene)
    world.query(a, b, r, MARGIN)  # warm-up
    P0, P1, rr, Kn, C = world._prep(a, b, r)
    seg, _ = world._broad(P0, P1, rr, Kn, C, MARGIN)
    n_pairs = len(seg)
    q_ms = _median_ms(lambda: world.query(a, b, r, MARGIN), repeats)
    md_ms = _median_ms(lambda: world.min_distance(a, b, r), max(3, repeats // 2))
    ic_ms = _median_ms(lambda: world.in_collision(a, b, r, MARGIN), repeats)
    cb = world.query(a, b, r, MARGIN)
    out = {
        "knots": K_KNOTS,
        "capsules": N_CAPS,
        "objects": len(scene.objects),
        "margin_m": MARGIN,
        "world_build_ms": build_ms,
        "query_ms_median": q_ms,
        "min_distance_ms_median": md_ms,
        "in_collision_ms_median": ic_ms,
        "narrow_phase_pairs": n_pairs,
        "contacts_below_margin": len(cb),
        "capsule_object_queries_per_s": n_pairs / (q_ms / 1000.0) if q_ms > 0 else float("inf"),
        "capsules_per_s": K_KNOTS * N_CAPS / (q_ms / 1000.0),
        "target_ms": TARGET_MS,
        "meets_target": q_ms <= TARGET_MS,
    }
    print(f"{'metric':<34} value")
    for k_, v in out.items():
        print(f"{k_:<34} {v:.3f}" if isinstance(v, float) else f"{k_:<34} {v}")
    return out


if __name__ == "__main__":
    main()
