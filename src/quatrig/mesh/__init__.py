"""Skinned meshes: vertices bound to skeleton joints, deformed by LBS or dual-quaternion skinning.

:class:`SkinnedMesh` holds bind positions, normals, triangles, any number of joint
influences per vertex, inverse bind matrices, UVs and a :class:`Material`;
``mesh.deform(clip.fk(times), method="lbs" | "dqs")`` gives world vertices for a batch of
poses.  ``body_mesh(skeleton)`` generates a capsule body for a skeleton that has no mesh
(BVH).  :func:`volume` measures a closed mesh.  numpy only (numba kernels when available,
with the same answers).
"""

from .body import BODY_MATERIAL, body_for, body_mesh, capsule
from .figure import body_extent, body_joints, locator_joints
from .limb import limb
from .skinned import ALPHA_MODES, SKINNING_METHODS, Material, SkinnedMesh
from .volume import volume

__all__ = [
    "SkinnedMesh", "Material", "ALPHA_MODES", "SKINNING_METHODS", "BODY_MATERIAL", "body_mesh", "body_for", "capsule",
    "volume", "limb", "locator_joints", "body_joints", "body_extent",
]  # fmt: skip
