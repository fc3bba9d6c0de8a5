"""The robot placed in the scene's world frame: capsules, backbone, tip and prickles.

All outputs are world-frame metres (the scene's frame); the robot base pose is a position
(m) and a quaternion [x, y, z, w]. Evaluation goes through the compiled twins of the
tendril_model CasADi Functions, vectorised over knots: no formula is repeated here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.geometry import quat_to_matrix
from tendril_model import TendrilModel


@dataclass
class RobotInWorld:
    """A TendrilModel with its base placed at ``position`` (m) with rotation ``rotation``."""

    model: TendrilModel
    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def from_pose(cls, model: TendrilModel, position_m, quaternion_xyzw) -> RobotInWorld:
        return cls(model, np.asarray(position_m, dtype=float), quat_to_matrix(quaternion_xyzw))

    @property
    def entry_direction(self) -> np.ndarray:
        """World direction of the base z axis (the robot's entry direction)."""
        return self.rotation[:, 2].copy()

    def to_world(self, P: np.ndarray) -> np.ndarray:
        """Robot-frame points (..., 3) to world points (..., 3)."""
        return P @ self.rotation.T + self.position

    def capsules(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Capsule segments (K, C, 3) a, b and radii (K, C), world frame, for knots Q (K, 9)."""
        A, B, r, _ = self.model.evaluate_fast(self.model.capsules, np.atleast_2d(Q))
        return (self.to_world(A.transpose(0, 2, 1)), self.to_world(B.transpose(0, 2, 1)), r[:, 0, :])

    def backbone(self, Q: np.ndarray) -> np.ndarray:
        """(K, 16, 3) backbone points: the base origin plus the fifths of every section."""
        (P,) = self.model.evaluate_fast(self.model.backbone, np.atleast_2d(Q))
        P = P.transpose(0, 2, 1)
        origin = np.zeros((P.shape[0], 1, 3))
        return self.to_world(np.concatenate([origin, P], axis=1))

    def tip(self, Q: np.ndarray) -> np.ndarray:
        """(K, 3) tip positions, world frame."""
        p, _ = self.model.evaluate_fast(self.model.tip_pose, np.atleast_2d(Q))
        return self.to_world(p)

    def prickles(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hook tip points (K, H, 3) and the unit directions they face (K, H, 3), world frame."""
        P, D = self.model.evaluate_fast(self.model.prickles, np.atleast_2d(Q))
        return self.to_world(P.transpose(0, 2, 1)), D.transpose(0, 2, 1) @ self.rotation.T
