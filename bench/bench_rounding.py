"""The rounding floor and the count-aware rule (docs/statics.md §8), on plan folders.

    python bench/bench_rounding.py FOLDER... [--scan] [--timing]

Per plan folder (``tendril plan ... --out FOLDER``; a robot with ``[statics] model =
"statics"`` is recognised from plan.json), per knot, the backbone deviation (m, the largest
distance of a backbone sample from the planned one) of:

* ``nearest``: every motor rounded to its nearest count;
* ``rule``: the count-aware rule (planner/core/rounding.py);
* ``floor 2``: the best over all 2^9 floor/ceil count vectors, every one solved exactly
  (independent of the rule's linear scoring);
* ``floor 3``: the best over all 3^9 vectors within one count of nearest rounding, scored by
  per-motor central secants (the linearisation error is below 1 um here), the best 4 of each
  knot solved exactly.

``--scan``: the floor-2 maximum with counts_per_mm multiplied by 1..8 (the same planned
lengths), to find the encoder resolution a 0.1 mm round trip needs. ``--timing``: the rule
on the plans' lengths stacked to about 200 and 800 knots (median of 5, wall and CPU s).
SI inside; the table prints mm.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from itertools import product
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.core.plan_types import Context, PlanRequest  # noqa: E402
from planner.core.rounding import round_to_counts  # noqa: E402
from planner.core.shape_map import lengths_for_shapes, shapes_for_lengths  # noqa: E402
from scenes.loaders import load_scene  # noqa: E402
from tendril_model import parse_robot, round_counts  # noqa: E402

STATICS_ROBOT = ROOT / "tests" / "data" / "statics_robot.toml"
DEFAULT_ROBOT = ROOT / "tendril_model" / "data" / "default_robot.toml"


def context(plan: dict, counts_factor: float = 1.0) -> Context:
    statics = plan["robot"].get("statics", {}).get("model") == "statics"
    doc = tomllib.loads((STATICS_ROBOT if statics else DEFAULT_ROBOT).read_text())
    doc["motors"]["counts_per_mm"] = [c * counts_factor for c in doc["motors"]["counts_per_mm"]]
    robot = parse_robot(doc, source="<bench robot>")
    return Context(PlanRequest(scene=load_scene(plan["scene"]["source"]), robot=robot, task="attach",
                               method="optimal"))


def planned(folder: Path) -> tuple[dict, np.ndarray]:
    plan = json.loads((folder / "plan.json").read_text())
    sq = np.array(plan["section_q"])
    sq[:, :, 0] *= 1e-3
    return plan, sq.reshape(len(sq), 9)


def deviation(ctx: Context, counts: np.ndarray, ref: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    Q = shapes_for_lengths(ctx, ctx.act.lengths_from_counts(counts), x0).Q
    return np.linalg.norm(ctx.rw.backbone(Q) - ref, axis=-1).max(axis=1)


def floor2(ctx: Context, L: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Exact best over the 512 floor/ceil vectors of every knot (K,)."""
    x = ctx.act.counts_exact(L)
    f = np.floor(x).astype(np.int64)
    up = (x != f)
    best = np.full(len(L), np.inf)
    x0 = None
    if ctx.statics is not None:
        x0 = shapes_for_lengths(ctx, ctx.act.lengths_from_counts(round_counts(x))).x
    for bits in product((0, 1), repeat=9):
        b = np.array(bits)
        c = f + b[None, :] * up
        best = np.minimum(best, deviation(ctx, c, ref, x0))
    return best


