"""Prickle-to-feature contact detection (world frame, metres).

A hook is in contact with an attachable feature when its tip lies within the capture
distance of the feature's surface (distance to the centre-line segment minus the radius)
and it faces the feature: the angle between the hook's direction and the direction from
the hook tip to the nearest point of the centre line is below ``facing_angle``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FACING_ANGLE_DEG = 60.0  # a hook faces a feature when within this angle of it [ASSUMED]


@dataclass(frozen=True)
class ContactEvent:
    knot: int
    t_s: float
    feature: str
    prickle: str
    distance_m: float

    def to_json(self) -> dict:
        return {"knot": self.knot, "t_s": self.t_s, "feature": self.feature, "prickle": self.prickle,
                "distance_m": self.distance_m}


def point_segment_closest(P: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Closest points on segment p0-p1 to points P (..., 3)."""
    d = p1 - p0
    tau = np.clip(((P - p0) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
    return p0 + tau[..., None] * d


def hook_feature_distances(hooks: np.ndarray, dirs: np.ndarray, feature) -> tuple[np.ndarray, np.ndarray]:
    """Surface distance (K, H) of each hook tip to a feature and the facing cosine (K, H)."""
    c = point_segment_closest(hooks, feature.p0, feature.p1)
    v = c - hooks
    dist_axis = np.linalg.norm(v, axis=-1)
    surface = dist_axis - 0.5 * feature.diameter_m
    cos_facing = np.einsum("...i,...i->...", v, dirs) / np.maximum(dist_axis, 1e-12)
    return surface, cos_facing


def holds(surface: np.ndarray, cos_facing: np.ndarray, capture_m: float,
          facing_angle_deg: float = FACING_ANGLE_DEG) -> np.ndarray:
    """Whether each hook holds a feature: its tip within ``capture_m`` of the surface and facing
    it within ``facing_angle_deg`` (inputs from :func:`hook_feature_distances`)."""
    return (surface <= capture_m) & (cos_facing >= np.cos(np.deg2rad(facing_angle_deg)))


def detect_contacts(t: np.ndarray, hooks: np.ndarray, dirs: np.ndarray, features, hook_names: list[str],
                    capture_m: float, facing_angle_rad: float = np.deg2rad(FACING_ANGLE_DEG)
                    ) -> list[ContactEvent]:
    """Every (knot, hook, feature) in contact, ordered by knot, then feature, then hook."""
    facing_deg = float(np.rad2deg(facing_angle_rad))
    found = []  # (knot, feature order, hook, event)
    for i, f in enumerate(features):
        surface, cosf = hook_feature_distances(hooks, dirs, f)
        for k, h in zip(*np.nonzero(holds(surface, cosf, capture_m, facing_deg)), strict=True):
            found.append((int(k), i, int(h), ContactEvent(int(k), float(t[k]), f.id, hook_names[h],
                                                          float(surface[k, h]))))
    return [e for *_, e in sorted(found, key=lambda x: x[:3])]


def first_contact(events: list[ContactEvent]) -> ContactEvent | None:
    """The earliest contact (ties: the closest hook)."""
    if not events:
        return None
    k0 = min(e.knot for e in events)
    return min((e for e in events if e.knot == k0), key=lambda e: e.distance_m)
