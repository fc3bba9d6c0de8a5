"""Broad phase (numpy AABB for primitives, numpy bounding-volume bounds for meshes) against brute force:
every capsule against every object through the same narrow phase (scenes.brute).  Metres."""

import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bench.bench_collision import robot_chains
from scenes import CollisionWorld, Pose, Scene, SceneObject, brute, build_iss_rack, export_scene, load_scene

MBM = Path(__file__).resolve().parents[2] / "shared" / "external" / "motion_bench_maker"
if not MBM.is_dir():
    MBM = Path("/work/shared/external/motion_bench_maker")


def _check(world, a, b, r, margin=0.05):
    md, oi, ci = world.min_distance(a, b, r, return_argmin=True)
    bm, bo, bc = brute.min_distance(world, a, b, r)
    np.testing.assert_allclose(md, bm, atol=1e-9, rtol=0)
    fin = np.isfinite(bm)
    assert np.array_equal(oi[fin], bo[fin]) and np.array_equal(ci[fin], bc[fin])
    q = world.query(a, b, r, margin)
    ref = brute.query_pairs(world, a, b, r, margin)
    got = np.column_stack([q.knot, q.capsule, q.object_index])
    assert np.array_equal(got, ref[:, :3].astype(int))
    np.testing.assert_allclose(q.distance, ref[:, 3], atol=1e-9, rtol=0)
    np.testing.assert_array_equal(world.in_collision(a, b, r, margin), np.isin(np.arange(len(md)), ref[:, 0]))
    return md


@pytest.fixture(scope="module")
def rack_glb(tmp_path_factory):
    p = tmp_path_factory.mktemp("rack") / "rack0.glb"
    export_scene(build_iss_rack(0), p)
    return p


def test_exported_rack_mesh_equals_brute_force(rack_glb):
    s = build_iss_rack(0)
    m = load_scene(str(rack_glb))
    assert all(o.shape == "mesh" for o in m.objects)
    a, b, r = robot_chains(s, k=200)
    idx = np.arange(0, 200, 17)  # 12 knots spread over the sweep
    md = _check(CollisionWorld(m), a[idx], b[idx], r)
    assert (md < 0.05).any() and (md > 0).any()


def test_exported_rack_makes_fcl_objects_only_near_the_robot(rack_glb):
    """An entry's fcl object is made the first time a pair with it reaches the narrow phase."""
    s = build_iss_rack(0)
    w = CollisionWorld(load_scene(str(rack_glb)))
    assert w._fcl.built == 0
    a, b, r = robot_chains(s, k=200)
    w.min_distance(a, b, r)
    w.query(a, b, r, 0.05)
    assert 0 < w._fcl.built < len(w._fcl) // 2


def test_primitive_rack_equals_brute_force():
    s = build_iss_rack(1)
    a, b, r = robot_chains(s, k=60)
    _check(CollisionWorld(s), a, b, r)


def test_mixed_scene_mesh_and_primitives_equal_brute_force(rack_glb):
    s = build_iss_rack(0)
    m = load_scene(str(rack_glb))
    mixed = Scene(objects=[o for o in s.objects if o.shape == "box"]
                  + [o for o in m.objects if o.kind in ("bar", "pipe", "handrail", "cable", "hose")],
                  base_pose=s.base_pose)
    assert {o.shape for o in mixed.objects} == {"box", "mesh"}
    a, b, r = robot_chains(s, k=200)
    _check(CollisionWorld(mixed), a[::25], b[::25], r)


@pytest.mark.parametrize("name", ["bookshelf/scene_tall.yaml", "box/scene_box.yaml", "cage/scene_cage.yaml",
                                  "table_bars/table_bars.urdf"])
def test_motion_bench_maker_scenes_equal_brute_force(name):
    s = load_scene(str(MBM / name))
    lo, hi = s.bounds()
    rng = np.random.default_rng(3)
    K, C = 10, 12
    # random capsule chains through the scene's box (some touching, some free)
    start = lo + rng.random((K, 3)) * (hi - lo)
    steps = rng.normal(size=(K, C, 3))
    steps *= (0.06 / np.linalg.norm(steps, axis=2))[..., None]
    pts = start[:, None, :] + np.concatenate([np.zeros((K, 1, 3)), np.cumsum(steps, axis=1)], axis=1)
    r = np.full(C, 0.01)
    _check(CollisionWorld(s), pts[:, :-1], pts[:, 1:], r, margin=0.1)


