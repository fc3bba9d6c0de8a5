"""Benchmark (issue 13 part 5): the fine check (per-knot exact minimum distance,
``CollisionWorld.min_distance``) of 800 configurations x 40 capsules against the exported
rack mesh (``builtin:iss-rack`` seed 0 written to GLB and loaded back: 136 meshes as convex
pieces) and against the primitive rack, brute force vs broad phase, in one run.

Brute force (:mod:`scenes.brute`) evaluates every capsule against every object through the
same narrow phase; the broad phase is the numpy AABB blocks (primitives) and, for the fcl
entries (meshes), numpy lower bounds (AABB, oriented box, bounding capsule) with the narrow
phase in ascending bound order (:mod:`scenes.fcl_world`).  Reports median CPU and wall seconds
over repeats and the ratio (and mesh/primitive side by side), the exported rack's scene load
and CollisionWorld build, and how many fcl objects the queries made (on first use); checks
that both give the same distances (1e-9 m) and witness objects.  Target: the mesh fine check
in at most 0.3 s on a 2-core machine.  Lengths in metres, times in seconds.

    python bench/bench_mesh.py [--knots 800] [--repeats 5] [--brute-knots 800]

``--brute-knots`` < 800 times brute force on that many knots and scales it linearly (it is
linear in the knots: every pair, no pruning); the report says so.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.bench_collision import robot_chains
from scenes import CollisionWorld, brute, build_iss_rack, export_scene, load_scene

TARGET_MESH_S = 0.3


def _times(fn, repeats: int) -> tuple[float, float]:
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return float(np.median(cpu)), float(np.median(wall))


def main(knots: int = 800, repeats: int = 5, brute_knots: int = 800, brute_repeats: int = 1) -> dict:
    """Run the benchmark, print the table, return the figures."""
    rack = build_iss_rack(0)
    with tempfile.TemporaryDirectory() as td:
        p = export_scene(rack, Path(td) / "rack0.glb")
        load_cpu, load_wall = _times(lambda: load_scene(str(p)), repeats=3)
        mesh = load_scene(str(p))
    mesh.base_pose = rack.base_pose
    world_cpu, world_wall = _times(lambda: CollisionWorld(mesh), repeats=3)
    a, b, r = robot_chains(rack, k=knots)
    out: dict = {}
    print(f"fine check: {knots} configurations x {a.shape[1]} capsules (min_distance, exact)")
    print(f"{'scene':<10} {'objects':>7} {'brute cpu s':>12} {'broad cpu s':>12} {'broad wall s':>13} {'ratio':>7}")
    for name, scene in (("mesh", mesh), ("primitive", rack)):
        w = CollisionWorld(scene)
        w.min_distance(a[:4], b[:4], r)  # warm-up
        kb = min(brute_knots, knots)
        ref: list = []
        b_cpu, _ = _times(lambda w=w, kb=kb, ref=ref: ref.append(brute.min_distance(w, a[:kb], b[:kb], r)),
                          brute_repeats)
        b_cpu *= knots / kb
        got = w.min_distance(a, b, r, return_argmin=True)
        assert np.max(np.abs(ref[0][0] - got[0][:kb])) <= 1e-9 and np.array_equal(ref[0][1], got[1][:kb])
        f_cpu, f_wall = _times(lambda w=w: w.min_distance(a, b, r), repeats)
        out[name] = {"brute_cpu_s": b_cpu, "broad_cpu_s": f_cpu, "broad_wall_s": f_wall, "ratio": b_cpu / f_cpu,
                     "objects": len(scene.objects), "brute_knots": kb}
        fresh = CollisionWorld(scene)
        if fresh._fcl is not None:  # fcl objects one broad-phase fine check makes (on first use), of all
            fresh.min_distance(a, b, r)
            out[name]["fcl_objects_built"] = fresh._fcl.built
            out[name]["fcl_entries"] = len(fresh._fcl)
        scaled = "" if kb == knots else f"  (brute on {kb} knots, scaled)"
        print(f"{name:<10} {len(scene.objects):>7} {b_cpu:>12.3f} {f_cpu:>12.3f} {f_wall:>13.3f} "
              f"{b_cpu / f_cpu:>7.0f}{scaled}")
    out["mesh_over_primitive_broad_cpu"] = out["mesh"]["broad_cpu_s"] / out["primitive"]["broad_cpu_s"]
    out["mesh_scene"] = {"load_cpu_s": load_cpu, "load_wall_s": load_wall, "world_cpu_s": world_cpu,
                         "world_wall_s": world_wall}
    print(f"mesh / primitive fine check (broad phase, cpu): {out['mesh_over_primitive_broad_cpu']:.2f}x; "
          f"mesh fcl objects made: {out['mesh'].get('fcl_objects_built')} of {out['mesh'].get('fcl_entries')}")
    print(f"exported rack: load_scene {load_cpu:.3f} s cpu ({load_wall:.3f} wall), CollisionWorld {world_cpu:.3f} s "
          f"cpu ({world_wall:.3f} wall), medians of 3")
    ok = out["mesh"]["broad_cpu_s"] <= TARGET_MESH_S
    print(f"target: mesh fine check <= {TARGET_MESH_S} s: {'met' if ok else 'NOT met'} "
          f"({out['mesh']['broad_cpu_s']:.3f} s cpu)")
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", type=int, default=800)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--brute-knots", type=int, default=800)
    ap.add_argument("--brute-repeats", type=int, default=1)
    args = ap.parse_args()
    main(args.knots, args.repeats, args.brute_knots, args.brute_repeats)
