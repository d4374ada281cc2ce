"""A simple skinned body around a skeleton: one tapered capsule per bone.

Each bone (parent joint → child joint) gets a capsule driven by the parent
joint; bones leaving a locator root (a root that only carries the figure, see
:mod:`quatrig.mesh.figure`) get none, and the body's size is measured without
it.  Near the parent end its vertices blend with the grandparent, near the
child end with the child (when the child drives a bone of its own), so elbows
and knees bend smoothly: at most 3 of the 4 influence slots are used and the
weights sum to 1.
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from .figure import locator_joints
from .skinned import Material, SkinnedMesh

__all__ = ["body_mesh", "capsule", "BODY_MATERIAL"]

#: The generated body's material: a matte skin tone (linear RGBA), opaque, no texture
BODY_MATERIAL = Material(base_color=(0.78, 0.66, 0.55, 1.0), name="body")


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v with u × v = axis (axis unit)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, axis)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    return u, v


def _smooth_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted average of the face normals around each vertex, unit length."""
    p0, p1, p2 = positions[indices[:, 0]], positions[indices[:, 1]], positions[indices[:, 2]]
    face = np.cross(p1 - p0, p2 - p0)  # length = 2 × area
    acc = np.zeros_like(positions)
    for k in range(3):
        np.add.at(acc, indices[:, k], face)
    n = np.linalg.norm(acc, axis=1, keepdims=True)
    return acc / np.where(n > 0, n, 1.0)


