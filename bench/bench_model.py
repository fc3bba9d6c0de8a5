"""Benchmark: forward kinematics + 40-capsule chain + strain Jacobian for 1,000 configurations.

Times ``m.evaluate_fast(m.bundle(), Q)`` (compiled twin, one vectorised call), the CasADi VM
path ``m.evaluate(m.bundle(), Q)`` and a plain per-configuration numpy constant-curvature
reference computing the same quantities. Median over >= 20 repeats after warm-up.
Prints a table and writes bench/results/model.json.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tendril_model import TendrilModel, load_default_robot

N_CONFIGS = 1000
REPEATS = 25
TARGET_MS = 5.0
RESULTS = Path(__file__).resolve().parent / "results" / "model.json"


def random_configurations(m: TendrilModel, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    Q = np.empty((n, 9))
    for j in range(3):
        Q[:, 3 * j] = rng.uniform(m.q_lower[3 * j], m.q_upper[3 * j], n)
        mag = m.bend_max[j] * np.sqrt(rng.uniform(0.0, 1.0, n))
        ang = rng.uniform(-np.pi, np.pi, n)
        Q[:, 3 * j + 1] = mag * np.cos(ang)
        Q[:, 3 * j + 2] = mag * np.sin(ang)
    return Q


class NumpyReference:
    """Straightforward per-configuration numpy implementation of the same outputs."""

    def __init__(self, m: TendrilModel) -> None:
        secs = m.robot.sections
        self.M = m.M
        self.pieces = [s.capsules for s in secs]
        self.outer = [s.outer_radius_m for s in secs]

    @staticmethod
    def arc(s: float, bx: float, by: float) -> tuple[np.ndarray, np.ndarray]:
        g2 = bx * bx + by * by
        if g2 < 1e-4:
            f1 = 1 - g2 / 6 + g2 * g2 / 120
            f2 = 0.5 - g2 / 24 + g2 * g2 / 720
        else:
            g = np.sqrt(g2)
            f1 = np.sin(g) / g
            f2 = (1 - np.cos(g)) / g2
        W = np.array([[0.0, 0.0, bx], [0.0, 0.0, by], [-bx, -by, 0.0]])
        return np.eye(3) + f1 * W + f2 * (W @ W), np.array([s * f2 * bx, s * f2 * by, s * f1])

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, ...]:
        R0, p0 = np.eye(3), np.zeros(3)
        A, B, r, chord = [], [], [], []
        for j in range(3):
            s, bx, by = q[3 * j:3 * j + 3]
            n = self.pieces[j]
            g = np.hypot(bx, by)
            h = s / g * (1 - np.cos(g / (2 * n))) if g > 1e-9 else 0.0
            prev = p0
            for i in range(1, n + 1):
                f = i / n
                _, pf = self.arc(f * s, f * bx, f * by)
                pt = p0 + R0 @ pf
                A.append(prev)
                B.append(pt)
                r.append(self.outer[j] + h)
                chord.append(h)
                prev = pt
            Rj, pj = self.arc(s, bx, by)
            p0 = p0 + R0 @ pj
            R0 = R0 @ Rj
        L = self.M @ q
        J = self.M / L[:, None]
        return p0, R0, np.array(A).T, np.array(B).T, np.array(r), np.array(chord), J


def median_ms(fn: Callable[[], Any], repeats: int, warmup: int = 3) -> tuple[float, list[float]]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), times


def main() -> dict[str, Any]:
    m = TendrilModel(load_default_robot())
    Q = random_configurations(m, N_CONFIGS)
    bundle = m.bundle()
    n_caps = len(m.layout.section)

    # correctness cross-check of the three paths before timing
    fast = m.evaluate_fast(bundle, Q)
    vm = m.evaluate(bundle, Q)
    ref = NumpyReference(m)
    ref_out = [ref(q) for q in Q[:50]]
    max_vm_diff = max(float(np.max(np.abs(a - b))) for a, b in zip(fast, vm, strict=True))
    max_ref_diff = 0.0
    for k, outs in enumerate(ref_out):
        for a, b in zip(fast, outs, strict=True):
            max_ref_diff = max(max_ref_diff, float(np.max(np.abs(a[k] - np.asarray(b).reshape(a[k].shape)))))

    compiled_twin = m.numeric(bundle)
    timings = {
        "evaluate_fast (compiled, vectorised)": median_ms(lambda: m.evaluate_fast(bundle, Q), REPEATS),
        "evaluate with pre-resolved compiled twin": median_ms(lambda: m.evaluate(compiled_twin, Q), REPEATS),
        "evaluate (CasADi VM, vectorised)": median_ms(lambda: m.evaluate(bundle, Q), REPEATS),
        "numpy per-configuration loop": median_ms(lambda: [ref(q) for q in Q], max(REPEATS // 5, 5),
                                                  warmup=1),
    }
    fast_ms = timings["evaluate_fast (compiled, vectorised)"][0]
    numpy_ms = timings["numpy per-configuration loop"][0]
    result: dict[str, Any] = {
        "benchmark": "tendril_model bundle: tip pose + capsule chain + strain Jacobian",
        "configurations": N_CONFIGS,
        "capsules": n_caps,
        "repeats": REPEATS,
        "median_ms": {k: v[0] for k, v in timings.items()},
        "min_ms": {k: min(v[1]) for k, v in timings.items()},
        "speedup_fast_over_vm": timings["evaluate (CasADi VM, vectorised)"][0] / fast_ms,
        "speedup_fast_over_numpy": numpy_ms / fast_ms,
        "target_ms": TARGET_MS,
        "meets_target": fast_ms <= TARGET_MS,
        "max_abs_diff_fast_vs_vm": max_vm_diff,
        "max_abs_diff_fast_vs_numpy": max_ref_diff,
        "compiled": compiled_twin is not bundle,
        "machine": {"python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
                    "cpus": os.cpu_count(), "platform": platform.platform()},
    }
    print(f"tendril_model bundle, {N_CONFIGS} configurations, {n_caps} capsules, median of {REPEATS}")
    print(f"{'path':<44}{'median ms':>12}{'min ms':>10}{'vs fast':>10}")
    for k, (med, times) in timings.items():
        print(f"{k:<44}{med:>12.3f}{min(times):>10.3f}{med / fast_ms:>9.1f}x")
    print(f"target <= {TARGET_MS} ms: {'met' if result['meets_target'] else 'NOT met'}; "
          f"max |fast - VM| = {max_vm_diff:.1e}, max |fast - numpy| = {max_ref_diff:.1e}")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
