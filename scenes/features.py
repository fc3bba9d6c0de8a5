"""Attachable features (bars, pipes, handrails): cylinder fits on meshes, marking objects
attachable by id, and the reasons when nothing can be attached.  World frame, metres.

Geometry detection (for meshes without our glTF ``extras``):

1. the mesh is split into *smooth regions*: faces joined across edges whose dihedral angle is
   below ``SMOOTH_ANGLE_RAD`` (a tessellated cylinder's side is one region, a box is six), so a
   bar welded into a larger mesh (a handrail fused with its standoffs) keeps its own region;
2. per region, the axis is the direction most perpendicular to the area-weighted face normals
   (smallest eigenvector of sum a_i n_i n_i^T); the *side* faces are those whose normals are
   within ``SIDE_TOL`` of perpendicular to it, and they must face all round the axis
   (largest gap between their normal directions <= ``MAX_GAP_RAD``): a flat panel or a box
   face has one normal direction and never qualifies;
3. the side vertices are fitted with a circle in the plane across the axis (algebraic fit),
   refined by least squares on the full cylinder (axis direction, axis point, radius); the
   fit residual is the RMS of (distance to the axis - radius);
4. a fit is a bar when the residual is below ``MAX_RESIDUAL_REL`` of the radius, the
   diameter lies in :data:`FEATURE_DIAMETER_RANGE_M` and the side is at least
   ``FEATURE_MIN_ASPECT`` diameters long.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # trimesh and scipy are imported where a mesh is fitted (they cost ~1 s)
    import trimesh

from .errors import SceneInputError

#: Diameter range (m) of the cylinders that count as hookable bars (the issue's 8-30 mm).
FEATURE_DIAMETER_RANGE_M = (0.008, 0.030)
#: Minimum length / diameter ratio for a cylinder to count as a bar.
FEATURE_MIN_ASPECT = 5.0
SMOOTH_ANGLE_RAD = np.radians(30.0)
SIDE_TOL = 0.03  # |n . axis| below this (about 1.7 degrees) is a side face
MAX_GAP_RAD = np.radians(100.0)
MAX_RESIDUAL_REL = 0.02
MIN_REGION_FACES = 12


@dataclass
class CylinderFit:
    """A cylinder fitted to a mesh region: ``diameter_m``, unit ``axis`` (largest component
    positive), centre-line ends ``p0``/``p1`` (extent of the side faces), RMS ``residual_m``."""

    diameter_m: float
    axis: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    residual_m: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.p1 - self.p0))

    def is_bar(self, diameter_range: tuple[float, float] = FEATURE_DIAMETER_RANGE_M,
               min_aspect: float = FEATURE_MIN_ASPECT) -> bool:
        """Hookable: diameter in range and long enough."""
        return (diameter_range[0] <= self.diameter_m <= diameter_range[1]
                and self.length_m >= min_aspect * self.diameter_m)


def smooth_regions(mesh: trimesh.Trimesh, max_angle: float = SMOOTH_ANGLE_RAD) -> list[np.ndarray]:
    """Face-index arrays of the regions joined across edges bent by less than ``max_angle``."""
    nf = len(mesh.faces)
    adj = mesh.face_adjacency
    keep = adj[mesh.face_adjacency_angles < max_angle] if len(adj) else np.zeros((0, 2), int)
    from scipy.sparse import coo_matrix  # lazy: see the imports
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(len(keep)), (keep[:, 0], keep[:, 1])), shape=(nf, nf))
    _, labels = connected_components(g, directed=False)
    order = np.argsort(labels, kind="stable")
    cuts = np.nonzero(np.diff(labels[order]))[0] + 1
    return [grp for grp in np.split(order, cuts) if len(grp)]


def _axis_from_normals(n: np.ndarray, w: np.ndarray) -> np.ndarray:
    M = (n * w[:, None]).T @ n
    _, vecs = np.linalg.eigh(M)
    return vecs[:, 0]


def _basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(a, t)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def _radial(params: np.ndarray, pts: np.ndarray, a0: np.ndarray, u0: np.ndarray, v0: np.ndarray, c0: np.ndarray):
    """Residuals dist(pts, axis) - r for axis tilted by (t1, t2), through c0 + x u0 + y v0."""
    t1, t2, x, y, r = params
    a = a0 + t1 * u0 + t2 * v0
    a = a / np.linalg.norm(a)
    c = c0 + x * u0 + y * v0
    d = pts - c
    perp = d - np.outer(d @ a, a)
    return np.linalg.norm(perp, axis=1) - r


def fit_cylinder_region(mesh: trimesh.Trimesh, faces: np.ndarray) -> CylinderFit | None:
    """Cylinder fit of one smooth region (see the module docstring), or None when the region
    is not a round tube (too few side faces, not facing all round, or no circle fit)."""
    if len(faces) < MIN_REGION_FACES:
        return None
    n = mesh.face_normals[faces]
    w = mesh.area_faces[faces]
    if not np.all(np.isfinite(n)) or w.sum() <= 0:
        return None
    a = _axis_from_normals(n, w)
    for _ in range(2):  # refine the axis on the side faces only (caps and fillets dropped)
        side = np.abs(n @ a) < 0.15
        if side.sum() < 8:
            return None
        a = _axis_from_normals(n[side], w[side])
    side = np.abs(n @ a) < SIDE_TOL
    if side.sum() < 8:
        return None
    u, v = _basis(a)
    ang = np.sort(np.arctan2(n[side] @ v, n[side] @ u))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    if gaps.max() > MAX_GAP_RAD:
        return None
    pts = mesh.vertices[np.unique(mesh.faces[faces[side]])]
    c0 = pts.mean(axis=0)
    x, y = (pts - c0) @ u, (pts - c0) @ v
    A = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    sol, *_ = np.linalg.lstsq(A, x * x + y * y, rcond=None)
    r0 = float(np.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0)))
    if not np.isfinite(r0) or r0 <= 0:
        return None
    p_init = np.array([0.0, 0.0, sol[0], sol[1], r0])
    from scipy.optimize import least_squares  # lazy: see the imports

    res = least_squares(_radial, p_init, args=(pts, a, u, v, c0), x_scale=[1, 1, r0, r0, r0], method="lm")
    t1, t2, cx, cy, r = res.x
    a = a + t1 * u + t2 * v
    a /= np.linalg.norm(a)
    c = c0 + cx * u + cy * v
    r = abs(float(r))
    resid = float(np.sqrt(np.mean(res.fun**2)))
    if resid > MAX_RESIDUAL_REL * r:
        return None
    k = int(np.argmax(np.abs(a)))
    if a[k] < 0:
        a = -a
    s = (pts - c) @ a
    return CylinderFit(2 * r, a, c + s.min() * a, c + s.max() * a, resid)


def fit_cylinders(mesh: trimesh.Trimesh) -> list[CylinderFit]:
    """Cylinder fits of every round smooth region of ``mesh`` (world frame), longest first."""
    fits = [f for f in (fit_cylinder_region(mesh, g) for g in smooth_regions(mesh)) if f is not None]
    return sorted(fits, key=lambda f: -f.length_m)


def detect_bar(mesh: trimesh.Trimesh, diameter_range: tuple[float, float] = FEATURE_DIAMETER_RANGE_M,
               min_aspect: float = FEATURE_MIN_ASPECT) -> CylinderFit | None:
    """The longest hookable cylinder fit of ``mesh`` (see :meth:`CylinderFit.is_bar`), or None."""
    for f in fit_cylinders(mesh):
        if f.is_bar(diameter_range, min_aspect):
            return f
    return None


def chained(fits: list[CylinderFit], tol_m: float = 0.5e-3) -> np.ndarray:
    """(N,) bool: fits that continue into another fit of the same diameter (within
    ``tol_m``) end to end, i.e. links of a cable or hose polyline rather than a bar."""
    out = np.zeros(len(fits), bool)
    for i, f in enumerate(fits):
        for j, g in enumerate(fits):
            if i == j or abs(f.diameter_m - g.diameter_m) > tol_m:
                continue
            reach = 0.5 * f.diameter_m + tol_m
            if min(np.linalg.norm(p - q) for p in (f.p0, f.p1) for q in (g.p0, g.p1)) <= reach:
                out[i] = True
                break
    return out


# ----------------------------------------------------------------------------- marking and reasons
def _range_text(rng: tuple[float, float] = FEATURE_DIAMETER_RANGE_M) -> str:
    return f"{rng[0] * 1e3:g}-{rng[1] * 1e3:g} mm"


def object_diameter(o) -> tuple[float | None, CylinderFit | None, str]:
    """(diameter_m, mesh fit or None, shape text) of an object's round section, diameter None
    when it has none (box, sphere, a mesh without a cylinder fit)."""
    if o.shape in ("cylinder", "capsule"):
        return 2.0 * float(o.radius), None, o.shape
    if o.shape == "mesh" and o.mesh is not None:
        from .tessellate import as_trimesh

        fits = fit_cylinders(as_trimesh(o.mesh))
        if fits:
            return fits[0].diameter_m, fits[0], "round mesh"
        return None, None, "mesh without a round section"
    return None, None, o.shape


def mark_attachable(scene, ids: Iterable[str], source: str = "--attachable", field: str = "attachable") -> None:
    """Mark the objects ``ids`` attachable (feature = the cylinder/capsule axis, or the
    mesh's cylinder fit).  SceneInputError when an id is unknown, has no round section, or
    its diameter is outside the hookable range (the message gives both)."""
    by_id = {o.id: o for o in scene.objects}
    for oid in ids:
        oid = str(oid).strip()
        o = by_id.get(oid)
        if o is None:
            some = ", ".join(list(by_id)[:8]) + (", ..." if len(by_id) > 8 else "")
            raise SceneInputError(source, field, f"expected an object id of the scene; no object {oid!r} ({some})")
        dia, fit, what = object_diameter(o)
        if dia is None:
            raise SceneInputError(source, field, f"object {oid!r} is a {what}; expected a bar (cylinder, capsule "
                                                 f"or round mesh) of {_range_text()} diameter")
        lo, hi = FEATURE_DIAMETER_RANGE_M
        if not lo <= dia <= hi:
            raise SceneInputError(source, field, f"object {oid!r} is {dia * 1e3:.1f} mm thick; expected a diameter "
                                                 f"in the hookable range {_range_text()}")
        o.attachable = True
        o.diameter_m = dia
        if fit is None:
            o.set_feature_from_primitive()
        else:
            o.axis, o.feature_p0, o.feature_p1 = fit.axis.copy(), fit.p0.copy(), fit.p1.copy()
            if o.kind == "mesh":
                o.kind = "bar"


def explain_feature(scene, feature_id: str | None = None) -> str:
    """Why ``feature_id`` (or, with None, why nothing) is not attachable: its shape or its
    diameter against the hookable range; the round objects of the scene and their diameters."""
    rng = _range_text()
    if feature_id is not None:
        try:
            o = scene.object(feature_id)
        except KeyError:
            return f"no object {feature_id!r} in the scene"
        if o.attachable:
            return f"{feature_id!r} is attachable ({float(o.diameter_m) * 1e3:.1f} mm)"
        dia, _fit, what = object_diameter(o)
        if dia is None:
            return f"{feature_id!r} is a {what}, not a bar; hookable bars are {rng} in diameter"
        return f"{feature_id!r} is {dia * 1e3:.1f} mm thick; the hookable range is {rng}"
    round_ = []
    for o in scene.objects:
        if o.shape in ("cylinder", "capsule"):
            round_.append(f"{o.id} {2e3 * float(o.radius):.1f} mm")
    txt = f"no object is a bar of {rng} diameter"
    if round_:
        shown = ", ".join(round_[:6]) + (", ..." if len(round_) > 6 else "")
        txt += f" (round objects: {shown})"
    return txt + "; mark one with --attachable ID or an overlay TOML"
