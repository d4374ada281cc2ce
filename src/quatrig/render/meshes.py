"""Unit meshes drawn instanced by the renderer, as flat (N, 6) float32 arrays of position + normal.

- :func:`octahedral_bone` — Blender's bone: head at the origin, tail at (0, 1, 0), widest at y = 0.1.
- :func:`sphere` — a unit icosphere (joints).
- :func:`cylinder` — radius 1 from y = 0 to y = 1 (axes, traced paths).
- :func:`bone_frames` — per-bone (4, 4) model matrices from world joint positions and rotations.
"""

from __future__ import annotations

import numpy as np

__all__ = ["octahedral_bone", "sphere", "cylinder", "bone_frames", "triangles_to_vertices", "indexed"]


def indexed(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) triangle-list vertices → unique vertices (U, 6) float32 and (N,) int32 indices.

    Drawn indexed, a vertex shared by several triangles is shaded once (Mesa's llvmpipe runs vertex
    shaders on one thread, so an icosphere's 240 vertices → 42 matters with thousands of instances).

    Examples
    --------
    >>> u, idx = indexed(sphere(1))
    >>> len(u), len(idx), bool(np.array_equal(u[idx], sphere(1)))
    (42, 240, True)
    """
    v = np.asarray(vertices, dtype=np.float32)
    key = np.round(v.astype(np.float64), 5)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return v[first], inverse.reshape(-1).astype(np.int32)


def triangles_to_vertices(positions: np.ndarray, flat: bool = True, normals: np.ndarray | None = None) -> np.ndarray:
    """(T, 3, 3) triangles → (3T, 6) float32 vertices with face (``flat``) or given normals."""
    tri = np.asarray(positions, dtype=np.float64)
    if normals is None:
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        normals = np.repeat(n[:, None, :], 3, axis=1)
    out = np.concatenate([tri, normals], axis=-1).reshape(-1, 6)
    return out.astype(np.float32)


def octahedral_bone(width: float = 0.1, waist: float = 0.1) -> np.ndarray:
    """Blender-style octahedral bone, (24, 6) vertices: head (0,0,0), tail (0,1,0).

    The square waist at ``y = waist`` has half-width ``width``; faces are flat shaded.

    Examples
    --------
    >>> v = octahedral_bone()
    >>> v.shape, float(v[:, 1].max()), float(v[:, 1].min())
    ((24, 6), 1.0, 0.0)
    """
    head, tail = np.array([0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    ring = np.array([[width, waist, width], [width, waist, -width], [-width, waist, -width], [-width, waist, width]])
    tris = []
    for k in range(4):
        a, b = ring[k], ring[(k + 1) % 4]
        tris.append([head, b, a])  # outward winding (counter-clockwise seen from outside)
        tris.append([tail, a, b])
    return triangles_to_vertices(np.array(tris))


def sphere(subdivisions: int = 2) -> np.ndarray:
    """Unit icosphere, smooth normals: (20·4^s·3, 6) vertices.

    Examples
    --------
    >>> v = sphere(1)
    >>> v.shape, bool(np.allclose(np.linalg.norm(v[:, :3], axis=1), 1, atol=1e-6))
    ((240, 6), True)
    """
    t = (1.0 + 5.0**0.5) / 2.0
    verts = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64,
    )  # fmt: skip
    faces = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
         [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
    )  # fmt: skip
    tris = verts[faces]
    tris /= np.linalg.norm(tris, axis=-1, keepdims=True)
    for _ in range(subdivisions):
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b), (b + c), (c + a)
        ab, bc, ca = (x / np.linalg.norm(x, axis=-1, keepdims=True) for x in (ab, bc, ca))
        tris = np.stack(
            [np.stack(f, axis=1) for f in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))], axis=1
        ).reshape(-1, 3, 3)
    return triangles_to_vertices(tris, normals=tris)


def cylinder(sides: int = 8) -> np.ndarray:
    """Open unit cylinder (radius 1, y from 0 to 1) with smooth normals: (6·sides, 6) vertices.

    Examples
    --------
    >>> cylinder(6).shape
    (36, 6)
    """
    a = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    ring = np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], axis=1)
    lo, hi = ring, ring + [0.0, 1.0, 0.0]
    tris, nrm = [], []
    for k in range(sides):
        tris += [[lo[k], hi[k + 1], hi[k]], [lo[k], lo[k + 1], hi[k + 1]]]
        nrm += [[ring[k], ring[k + 1], ring[k]], [ring[k], ring[k + 1], ring[k + 1]]]
    return triangles_to_vertices(np.array(tris), normals=np.array(nrm))


def _any_perpendicular(v: np.ndarray) -> np.ndarray:
    """(..., 3) unit vectors perpendicular to (..., 3) ``v``."""
    ref = np.where(np.abs(v[..., :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
    p = np.cross(v, ref)
    return p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-12)


def bone_frames(
    head: np.ndarray, tail: np.ndarray, owner_rotation: np.ndarray | None = None, width: np.ndarray | float = 1.0
) -> np.ndarray:
    """(..., 4, 4) model matrices mapping the unit bone (y from 0 to 1) onto head → tail.

    Parameters
    ----------
    head, tail : (..., 3) array_like
        World positions of the bone's ends.
    owner_rotation : (..., 4) array_like, optional
        World rotation (w, x, y, z) of the joint owning the bone; its X axis sets the bone's roll,
        so the bone visibly twists with the joint.  Without it an arbitrary perpendicular is used.
    width : float or (...,) array_like
        Scale of the bone's local X and Z axes relative to its length (1 = Blender's proportions).

    Returns
    -------
    (..., 4, 4) float64
        ``M @ [0, 1, 0, 1] = tail`` and ``M @ [0, 0, 0, 1] = head``.

    Examples
    --------
    >>> m = bone_frames([[0, 0, 0]], [[0, 0, 2]])
    >>> (m[0] @ [0, 1, 0, 1])[:3]
    array([0., 0., 2.])
    """
    head = np.asarray(head, dtype=np.float64)
    tail = np.asarray(tail, dtype=np.float64)
    d = tail - head
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    y = d / np.maximum(length, 1e-12)
    if owner_rotation is not None:
        from ..quat import rotate

        x = rotate(np.asarray(owner_rotation, dtype=np.float64), np.array([1.0, 0.0, 0.0]))
        x = x - np.sum(x * y, axis=-1, keepdims=True) * y
        n = np.linalg.norm(x, axis=-1, keepdims=True)
        x = np.where(n > 1e-6, x / np.maximum(n, 1e-12), _any_perpendicular(y))
    else:
        x = _any_perpendicular(y)
    z = np.cross(x, y)
    w = np.asarray(width, dtype=np.float64)[..., None] * length
    m = np.zeros(head.shape[:-1] + (4, 4))
    m[..., :3, 0] = x * w
    m[..., :3, 1] = d
    m[..., :3, 2] = z * w
    m[..., :3, 3] = head
    m[..., 3, 3] = 1.0
    return m
