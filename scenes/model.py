"""Scene data model.  World frame, metres, quaternions [x, y, z, w].

A :class:`Scene` is a flat list of :class:`SceneObject` primitives (box, cylinder, capsule,
sphere) and meshes (world-frame ``trimesh.Trimesh`` plus convex pieces), the robot base pose
and provenance (source, sha256).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from . import tessellate
from .geometry import Pose

if TYPE_CHECKING:  # trimesh is imported where a mesh is made (it costs ~1 s; primitives need none)
    import trimesh

SHAPES = ("box", "cylinder", "capsule", "sphere", "cone", "mesh")

#: Default robot base pose when neither the scene nor the caller gives one: identity at the
#: world origin, robot +z (entry direction) along world +z.
DEFAULT_BASE_POSE = Pose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))


@dataclass
class Feature:
    """An attachable feature (bar, pipe, handrail): centre line p0 -> p1 in world metres."""

    id: str
    diameter_m: float
    axis: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    kind: str = "bar"

    @property
    def length_m(self) -> float:
        """Length of the centre line in metres."""
        return float(np.linalg.norm(self.p1 - self.p0))


@dataclass
class SceneObject:
    """One collision object in the world frame.

    Dimensions (metres): ``size`` = full side lengths (box, local x y z); ``radius`` and
    ``length`` for cylinder/capsule/cone (``length`` = cylindrical part / height along local z,
    without the capsule caps); ``radius`` for a sphere.  ``pose`` places the local frame in the
    world.  Meshes carry ``mesh`` (world frame) and ``convex_pieces`` (world-frame convex
    meshes used for collision when ``solid``; a non-solid mesh is treated as a surface):
    ``trimesh.Trimesh``, or, read from a GLB of our own export without trimesh,
    :class:`~scenes.tessellate.TriangleMesh` (vertices, faces, bounds; :meth:`view_mesh`
    gives a trimesh either way).
    Attachable objects carry ``diameter_m``, a unit world ``axis`` and ``feature_p0/p1``
    (world endpoints of the centre line).
    """

    id: str
    kind: str
    shape: str
    pose: Pose = field(default_factory=Pose)
    size: np.ndarray | None = None
    radius: float | None = None
    length: float | None = None
    mesh: trimesh.Trimesh | tessellate.TriangleMesh | None = None
    convex_pieces: list[trimesh.Trimesh | tessellate.TriangleMesh] = field(default_factory=list)
    solid: bool = True
    attachable: bool = False
    diameter_m: float | None = None
    axis: np.ndarray | None = None
    feature_p0: np.ndarray | None = None
    feature_p1: np.ndarray | None = None
    mesh_file: str | None = None
    mesh_scale: float = 1.0
    mesh_component: int | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.size is not None:
            self.size = np.asarray(self.size, dtype=float).reshape(3)
        if self.attachable and self.feature_p0 is None and self.shape in ("cylinder", "capsule"):
            self.set_feature_from_primitive()

    def set_feature_from_primitive(self) -> None:
        """Mark a cylinder/capsule as attachable, feature = its axis segment."""
        R = self.pose.rotation
        ax = R[:, 2]
        half = 0.5 * float(self.length or 0.0)
        self.attachable = True
        self.axis = ax.copy()
        self.diameter_m = float(self.diameter_m or 2.0 * float(self.radius or 0.0))
        self.feature_p0 = self.pose.position_m - half * ax
        self.feature_p1 = self.pose.position_m + half * ax

    def view_mesh(self, sections: int = 32) -> trimesh.Trimesh:
        """Triangle mesh of the object in the world frame (primitives tessellated)."""
        import trimesh  # lazy: see the imports

        T = self.pose.matrix()
        if self.shape == "box":
            return trimesh.creation.box(extents=self.size, transform=T)
        if self.shape == "cylinder":
            return trimesh.creation.cylinder(radius=self.radius, height=self.length, sections=sections, transform=T)
        if self.shape == "cone":
            m = trimesh.creation.cone(radius=self.radius, height=self.length, sections=sections)
            m.apply_translation([0, 0, -0.5 * float(self.length)])
            m.apply_transform(T)
            return m
        if self.shape == "capsule":
            m = trimesh.creation.capsule(height=self.length, radius=self.radius, count=[sections, sections])
            m.apply_transform(T)
            return m
        if self.shape == "sphere":
            m = trimesh.creation.uv_sphere(radius=self.radius, count=[sections, sections])
            m.apply_transform(T)
            return m
        if self.shape == "mesh":
            assert self.mesh is not None
            from .tessellate import as_trimesh

            return as_trimesh(self.mesh).copy()
        raise ValueError(f"unknown shape {self.shape}")

    def picture_mesh(self, sections: int = 32) -> tessellate.TriangleMesh:
        """The triangles of :meth:`view_mesh` (the same vertices and faces, world frame, m) as
        a :class:`~scenes.tessellate.TriangleMesh`, made without trimesh for a box, cylinder
        or capsule (pictures of a primitive scene then need no mesh library)."""
        T = self.pose.matrix()
        if self.shape == "box":
            return tessellate.box(self.size, T)
        if self.shape == "cylinder":
            return tessellate.cylinder(float(self.radius), float(self.length), sections, T)
        if self.shape == "capsule":
            return tessellate.capsule(float(self.length), float(self.radius), (sections, sections), T)
        m = self.mesh if self.shape == "mesh" and self.mesh is not None else self.view_mesh(sections)
        return tessellate.TriangleMesh(np.array(m.vertices, dtype=float), np.array(m.faces, dtype=np.int64))

    def bounds(self) -> np.ndarray:
        """Exact world AABB (2, 3) of the object, metres."""
        R = self.pose.rotation
        c = self.pose.position_m
        if self.shape == "box":
            h = np.abs(R) @ (0.5 * self.size)
            return np.array([c - h, c + h])
        if self.shape == "sphere":
            r = float(self.radius)
            return np.array([c - r, c + r])
        if self.shape in ("cylinder", "cone"):
            ax = R[:, 2]
            hl = 0.5 * float(self.length)
            ext = hl * np.abs(ax) + float(self.radius) * np.sqrt(np.clip(1 - ax**2, 0, 1))
            return np.array([c - ext, c + ext])
        if self.shape == "capsule":
            ax = R[:, 2]
            hl = 0.5 * float(self.length)
            ext = hl * np.abs(ax) + float(self.radius)
            return np.array([c - ext, c + ext])
        assert self.mesh is not None
        return np.asarray(self.mesh.bounds, dtype=float)


@dataclass
class Scene:
    """A collision scene in the world frame (metres).

    ``base_pose`` places the robot base; ``entry_direction`` is the base z-axis in the world.
    ``sha256`` hashes the source file bytes (or the canonical TOML for builtin scenes).
    """

    objects: list[SceneObject]
    base_pose: Pose = field(
        default_factory=lambda: Pose(DEFAULT_BASE_POSE.position_m, DEFAULT_BASE_POSE.quaternion_xyzw)
    )
    source: str = ""
    sha256: str = ""
    units: str = "m"
    metadata: dict[str, Any] = field(default_factory=dict)
    base_pose_given: bool = True

    @property
    def entry_direction(self) -> np.ndarray:
        """Unit world vector along which the robot enters (the base z-axis)."""
        return self.base_pose.rotation[:, 2].copy()

    def object(self, object_id: str) -> SceneObject:
        """The object with this id (KeyError if none)."""
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(object_id)

    def attachable_features(self) -> list[Feature]:
        """All attachable features, in object order (world frame, metres)."""
        out = []
        for o in self.objects:
            if o.attachable and o.feature_p0 is not None:
                out.append(
                    Feature(
                        id=o.id,
                        diameter_m=float(o.diameter_m),
                        axis=np.asarray(o.axis, float).copy(),
                        p0=np.asarray(o.feature_p0, float).copy(),
                        p1=np.asarray(o.feature_p1, float).copy(),
                        kind=o.kind,
                    )
                )
        return out

    def bounds(self) -> np.ndarray:
        """World AABB (2, 3) of all objects, metres (zeros if the scene is empty)."""
        if not self.objects:
            return np.zeros((2, 3))
        b = np.array([o.bounds() for o in self.objects])
        return np.array([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])


def scene_meshes(scene: Scene, sections: int = 32) -> list[tuple[str, str, trimesh.Trimesh]]:
    """(id, kind, world-frame mesh) per object, primitives tessellated with ``sections`` segments."""
    return [(o.id, o.kind, o.view_mesh(sections)) for o in scene.objects]


def picture_meshes(scene: Scene, sections: int = 32) -> list[tuple[str, str, tessellate.TriangleMesh]]:
    """:func:`scene_meshes` for pictures: the same triangles (world frame, m) as
    :class:`~scenes.tessellate.TriangleMesh` objects, without trimesh for primitive scenes."""
    return [(o.id, o.kind, o.picture_mesh(sections)) for o in scene.objects]
