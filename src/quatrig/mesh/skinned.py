"""The skinned mesh container: vertices bound to joints with weights."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError

__all__ = ["SkinnedMesh"]


@dataclass(frozen=True)
class SkinnedMesh:
    """Triangles bound to skeleton joints (linear blend skinning input).

    Attributes
    ----------
    positions : (V, 3) float64 ndarray
        Vertex positions in the bind pose, in the skeleton's units.
    normals : (V, 3) float64 ndarray
        Unit vertex normals.
    indices : (T, 3) int64 ndarray
        Triangles, counter-clockwise seen from outside (glTF front faces).
    joints : (V, 4) int64 ndarray
        Joint (skeleton index) of each influence; unused slots are 0 with weight 0.
    weights : (V, 4) float64 ndarray
        Influence weights, each row sums to 1.

    Examples
    --------
    >>> m = SkinnedMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3, [[0, 1, 2]],
    ...                 [[0, 0, 0, 0]] * 3, [[1, 0, 0, 0]] * 3)
    >>> m.n_vertices, m.n_triangles
    (3, 1)
    """

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    joints: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions, dtype=np.float64)
        nrm = np.asarray(self.normals, dtype=np.float64)
        idx = np.asarray(self.indices, dtype=np.int64)
        jnt = np.asarray(self.joints, dtype=np.int64)
        wgt = np.asarray(self.weights, dtype=np.float64)
        v = len(pos)
        if pos.ndim != 2 or pos.shape[1] != 3 or v == 0:
            raise QuatrigError(f"expected positions of shape (V, 3) with V ≥ 1, got {pos.shape}")
        for name, a, width in (("normals", nrm, 3), ("joints", jnt, 4), ("weights", wgt, 4)):
            if a.shape != (v, width):
                raise QuatrigError(f"expected {name} of shape ({v}, {width}), got {a.shape}")
        if idx.ndim != 2 or idx.shape[1] != 3:
            raise QuatrigError(f"expected indices of shape (T, 3), got {idx.shape}")
        if idx.size and (idx.min() < 0 or idx.max() >= v):
            raise QuatrigError(f"triangle indices must lie in 0..{v - 1}")
        if np.any(jnt < 0):
            raise QuatrigError("joint indices must be ≥ 0")
        if np.any(wgt < 0) or not np.allclose(wgt.sum(axis=1), 1.0, atol=1e-6):
            raise QuatrigError("weights must be ≥ 0 and sum to 1 on every vertex")
        for name, a in (("positions", pos), ("normals", nrm), ("indices", idx), ("joints", jnt), ("weights", wgt)):
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    @property
    def n_triangles(self) -> int:
        return len(self.indices)

    def scaled(self, factor: float) -> SkinnedMesh:
        """The same mesh with positions multiplied by ``factor`` (> 0)."""
        return SkinnedMesh(self.positions * factor, self.normals, self.indices, self.joints, self.weights)

    def __repr__(self) -> str:
        return f"SkinnedMesh({self.n_vertices} vertices, {self.n_triangles} triangles)"