def capsule(a, b, r0: float, r1: float | None = None, sides: int = 12, cap_rings: int = 3, segments: int = 4):
    """A closed tapered capsule from point a (radius r0) to point b (radius r1).

    Parameters
    ----------
    a, b : (3,) array_like
        Centres of the two end caps; a == b gives a sphere of radius r0.
    r0, r1 : float
        Radii at a and b (r1 defaults to r0).
    sides : int
        Vertices around the axis (≥ 3).
    cap_rings, segments : int
        Rings in each hemispherical cap (≥ 1) and cylinder segments (≥ 1).

    Returns
    -------
    positions : (V, 3) ndarray
    normals : (V, 3) ndarray
        Smooth unit normals (area-weighted face normals), pointing out.
    indices : (T, 3) int64 ndarray
        Counter-clockwise seen from outside.
    along : (V,) ndarray
        Position along the axis, 0 at a and 1 at b (caps reach below 0 / above 1);
        0 everywhere for a sphere.

    Examples
    --------
    >>> pos, nrm, tri, along = capsule([0, 0, 0], [0, 1, 0], 0.1, sides=8)
    >>> pos.shape, tri.shape, bool(np.allclose(np.linalg.norm(nrm, axis=1), 1))
    ((74, 3), (144, 3), True)
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    r1 = r0 if r1 is None else r1
    if sides < 3 or cap_rings < 1 or segments < 1 or not (r0 > 0 and r1 > 0):
        raise QuatrigError("capsule needs sides ≥ 3, cap_rings ≥ 1, segments ≥ 1 and positive radii")
    d = b - a
    length = float(np.linalg.norm(d))
    if length > 0:
        axis = d / length
    else:
        axis, r1 = np.array([0.0, 1.0, 0.0]), r0
    u, v = _frame(axis)
    phi = np.arange(1, cap_rings + 1) / cap_rings * (np.pi / 2)  # pole → equator
    z = [-r0 * np.cos(phi)]
    rho = [r0 * np.sin(phi)]
    if length > 0:
        s = np.arange(1, segments) / segments
        z += [length * s, length + r1 * np.cos(phi[::-1])]
        rho += [r0 + (r1 - r0) * s, r1 * np.sin(phi[::-1])]
    else:  # a sphere: the second cap shares the equator ring
        z.append(r0 * np.cos(phi[::-1][1:]))
        rho.append(r0 * np.sin(phi[::-1][1:]))
    z = np.concatenate(z)
    rho = np.concatenate(rho)
    theta = np.arange(sides) / sides * (2 * np.pi)
    radial = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v  # (S, 3)
    rings = a + z[:, None, None] * axis + rho[:, None, None] * radial  # (R, S, 3)
    n_rings = len(z)
    pole0 = a - r0 * axis
    pole1 = a + (length + r1) * axis
    positions = np.concatenate([pole0[None], rings.reshape(-1, 3), pole1[None]])
    along = np.concatenate([[-r0], z, [length + r1]]) / length if length > 0 else np.zeros(n_rings + 2)
    along = np.concatenate([along[:1], np.repeat(along[1:-1], sides), along[-1:]])

    ring = 1 + np.arange(n_rings)[:, None] * sides + np.arange(sides)[None, :]  # vertex index (R, S)
    nxt = np.roll(ring, -1, axis=1)
    lo, lo_n, hi, hi_n = ring[:-1], nxt[:-1], ring[1:], nxt[1:]
    quads = np.concatenate([np.stack([lo, lo_n, hi_n], -1).reshape(-1, 3), np.stack([lo, hi_n, hi], -1).reshape(-1, 3)])
    last = len(positions) - 1
    fan0 = np.stack([np.zeros(sides, np.int64), nxt[0], ring[0]], -1)
    fan1 = np.stack([ring[-1], nxt[-1], np.full(sides, last)], -1)
    indices = np.concatenate([fan0, quads, fan1]).astype(np.int64)
    return positions, _smooth_normals(positions, indices), indices, along


def body_mesh(skeleton, *, sides: int = 12, thickness: float = 1.0, blend: float = 0.25) -> SkinnedMesh:
    """A skinned body for ``skeleton`` in its rest pose: one tapered capsule per bone.

    Parameters
    ----------
    skeleton : Skeleton
    sides : int
        Vertices around each capsule.
    thickness : float
        Multiplies every radius.  A bone of length L has radius
        r = clip(0.12 L, 0.012 H, 0.045 H) · thickness at its parent end and
        0.8 r at its child end, H the largest rest extent of the body joints
        (locator roots left out: no capsule on a bone leaving one, no blending with one).
    blend : float
        Fraction of a bone (0 < blend ≤ 0.5) over which it blends with the
        neighbouring joints; at the joint itself the two are weighted 1/2 each.

    Returns
    -------
    SkinnedMesh
        Positions in the skeleton's units at its rest pose, inverse bind matrices
        the inverse rest world matrices (so ``deform(skeleton.fk())`` is the rest
        mesh), joints are skeleton indices, ≤ 3 influences per vertex (4 slots),
        weights summing to 1, a skin-coloured :data:`BODY_MATERIAL`.  A skeleton without any
        bone of non-zero length gets a sphere on each joint.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> m = body_mesh(humanoid())
    >>> bool(np.allclose(m.weights.sum(1), 1)), int((m.weights > 0).sum(1).max()) <= 4
    (True, True)
    """
    if not 0 < blend <= 0.5:
        raise QuatrigError(f"blend must be in (0, 0.5], got {blend}")
    if not thickness > 0:
        raise QuatrigError(f"thickness must be positive, got {thickness}")
    world = skeleton.fk().positions
    parents = skeleton.parents
    nj = len(skeleton)
    locators = set(locator_joints(skeleton))
    body = [j for j in range(nj) if j not in locators]
    extent = float(np.max(np.ptp(world[body], axis=0))) if len(body) > 1 else 0.0
    height = extent if extent > 0 else 1.0
    has_child = np.zeros(nj, dtype=bool)
    has_child[parents[parents >= 0]] = True

    parts_pos, parts_nrm, parts_idx, parts_j, parts_w = [], [], [], [], []
    n_vert = 0

    def add(pos, nrm, idx, joints, weights):
        nonlocal n_vert
        parts_pos.append(pos)
        parts_nrm.append(nrm)
        parts_idx.append(idx + n_vert)
        parts_j.append(joints)
        parts_w.append(weights)
        n_vert += len(pos)

    for j in range(nj):
        p = int(parents[j])
        if p < 0 or p in locators:
            continue
        a, b = world[p], world[j]
        length = float(np.linalg.norm(b - a))
        if length <= 1e-6 * height:
            continue
        r0 = float(np.clip(0.12 * length, 0.012 * height, 0.045 * height)) * thickness
        pos, nrm, idx, along = capsule(a, b, r0, 0.8 * r0, sides=sides)
        gp = int(parents[p])
        gp = -1 if gp in locators else gp
        w_start = 0.5 * np.clip(1.0 - along / blend, 0.0, 1.0) if gp >= 0 else np.zeros(len(pos))
        w_end = 0.5 * np.clip(1.0 - (1.0 - along) / blend, 0.0, 1.0) if has_child[j] else np.zeros(len(pos))
        joints = np.array([p, max(gp, 0), j])[None, :].repeat(len(pos), 0)
        weights = np.stack([1.0 - w_start - w_end, w_start, w_end], axis=1)
        add(pos, nrm, idx, joints, weights)

    if not parts_pos:  # no bones: a small sphere on every joint
        for j in body:
            pos, nrm, idx, _ = capsule(world[j], world[j], 0.03 * height * thickness, sides=sides)
            add(pos, nrm, idx, np.full((len(pos), 3), j), np.tile([1.0, 0.0, 0.0], (len(pos), 1)))

    joints3 = np.concatenate(parts_j)
    weights3 = np.concatenate(parts_w)
    order = np.argsort(-weights3, axis=1, kind="stable")  # heaviest influence first
    joints3 = np.take_along_axis(joints3, order, 1)
    weights3 = np.take_along_axis(weights3, order, 1)
    joints3 = np.where(weights3 > 0, joints3, 0)
    v = len(joints3)
    joints = np.concatenate([joints3, np.zeros((v, 1), np.int64)], axis=1)
    weights = np.concatenate([weights3, np.zeros((v, 1))], axis=1)
    return SkinnedMesh.from_bind_pose(
        np.concatenate(parts_pos),
        np.concatenate(parts_nrm),
        np.concatenate(parts_idx),
        joints,
        weights,
        skeleton.fk(),
        name="body",
        material=BODY_MATERIAL,
    )