def floor3(ctx: Context, L: np.ndarray, ref: np.ndarray, chunk: int = 4) -> np.ndarray:
    """Best over the 3^9 vectors within one count of nearest rounding (K,): central secants,
    then the best 4 per knot solved exactly."""
    act, K = ctx.act, len(L)
    near = round_counts(act.counts_exact(L))
    base = shapes_for_lengths(ctx, act.lengths_from_counts(near))
    P0 = ctx.rw.backbone(base.Q)[:, 1:].reshape(K, -1)
    cols = []
    for m in range(9):
        e = np.zeros(9, dtype=np.int64)
        e[m] = 1
        Pp = ctx.rw.backbone(shapes_for_lengths(ctx, act.lengths_from_counts(near + e), base.x).Q)[:, 1:]
        Pm = ctx.rw.backbone(shapes_for_lengths(ctx, act.lengths_from_counts(near - e), base.x).Q)[:, 1:]
        cols.append((Pp - Pm).reshape(K, -1) / 2)
    D = np.stack(cols, axis=2)                                     # (K, 45, 9)
    d0 = P0 - ref[:, 1:].reshape(K, -1)
    C = np.array(list(product((-1, 0, 1), repeat=9)), dtype=float).T   # (9, 19683)
    top = np.empty((K, 4), dtype=np.int64)
    for a in range(0, K, chunk):
        b = min(K, a + chunk)
        d = d0[a:b, :, None] + D[a:b] @ C
        score = (d.reshape(b - a, -1, 3, C.shape[1]) ** 2).sum(axis=2).max(axis=1)
        top[a:b] = np.argsort(score, axis=1, kind="stable")[:, :4]
    best = np.full(K, np.inf)
    for r in range(4):
        c = near + C.T[top[:, r]].astype(np.int64)
        best = np.minimum(best, deviation(ctx, c, ref, base.x))
    return best


def row(name: str, v: np.ndarray) -> str:
    return f"{name} {v.max() * 1e3:.3f} / {np.median(v) * 1e3:.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--scan", action="store_true")
    ap.add_argument("--timing", action="store_true")
    ap.add_argument("--no-floor3", action="store_true")
    ap.add_argument("--timing-only", action="store_true", help="skip the per-plan table")
    a = ap.parse_args(argv)
    print("backbone deviation through the counts, mm: max / median over the knots")
    stacks: dict[bool, list] = {False: [], True: []}
    for folder in a.folders:
        plan, Q = planned(folder)
        ctx = context(plan)
        L = lengths_for_shapes(ctx, Q)[0]
        ref = ctx.rw.backbone(Q)
        stacks[ctx.statics is not None].append((ctx, L, Q))
        if a.timing_only:
            continue
        r = round_to_counts(ctx, L, Q, np.array(plan["t_s"]))
        parts = [row("nearest", r.nearest_error_m), row("rule", r.error_m), row("floor 2", floor2(ctx, L, ref))]
        if not a.no_floor3:
            parts.append(row("floor 3", floor3(ctx, L, ref)))
        print(f"{folder.name} ({'statics' if ctx.statics else 'kinematic'}, {len(L)} knots): " + "; ".join(parts))
        if a.scan:
            out = []
            for f in (1, 2, 3, 4, 5, 6, 8):
                c = context(plan, f)
                fl = floor2(c, L, ref)
                out.append(f"{38.2 * f:g}/mm {fl.max() * 1e3:.3f}")
            print("   floor 2 max by counts/mm: " + ", ".join(out))
    if a.timing or a.timing_only:
        for statics, items in stacks.items():
            if not items:
                continue
            for n in (200, 800):
                reps = int(np.ceil(n / len(items[0][1])))
                ctx = items[0][0]
                L = np.vstack([items[i % len(items)][1] for i in range(reps)])[:n]
                Q = np.vstack([items[i % len(items)][2] for i in range(reps)])[:n]
                t = np.arange(n) * 0.3
                round_to_counts(ctx, L, Q, t)
                wall, cpu = [], []
                for _ in range(5):
                    w, c = time.perf_counter(), time.process_time()
                    r1 = round_to_counts(ctx, L, Q, t)
                    wall.append(time.perf_counter() - w)
                    cpu.append(time.process_time() - c)
                same = np.array_equal(r1.counts, round_to_counts(ctx, L, Q, t).counts)
                print(f"timing {'statics' if statics else 'kinematic'} {n} knots: wall {np.median(wall):.3f} s, "
                      f"cpu {np.median(cpu):.3f} s; repeat identical: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
