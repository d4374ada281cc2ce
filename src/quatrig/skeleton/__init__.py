"""Skeletons (trees of joints) and forward kinematics; built-in figures."""

from .figures import HUMANOID_JOINTS, humanoid
from .skeleton import Pose, Skeleton, WorldPose

__all__ = ["Skeleton", "Pose", "WorldPose", "humanoid", "HUMANOID_JOINTS"]
