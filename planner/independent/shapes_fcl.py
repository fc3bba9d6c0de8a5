"""The scene's objects as python-fcl objects, world frame, m.

Each object gets a *solid* fcl object for penetration (fcl.Box, fcl.Cylinder, fcl.Sphere,
fcl.Capsule, fcl.Cone; a solid mesh's convex pieces as fcl.Convex) and, where fcl's GJK is
inaccurate for separated pairs, a triangle *surface* (fcl.BVHModel) for the separated
distance. Measured with python-fcl 0.7 against 1-D minimisation of exact point distances
(capsules of r 4 mm): GJK over-estimates, always on the unsafe side, capsule vs fcl.Box by up
to 0.09 mm and a sphere vs fcl.Cylinder by up to 0.7 mm; with the surfaces (the box's 12
triangles, the circumscribed 64-gon of a cylinder) the error is below 0.003 mm over and
0.01 mm under (tests/test_independent_model.py checks 0.05 mm). Capsule vs fcl.Capsule errs
by at most 0.008 mm and vs fcl.Sphere 0.03 mm, so those keep the primitive alone.
A circumscribed polygon lies outside the round surface, by at most r (1 / cos(pi / n) - 1)
(0.012 mm at r = 10 mm): the surface distance errs on the safe side.
A mesh that is not solid is a surface only: its penetration depth is unknown (collision
design note §2), so a distance <= 0 counts as a collision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np
from scipy.spatial import ConvexHull

from scenes.model import Scene, SceneObject

ROUND_SIDES = 64


@dataclass
class Entry:
    """One collision entry: an object (or one convex piece of a solid mesh)."""

    object_id: str
    kind: str
    attachable: bool
    lower: np.ndarray                      # (3,) world AABB, m
    upper: np.ndarray
    solid: fcl.CollisionObject | None      # signed distance (penetration)
    surface: fcl.CollisionObject | None    # separated distance


def _bvh(V: np.ndarray, F: np.ndarray) -> fcl.CollisionObject:
    m = fcl.BVHModel()
    m.beginModel(len(V), len(F))
    m.addSubModel(np.asarray(V, float), np.asarray(F, np.int64))
    m.endModel()
    return fcl.CollisionObject(m, fcl.Transform())


def _hull_bvh(V: np.ndarray) -> fcl.CollisionObject:
    """The triangles of the convex hull of points V (world frame)."""
    return _bvh(V, ConvexHull(V).simplices)


def _local_to_world(o: SceneObject, V: np.ndarray) -> np.ndarray:
    return V @ o.pose.rotation.T + o.pose.position_m


def _round_prism(radius: float, length: float, apex: bool) -> np.ndarray:
    """Vertices of the circumscribed ROUND_SIDES-gon prism (or pyramid), local frame, axis z."""
    rc = radius / np.cos(np.pi / ROUND_SIDES)
    th = 2 * np.pi * np.arange(ROUND_SIDES) / ROUND_SIDES
    ring = np.column_stack([rc * np.cos(th), rc * np.sin(th), np.full(ROUND_SIDES, -0.5 * length)])
    top = np.array([[0.0, 0.0, 0.5 * length]]) if apex else ring + [0.0, 0.0, length]
    return np.vstack([ring, top])


def _primitive(o: SceneObject) -> tuple[fcl.CollisionGeometry, np.ndarray | None]:
    """The fcl solid of a primitive and, for a box/cylinder/cone, its surface's local vertices."""
    if o.shape == "box":
        h = 0.5 * np.asarray(o.size, float)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
        return fcl.Box(*(2 * h)), corners
    if o.shape == "cylinder":
        return fcl.Cylinder(float(o.radius), float(o.length)), _round_prism(float(o.radius), float(o.length), False)
    if o.shape == "cone":
        return fcl.Cone(float(o.radius), float(o.length)), _round_prism(float(o.radius), float(o.length), True)
    if o.shape == "capsule":
        return fcl.Capsule(float(o.radius), float(o.length)), None
    if o.shape == "sphere":
        return fcl.Sphere(float(o.radius)), None
    raise ValueError(f"object {o.id}: unknown shape {o.shape!r}")


def _mesh_entries(o: SceneObject) -> list[Entry]:
    out = []
    if o.solid and o.convex_pieces:
        for piece in o.convex_pieces:
            V = np.asarray(piece.vertices, float)
            hull = ConvexHull(V)
            faces = hull.simplices
            convex = fcl.Convex(V, len(faces), np.column_stack([np.full(len(faces), 3), faces]).ravel())
            out.append(Entry(o.id, o.kind, o.attachable, V.min(0), V.max(0),
                             fcl.CollisionObject(convex, fcl.Transform()), _bvh(V, faces)))
        return out
    V, F = np.asarray(o.mesh.vertices, float), np.asarray(o.mesh.faces, np.int64)
    return [Entry(o.id, o.kind, o.attachable, V.min(0), V.max(0), None, _bvh(V, F))]


def scene_entries(scene: Scene) -> list[Entry]:
    """Every object of ``scene`` as collision entries (a solid mesh: one per convex piece)."""
    out: list[Entry] = []
    for o in scene.objects:
        if o.shape == "mesh":
            out += _mesh_entries(o)
            continue
        geom, local = _primitive(o)
        tf = fcl.Transform(o.pose.rotation, o.pose.position_m)
        surface = _hull_bvh(_local_to_world(o, local)) if local is not None else None
        b = o.bounds()
        out.append(Entry(o.id, o.kind, o.attachable, b[0], b[1], fcl.CollisionObject(geom, tf), surface))
    return out


_SIGNED = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)


def robot_capsule(a: np.ndarray, b: np.ndarray, r: float) -> fcl.CollisionObject:
    """An fcl capsule with axis a -> b (world, m) and radius r; a sphere when a = b."""
    ax, ay, az = (float(v) for v in a)
    dx, dy, dz = float(b[0]) - ax, float(b[1]) - ay, float(b[2]) - az
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(np.array([ax, ay, az])))
    # the rotation taking +z to the axis, as the quaternion of the half-way vector (w, x, y, z)
    zx, zy, zz = dx / n, dy / n, dz / n
    if zz > -1.0 + 1e-12:
        w, qx, qy, qz = 1.0 + zz, -zy, zx, 0.0
    else:
        w, qx, qy, qz = 0.0, 1.0, 0.0, 0.0
    q = math.sqrt(w * w + qx * qx + qy * qy + qz * qz)
    centre = np.array([ax + 0.5 * dx, ay + 0.5 * dy, az + 0.5 * dz])
    tf = fcl.Transform(np.array([w / q, qx / q, qy / q, qz / q]), centre)
    return fcl.CollisionObject(fcl.Capsule(r, n), tf)


def signed_distance(capsule: fcl.CollisionObject, e: Entry) -> float:
    """Signed clearance (m) of a robot capsule to an entry: the solid's when it penetrates,
    else the smaller of the solid's and the surface's separated distance."""
    d = np.inf
    if e.solid is not None:
        d = fcl.distance(capsule, e.solid, _SIGNED, fcl.DistanceResult())
        if d <= 0.0:
            return float(d)
    if e.surface is not None:
        ds = fcl.distance(capsule, e.surface, _SIGNED, fcl.DistanceResult())
        # with a solid that is clear, a surface touch is the circumscribed polygon's excess
        d = min(d, max(ds, 0.0)) if e.solid is not None else min(ds, 0.0) if ds <= 0.0 else ds
    return float(d)
