"""``--base-pose auto``: a robot base pose for a scene that has none of its own.

World frame, metres, quaternions [x, y, z, w].  The robot is a straight capsule of length
``reach_m`` (its sections at their start lengths) and radius ``radius_m`` from the base along
the entry axis.  Candidate entry axes are a fixed Fibonacci set of directions (deterministic).

* With attachable features: for each feature and each axis across it (at least 60 degrees
  from the bar's own axis), the base is put so that the bar lies ``standoff_m`` beyond the
  retracted tip and ``offset_m`` beside the entry axis (the geometry of the built-in rack:
  bars 66-226 mm beyond the tip, 35-65 mm off the axis).  A candidate is kept when the robot
  and the ``standoff_m`` ahead of its tip are ``clearance_m`` clear of every object (the
  target bar included); the one with the most free space around the robot wins.
* Without features: toward the centre of the scene's bounding box; along each axis the robot
  is pushed in from outside the scene as deep as the robot and ``ahead_m`` ahead of its tip
  stay ``clearance_m`` clear of everything (so a loop that grows meets the scene); the
  candidate that ends nearest the centre wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .collision import CollisionWorld
from .errors import SceneInputError
from .geometry import Pose


@dataclass(frozen=True)
class Placement:
    """An automatic base pose and why: ``toward`` ("feature ID" or "the scene centre"),
    ``entry`` (unit world entry axis), ``clearance_m`` (robot capsule to the scene)."""

    pose: Pose
    toward: str
    entry: np.ndarray
    clearance_m: float


def directions(n: int = 160) -> np.ndarray:
    """``n`` unit vectors spread over the sphere (Fibonacci lattice), (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def pose_along(base: np.ndarray, entry: np.ndarray) -> Pose:
    """Base pose at ``base`` whose +z is ``entry`` (the shortest rotation from world +z)."""
    from scipy.spatial.transform import Rotation  # lazy: scipy costs ~0.3 s of every command

    e = entry / np.linalg.norm(entry)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, e)
    s, c = float(np.linalg.norm(axis)), float(z @ e)
    if s < 1e-12:
        q = np.array([0.0, 0.0, 0.0, 1.0]) if c > 0 else np.array([1.0, 0.0, 0.0, 0.0])
    else:
        q = Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_quat()
    return Pose(np.asarray(base, float), q / np.linalg.norm(q))


def _clear(world: CollisionWorld, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """(N,) clearance (m) of capsules a[i] -> b[i] of ``radius`` to the scene."""
    if not len(a):
        return np.zeros(0)
    return world.min_distance(a[:, None, :], b[:, None, :], np.array([radius]), cutoff=1.0)


def _toward_features(scene, world, dirs, reach_m, radius_m, clearance_m, standoff_m, offset_m) -> Placement | None:
    cands = []  # (feature id, base, entry)
    for f in scene.attachable_features():
        mid = 0.5 * (f.p0 + f.p1)
        for d in dirs:
            if abs(float(d @ f.axis)) > 0.5:
                continue
            n = np.cross(f.axis, d)
            n /= np.linalg.norm(n)
            for side in (1.0, -1.0):
                cands.append((f.id, mid + side * offset_m * n - (reach_m + standoff_m) * d, d))
    if not cands:
        return None
    base = np.array([c[1] for c in cands])
    entry = np.array([c[2] for c in cands])
    probe = _clear(world, base, base + (reach_m + standoff_m) * entry, radius_m)
    body = _clear(world, base, base + reach_m * entry, radius_m)
    ok = np.flatnonzero(probe >= clearance_m)
    if not len(ok):
        return None
    best = int(ok[np.argmax(body[ok] + 1e-9 * -np.arange(len(ok)))])  # most room; first on ties
    return Placement(pose_along(base[best], entry[best]), f"feature {cands[best][0]}", entry[best], float(body[best]))


def _toward_centre(scene, world, dirs, reach_m, radius_m, clearance_m, ahead_m, step_m=0.01) -> Placement | None:
    lo, hi = scene.bounds()
    c = 0.5 * (lo + hi)
    far = 0.5 * float(np.linalg.norm(hi - lo)) + ahead_m + 0.05  # the probe's tip starts outside the box
    depths = np.arange(far, -step_m / 2, -step_m)  # probe tip at c - depth * d, from outside in
    best = None
    for d in dirs:
        tips = c[None, :] - depths[:, None] * d[None, :]
        clear = _clear(world, tips - (reach_m + ahead_m) * d, tips, radius_m)
        blocked = np.flatnonzero(clear < clearance_m)
        k = (blocked[0] if len(blocked) else len(depths)) - 1
        if k < 0:
            continue
        score = depths[k]
        if best is None or score < best[0] - 1e-12:
            base = tips[k] - (reach_m + ahead_m) * d
            best = (score, base, d, float(_clear(world, base[None], (base + reach_m * d)[None], radius_m)[0]))
    if best is None:
        return None
    return Placement(pose_along(best[1], best[2]), "the scene centre", best[2], best[3])


def auto_base_pose(scene, reach_m: float, radius_m: float, *, clearance_m: float = 0.02, standoff_m: float = 0.14,
                   offset_m: float = 0.05, ahead_m: float = 0.06, n_directions: int = 160) -> Placement:
    """The automatic base pose of ``scene`` (module docstring); SceneInputError when no
    candidate entry axis leaves the robot clear of the scene."""
    if not scene.objects:
        raise SceneInputError(scene.source, "--base-pose auto", "expected a scene with objects to place the robot by")
    world = CollisionWorld(scene)
    dirs = directions(n_directions)
    found = None
    if scene.attachable_features():
        found = _toward_features(scene, world, dirs, reach_m, radius_m, clearance_m, standoff_m, offset_m)
    if found is None:
        found = _toward_centre(scene, world, dirs, reach_m, radius_m, clearance_m, ahead_m)
    if found is None:
        raise SceneInputError(scene.source, "--base-pose auto", "no entry axis leaves the robot clear of the scene; "
                              "expected an explicit --base-pose x,y,z,qx,qy,qz,qw")
    return found
