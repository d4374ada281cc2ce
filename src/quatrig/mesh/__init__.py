"""Meshes around skeletons: a simple skinned body (a capsule per bone) for files and viewers.

``body_mesh(skeleton)`` gives a :class:`SkinnedMesh` in the skeleton's rest pose:
positions, smooth normals, triangles, and up to 4 joint influences per vertex
whose weights sum to 1.  numpy only.
"""

from .body import body_mesh, capsule
from .figure import body_extent, body_joints, locator_joints
from .skinned import SkinnedMesh

__all__ = ["SkinnedMesh", "body_mesh", "capsule", "locator_joints", "body_joints", "body_extent"]
