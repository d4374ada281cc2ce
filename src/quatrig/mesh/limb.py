"""A two-bone limb: a closed cylinder skinned to two joints, the test bed of skinning artefacts.

Twisting the second joint about the bone axis shows linear blend skinning's *candy wrapper*
(the cross-section at the joint shrinks, to a point at 180°); bending it shows the collapsing
elbow.  Dual-quaternion skinning keeps the volume in both (Kavan et al. 2008).
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from ..skeleton import Skeleton
from .body import _smooth_normals
from .skinned import Material, SkinnedMesh

__all__ = ["limb"]


def limb(length: float = 2.0, radius: float = 0.25, sides: int = 32, rings: int = 64, blend: float = 0.25):
    """A closed cylinder along +x from 0 to ``length``, skinned to two joints (the second at ``length``/2).

    Parameters
    ----------
    length, radius : float
        Cylinder size (> 0).
    sides, rings : int
        Vertices around (≥ 3) and rings along (≥ 2) the cylinder; the end caps are fans.
    blend : float
        Half-width of the weight transition around the middle joint, as a fraction of ``length``
        (0 < blend ≤ 0.5): the weight of the second joint rises as a smoothstep from 0 at
        x = length (½ − blend) to 1 at x = length (½ + blend).

    Returns
    -------
    skeleton : Skeleton
        Joints 'upper' (at the origin) and 'lower' (at x = length/2).
    mesh : SkinnedMesh
        Bound at the rest pose (two influences per vertex; triangles wind outwards).

    Examples
    --------
    >>> from quatrig.mesh import volume
    >>> sk, m = limb(sides=64)
    >>> m.n_vertices, round(float(volume(m.positions, m.indices)) / (np.pi * 0.25**2 * 2.0), 3)
    (4098, 0.998)
    """
    if not (length > 0 and radius > 0) or sides < 3 or rings < 2 or not 0 < blend <= 0.5:
        raise QuatrigError("limb needs length > 0, radius > 0, sides ≥ 3, rings ≥ 2 and 0 < blend ≤ 0.5")
    x = np.linspace(0.0, length, rings)
    th = np.arange(sides) / sides * 2 * np.pi
    ring = np.stack([np.broadcast_to(x[:, None], (rings, sides)), radius * np.cos(th)[None].repeat(rings, 0),
                     radius * np.sin(th)[None].repeat(rings, 0)], axis=-1).reshape(-1, 3)  # fmt: skip
    pos = np.concatenate([ring, [[0.0, 0.0, 0.0], [length, 0.0, 0.0]]])
    c0, c1 = len(ring), len(ring) + 1
    idx = np.arange(rings * sides).reshape(rings, sides)
    nxt = np.roll(idx, -1, axis=1)
    a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
    side = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    cap0 = np.stack([np.full(sides, c0), nxt[0], idx[0]], -1)
    cap1 = np.stack([np.full(sides, c1), idx[-1], nxt[-1]], -1)
    tri = np.concatenate([side, cap0, cap1]).astype(np.int64)
    u = np.clip((pos[:, 0] / length - (0.5 - blend)) / (2 * blend), 0.0, 1.0)
    w1 = u * u * (3 - 2 * u)
    weights = np.stack([1 - w1, w1], axis=1)
    joints = np.tile([0, 1], (len(pos), 1))
    sk = Skeleton(["upper", "lower"], [-1, 0], [[0.0, 0.0, 0.0], [length / 2, 0.0, 0.0]])
    mesh = SkinnedMesh.from_bind_pose(pos, _smooth_normals(pos, tri), tri, joints, weights, sk.fk(), name="limb",
                                      material=Material(base_color=(0.8, 0.55, 0.4, 1.0), name="limb"))  # fmt: skip
    return sk, mesh