def _random_nonconvex(rng, k):
    """A watertight non-convex mesh: union of 3 random boxes (manifold), randomly posed."""
    parts = []
    for _ in range(3):
        T = trimesh.transformations.random_rotation_matrix(rng.random(3))
        T[:3, 3] = rng.normal(scale=0.05, size=3)
        parts.append(trimesh.creation.box(extents=rng.uniform(0.03, 0.15, 3), transform=T))
    m = trimesh.boolean.union(parts, engine="manifold")
    m.apply_translation(rng.uniform(-0.3, 0.3, 3))
    return m


@pytest.mark.parametrize("solid", [True, False])
def test_random_nonconvex_meshes_equal_brute_force(solid):
    from scenes.meshes import convex_pieces

    rng = np.random.default_rng(7 + solid)
    objs = []
    for k in range(6):
        m = _random_nonconvex(rng, k)
        objs.append(SceneObject(id=f"m{k}", kind="mesh", shape="mesh", mesh=m,
                                convex_pieces=convex_pieces(m) if solid else [], solid=solid))
    objs.append(SceneObject(id="ball", kind="object", shape="sphere", pose=Pose(np.array([0.0, 0.0, 0.4])),
                            radius=0.05))
    w = CollisionWorld(Scene(objects=objs))
    K, C = 25, 8
    start = rng.uniform(-0.35, 0.35, (K, 3))
    steps = rng.normal(size=(K, C, 3))
    steps *= (0.04 / np.linalg.norm(steps, axis=2))[..., None]
    pts = start[:, None, :] + np.concatenate([np.zeros((K, 1, 3)), np.cumsum(steps, axis=1)], axis=1)
    md = _check(w, pts[:, :-1], pts[:, 1:], np.full(C, 0.004), margin=0.08)
    assert (md < 0.08).sum() >= 3


def test_cutoff_and_far_robot_are_exact():
    s = build_iss_rack(0)
    w = CollisionWorld(s)
    a, b, r = robot_chains(s, k=6)
    far = np.array([3.0, 4.0, 5.0])
    md, oi, ci = w.min_distance(a + far, b + far, r, return_argmin=True)
    bm, bo, bc = brute.min_distance(w, a + far, b + far, r)
    np.testing.assert_allclose(md, bm, atol=1e-9, rtol=0)
    assert np.array_equal(oi, bo)
    # cutoff: values at or above it may be reported as the cutoff
    mc = w.min_distance(a + far, b + far, r, cutoff=1.0)
    np.testing.assert_allclose(mc, np.minimum(bm, 1.0))


def test_far_base_pose_memory_is_bounded():
    """Issue 13 part 4: 2000 knots x 40 capsules 5 m and 50 m away from the rack (the case
    that took 5 GB: every capsule-object pair went to the box kernel at once) stay below
    300 MB peak, and the far answer is exact (brute force on a few knots above).

    Measured in a fresh process.  ``ru_maxrss`` of an exec'd child starts at the RSS of the
    process it was forked from (Linux carries the old mm's high-water mark over execve), so
    the child reports ``ru_maxrss`` growth across the queries, plus its own VmHWM."""
    code = textwrap.dedent("""
        import resource, numpy as np
        from bench.bench_collision import robot_chains
        from scenes import CollisionWorld, build_iss_rack
        s = build_iss_rack(0)
        w = CollisionWorld(s)
        a, b, r = robot_chains(s, k=2000)
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        for shift in ([5.0, 5.0, 5.0], [50.0, 50.0, 50.0]):
            md = w.min_distance(a + shift, b + shift, r)
            assert np.all(md > 4.0)
        grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
        hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0].split()[1]
        print(grew, hwm)
    """)
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
    grew_kb, hwm_kb = (int(v) for v in out.stdout.split())
    assert hwm_kb / 1024 < 300, hwm_kb
    assert grew_kb / 1024 < 200, grew_kb
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss > 0
