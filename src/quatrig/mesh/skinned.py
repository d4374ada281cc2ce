"""Skinned meshes: triangles bound to skeleton joints, deformed by LBS or dual-quaternion skinning.

A :class:`SkinnedMesh` holds its bind-pose vertices, the influences of every vertex
(any number K of joints and weights), one inverse bind matrix per skeleton joint, UVs
and a :class:`Material`.  It is validated once, at construction; the deform methods
trust it.  ``mesh.deform(clip.fk(times))`` gives world vertex positions for a batch of
poses (LBS as the glTF spec writes it, or DQS after Kavan et al. 2008).

Weight rules (as three.js): each row of weights is divided by its sum; a row of zeros
gives weight 1 to its first influence.  Negative or non-finite weights are refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .. import dualquat
from ..errors import QuatrigError
from ..quat import to_matrix
from ..quat._validate import check_out

__all__ = ["SkinnedMesh", "Material", "ALPHA_MODES", "SKINNING_METHODS"]

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
SKINNING_METHODS = ("lbs", "dqs")
#: An inverse bind matrix whose linear part is within this of a rotation counts as rigid
RIGID_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class Material:
    """What a skinned mesh looks like (the glTF metallic-roughness material's base colour part).

    Attributes
    ----------
    base_color : (4,) float64 ndarray
        Linear RGBA factor in [0, 1] (multiplies the texture).
    texture : (H, W, 4) uint8 ndarray or None
        Base colour image, RGBA, rows top to bottom (sRGB, as glTF stores it); None: no texture.
        An (H, W, 3) image gets an opaque alpha channel.
    alpha_mode : {'OPAQUE', 'MASK', 'BLEND'}
    alpha_cutoff : float
        MASK threshold (glTF default 0.5).
    double_sided : bool
        Draw back faces too.
    name : str

    Examples
    --------
    >>> Material(base_color=(1, 0, 0, 1)).base_color
    array([1., 0., 0., 1.])
    >>> Material(texture=np.zeros((2, 3, 3), np.uint8)).texture.shape
    (2, 3, 4)
    """

    base_color: np.ndarray = (1.0, 1.0, 1.0, 1.0)
    texture: np.ndarray | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    name: str = ""

    def __post_init__(self) -> None:
        c = np.asarray(self.base_color, dtype=np.float64)
        if c.shape != (4,) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
            raise QuatrigError(f"expected base_color as 4 numbers in [0, 1] (linear RGBA), got {c.tolist()}")
        c.flags.writeable = False
        object.__setattr__(self, "base_color", c)
        if self.texture is not None:
            tex = np.asarray(self.texture)
            if tex.dtype != np.uint8 or tex.ndim != 3 or tex.shape[2] not in (3, 4) or 0 in tex.shape:
                raise QuatrigError(f"expected texture as an (H, W, 4) uint8 RGBA image, got {tex.dtype} {tex.shape}")
            if tex.shape[2] == 3:
                tex = np.concatenate([tex, np.full(tex.shape[:2] + (1,), 255, np.uint8)], axis=2)
            tex = np.ascontiguousarray(tex)
            tex.flags.writeable = False
            object.__setattr__(self, "texture", tex)
        if self.alpha_mode not in ALPHA_MODES:
            raise QuatrigError(f"alpha_mode must be one of {', '.join(ALPHA_MODES)}, got {self.alpha_mode!r}")
        cut = float(self.alpha_cutoff)
        if not (np.isfinite(cut) and cut >= 0):
            raise QuatrigError(f"alpha_cutoff must be a number ≥ 0, got {self.alpha_cutoff!r}")
        object.__setattr__(self, "alpha_cutoff", cut)
        object.__setattr__(self, "double_sided", bool(self.double_sided))
        object.__setattr__(self, "name", str(self.name or ""))

    def __repr__(self) -> str:
        tex = "no texture" if self.texture is None else f"texture {self.texture.shape[1]}×{self.texture.shape[0]}"
        return f"Material({self.name!r}, base_color={self.base_color.round(3).tolist()}, {tex}, {self.alpha_mode})"


def _rigid_matrices(world_pose) -> np.ndarray:
    """(..., J, 4, 4) matrices [R t; 0 1] of a WorldPose (rotations normalized)."""
    rot, pos = _pose_arrays(world_pose)
    m = np.zeros(rot.shape[:-1] + (4, 4))
    m[..., :3, :3] = to_matrix(rot)
    m[..., :3, 3] = pos
    m[..., 3, 3] = 1.0
    return m


def _pose_arrays(world_pose) -> tuple[np.ndarray, np.ndarray]:
    try:
        rot = np.asarray(world_pose.rotations, dtype=np.float64)
        pos = np.asarray(world_pose.positions, dtype=np.float64)
    except AttributeError:
        raise QuatrigError(f"expected world_pose as a WorldPose (skeleton.fk() or clip.fk(times)), got "
                           f"{type(world_pose).__name__}") from None  # fmt: skip
    if rot.ndim < 2 or rot.shape[-1] != 4 or pos.shape != rot.shape[:-1] + (3,):
        raise QuatrigError(f"expected world_pose rotations (..., J, 4) and positions (..., J, 3), got {rot.shape} "
                           f"and {pos.shape}")  # fmt: skip
    return rot, pos


def _polar(linear: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """linear = R S with R a rotation (det +1) and S = Rᵀ linear (symmetric positive unless linear mirrors)."""
    u, _, vt = np.linalg.svd(linear)
    r = u @ vt
    flip = np.linalg.det(r) < 0
    if np.any(flip):
        u = u.copy()
        u[flip, :, 2] *= -1
        r = u @ vt
    return r, np.swapaxes(r, -1, -2) @ linear


@dataclass(frozen=True, eq=False)
class SkinnedMesh:
    """Triangles bound to skeleton joints, with the data LBS and DQS need.

    Parameters and attributes
    -------------------------
    positions : (V, 3) float64 ndarray
        Vertex positions in the bind pose (the space the inverse bind matrices map from).
    normals : (V, 3) float64 ndarray
        Vertex normals (normalized at construction; zero normals stay zero).
    indices : (T, 3) int64 ndarray
        Triangles, counter-clockwise seen from outside (glTF front faces).
    joints : (V, K) int64 ndarray
        Skeleton joint index of each influence, any K ≥ 1 (glTF JOINTS_0, JOINTS_1, … concatenated).
    weights : (V, K) float64 ndarray
        Influence weights ≥ 0.  Stored normalized: each row divided by its sum; a row of zeros
        gets weight 1 on its first influence (as three.js).
    inverse_bind : (J, 4, 4) float64 ndarray, optional
        Inverse bind matrix B_j of every skeleton joint j (column vectors; identity for joints the
        skin does not use).  Default: identity for joints 0 … max(joints).  See :meth:`from_bind_pose`.
    uvs : (V, 2) float64 ndarray or None
        Texture coordinates (glTF TEXCOORD_0: origin top left, v down).
    material : Material
        Default: white, opaque, no texture.
    name : str
    node, primitive : int or None
        The glTF node and primitive index the mesh came from (None when generated).

    Notes
    -----
    Skinning matrices are X_j = M_j · B_j with M_j the world matrix of joint j.  LBS gives
    v' = Σ wᵢ X_{jᵢ} v (the glTF formula; the mesh node's own transform is ignored).
    DQS needs rigid X_j: each B_j is split once (polar decomposition) into a rigid part and a
    residual, B_j = [R t; 0 1] · [S 0; 0 1], and the residual is applied first by linear blending in
    bind space, v̂ = Σ wᵢ S_{jᵢ} v ("two-phase" skinning, Kavan et al. 2008 § 4.3); then
    v' = DLB(M_{jᵢ} [R t]_{jᵢ}, wᵢ) v̂.  World poses (quatrig's FK) are rigid, so this is exact
    whenever the inverse bind matrices are rigid or share one scale (a unit change), and both
    methods then agree on the rest pose exactly.

    Examples
    --------
    >>> m = SkinnedMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3, [[0, 1, 2]],
    ...                 [[0, 0], [0, 1], [1, 0]], [[1, 0], [2, 2], [0, 0]])
    >>> m.n_vertices, m.n_triangles, m.n_influences
    (3, 1, 2)
    >>> m.weights.tolist()   # normalized rows; all-zero → 1 on the first influence
    [[1.0, 0.0], [0.5, 0.5], [1.0, 0.0]]
    """

    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    joints: np.ndarray
    weights: np.ndarray
    inverse_bind: np.ndarray | None = None
    uvs: np.ndarray | None = None
    material: Material | None = None
    name: str = ""
    node: int | None = None
    primitive: int | None = None
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        def arr(x, name, dtype):
            try:
                return np.array(x, dtype=dtype)
            except (TypeError, ValueError):
                raise QuatrigError(f"expected {name} as an array of numbers, got {type(x).__name__}") from None

        pos = arr(self.positions, "positions", np.float64)
        nrm = arr(self.normals, "normals", np.float64)
        idx = arr(self.indices, "indices", np.int64)
        jnt = arr(self.joints, "joints", np.int64)
        wgt = arr(self.weights, "weights", np.float64)
        v = len(pos)
        if pos.ndim != 2 or pos.shape[1] != 3 or v == 0:
            raise QuatrigError(f"expected positions of shape (V, 3) with V ≥ 1, got {pos.shape}")
        if nrm.shape != (v, 3):
            raise QuatrigError(f"expected normals of shape ({v}, 3), got {nrm.shape}")
        if jnt.ndim != 2 or jnt.shape[0] != v or jnt.shape[1] < 1:
            raise QuatrigError(f"expected joints of shape ({v}, K) with K ≥ 1, got {jnt.shape}")
        if wgt.shape != jnt.shape:
            raise QuatrigError(f"expected weights of shape {jnt.shape} (as joints), got {wgt.shape}")
        if idx.ndim != 2 or idx.shape[1] != 3:
            raise QuatrigError(f"expected indices of shape (T, 3), got {idx.shape}")
        if idx.size and (idx.min() < 0 or idx.max() >= v):
            raise QuatrigError(f"triangle indices must lie in 0..{v - 1}, found {int(idx.min())}..{int(idx.max())}")
        for name, a in (("positions", pos), ("normals", nrm), ("weights", wgt)):
            if not np.all(np.isfinite(a)):
                bad = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
                raise QuatrigError(f"{name} contain NaN or infinity (vertex {bad})")
        if jnt.min() < 0:
            raise QuatrigError(f"joint indices must be ≥ 0, found {int(jnt.min())}")
        if np.any(wgt < 0):
            bad = int(np.flatnonzero(np.any(wgt < 0, axis=1))[0])
            raise QuatrigError(f"weights must be ≥ 0, vertex {bad} has {wgt[bad].tolist()}")
        total = wgt.sum(axis=1)
        zero = total <= 0
        if np.any(zero):
            wgt[zero] = 0.0
            wgt[zero, 0] = 1.0
            total[zero] = 1.0
        if not np.allclose(total, 1.0, rtol=0, atol=1e-12):
            wgt /= total[:, None]
        n = np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm = np.where(n > 0, nrm / np.where(n > 0, n, 1.0), 0.0)
        if self.inverse_bind is None:
            ib = np.broadcast_to(np.eye(4), (int(jnt.max()) + 1, 4, 4)).copy()
        else:
            ib = arr(self.inverse_bind, "inverse_bind", np.float64)
            if ib.ndim != 3 or ib.shape[1:] != (4, 4) or len(ib) == 0:
                raise QuatrigError(f"expected inverse_bind of shape (J, 4, 4), got {ib.shape}")
            if not np.all(np.isfinite(ib)):
                raise QuatrigError("inverse_bind contains NaN or infinity")
            if not np.allclose(ib[:, 3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
                j = int(np.flatnonzero(~np.all(np.isclose(ib[:, 3], [0, 0, 0, 1], atol=1e-6), axis=1))[0])
                raise QuatrigError(f"inverse_bind[{j}] is not affine: its last row must be (0, 0, 0, 1)")
            ib[:, 3] = [0.0, 0.0, 0.0, 1.0]
            if np.any(np.abs(np.linalg.det(ib[:, :3, :3])) < 1e-12):
                j = int(np.flatnonzero(np.abs(np.linalg.det(ib[:, :3, :3])) < 1e-12)[0])
                raise QuatrigError(f"inverse_bind[{j}] is singular")
            if jnt.max() >= len(ib):
                raise QuatrigError(f"joints refer to joint {int(jnt.max())} but inverse_bind has {len(ib)} matrices")
        uvs = None
        if self.uvs is not None:
            uvs = arr(self.uvs, "uvs", np.float64)
            if uvs.shape != (v, 2):
                raise QuatrigError(f"expected uvs of shape ({v}, 2), got {uvs.shape}")
            if not np.all(np.isfinite(uvs)):
                raise QuatrigError("uvs contain NaN or infinity")
        mat = Material() if self.material is None else self.material
        if not isinstance(mat, Material):
            raise QuatrigError(f"expected material as a Material, got {type(mat).__name__}")
        for name in ("node", "primitive"):
            val = getattr(self, name)
            if val is not None and (not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < 0):
                raise QuatrigError(f"{name} must be an index ≥ 0 or None, got {val!r}")
            object.__setattr__(self, name, None if val is None else int(val))
        for name, a in (("positions", pos), ("normals", nrm), ("indices", idx), ("joints", jnt), ("weights", wgt),
                        ("inverse_bind", ib), ("uvs", uvs)):  # fmt: skip
            if a is not None:
                a.flags.writeable = False
            object.__setattr__(self, name, a)
        object.__setattr__(self, "material", mat)
        object.__setattr__(self, "name", str(self.name or ""))

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_bind_pose(cls, positions, normals, indices, joints, weights, world_pose, **keywords) -> SkinnedMesh:
        """A mesh whose vertices are given in the bind world pose ``world_pose`` (B_j = M_j⁻¹).

        Parameters
        ----------
        positions, normals, indices, joints, weights
            As for :class:`SkinnedMesh`, positions in world space at the bind pose.
        world_pose : WorldPose
            One pose (J, ·), e.g. ``skeleton.fk()`` (the rest pose).
        **keywords
            ``uvs``, ``material``, ``name``, ``node``, ``primitive``.

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> sk = humanoid()
        >>> pos = sk.fk().positions[:3]
        >>> m = SkinnedMesh.from_bind_pose(pos, np.zeros((3, 3)), [[0, 1, 2]], [[0], [1], [2]], np.ones((3, 1)),
        ...                                sk.fk())
        >>> m.inverse_bind.shape, bool(np.allclose(m.deform(sk.fk()), pos))
        ((31, 4, 4), True)
        """
        rot, _ = _pose_arrays(world_pose)
        if rot.ndim != 2:
            raise QuatrigError(f"expected one bind pose (J, ·), got a batch of shape {rot.shape[:-2]}")
        m = _rigid_matrices(world_pose)
        return cls(positions, normals, indices, joints, weights, inverse_bind=_rigid_inverse(m), **keywords)

    def replace(self, **changes) -> SkinnedMesh:
        """A copy with some fields changed (validated again)."""
        keys = ("positions", "normals", "indices", "joints", "weights", "inverse_bind", "uvs", "material", "name",
                "node", "primitive")  # fmt: skip
        unknown = set(changes) - set(keys)
        if unknown:
            raise QuatrigError(f"unknown SkinnedMesh field(s): {', '.join(sorted(unknown))}")
        args = {k: changes.get(k, getattr(self, k)) for k in keys}
        return SkinnedMesh(**args)

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    @property
    def n_triangles(self) -> int:
        return len(self.indices)

    @property
    def n_influences(self) -> int:
        """K, the influences stored per vertex."""
        return self.joints.shape[1]

    @property
    def n_joints(self) -> int:
        """J, the number of inverse bind matrices (skeleton joints the mesh knows)."""
        return len(self.inverse_bind)

    def limit_influences(self, k: int) -> SkinnedMesh:
        """The same mesh with at most ``k`` influences per vertex: the k largest weights, renormalized.

        For shaders with a fixed number of influences (4 is glTF's and most engines' minimum, 8 common).
        Joints that appear twice on a vertex are merged first; slots beyond a vertex's influences get
        joint 0 with weight 0.  ``k`` ≥ the current K returns the mesh padded to ``k`` slots.

        Examples
        --------
        >>> m = SkinnedMesh(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((0, 3)), [[3, 1, 3, 2, 5]],
        ...                 [[0.1, 0.4, 0.2, 0.05, 0.25]])
        >>> two = m.limit_influences(2)
        >>> two.joints.tolist(), two.weights.round(4).tolist()
        ([[1, 3]], [[0.5714, 0.4286]])
        """
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
            raise QuatrigError(f"k must be an integer ≥ 1, got {k!r}")
        v, kk = self.joints.shape
        w = self.weights.copy()
        j = self.joints
        for a in range(1, kk):  # merge repeated joints into their first slot
            for b in range(a):
                dup = (j[:, a] == j[:, b]) & (w[:, a] > 0)
                w[dup, b] += w[dup, a]
                w[dup, a] = 0.0
        order = np.argsort(-w, axis=1, kind="stable")[:, :k]
        w = np.take_along_axis(w, order, 1)
        j = np.where(w > 0, np.take_along_axis(j, order, 1), 0)
        if k > kk:
            w = np.concatenate([w, np.zeros((v, k - kk))], axis=1)
            j = np.concatenate([j, np.zeros((v, k - kk), np.int64)], axis=1)
        return self.replace(joints=j, weights=w)

    def scaled(self, factor: float) -> SkinnedMesh:
        """The same mesh in units ``factor`` times smaller (positions and bind translations × factor)."""
        ib = self.inverse_bind.copy()
        ib[:, :3, 3] *= factor
        return self.replace(positions=self.positions * factor, inverse_bind=ib)

    def __repr__(self) -> str:
        what = f"{self.n_vertices} vertices, {self.n_triangles} triangles, {self.n_influences} influences"
        return f"SkinnedMesh({self.name + ': ' if self.name else ''}{what})"

    # ------------------------------------------------------------------ precomputed (once per mesh)
    def _bind_split(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(J, 8) rigid part of each B_j as a dual quaternion, (J, 3, 3) residual S_j, all-rigid flag."""
        c = self._cache
        if "split" not in c:
            lin = self.inverse_bind[:, :3, :3]
            rot, res = _polar(lin)
            rigid = bool(np.allclose(res, np.eye(3), rtol=0, atol=RIGID_TOLERANCE))
            if rigid:
                res = np.broadcast_to(np.eye(3), res.shape)
            from ..quat import from_matrix

            dq = dualquat.from_rotation_translation(from_matrix(rot), self.inverse_bind[:, :3, 3])
            c["split"] = (dq, res, rigid)
        return c["split"]

    def _dqs_input(self) -> tuple[np.ndarray, np.ndarray]:
        """Bind positions and normals after the residual (phase 1 of two-phase DQS)."""
        c = self._cache
        if "dqs_input" not in c:
            _, res, rigid = self._bind_split()
            if rigid:
                c["dqs_input"] = (self.positions, self.normals)
            else:
                s = np.einsum("vk,vkab->vab", self.weights, res[self.joints])
                p = np.einsum("vab,vb->va", s, self.positions)
                n = np.linalg.solve(np.swapaxes(s, 1, 2), self.normals[..., None])[..., 0]  # S⁻ᵀ n
                ln = np.linalg.norm(n, axis=1, keepdims=True)
                c["dqs_input"] = (p, np.where(ln > 0, n / np.where(ln > 0, ln, 1), 0.0))
        return c["dqs_input"]

    @property
    def rigid_bind(self) -> bool:
        """True when every inverse bind matrix is rigid (to 1e-9): DQS then needs no first phase."""
        return self._bind_split()[2]

    def dqs_bind_vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """Bind positions and normals as DQS transforms them: after each vertex's blended residual S.

        A GPU DQS shader that takes :meth:`skin_dualquats` as its palette must start from these (they are
        ``positions`` and ``normals`` themselves when :attr:`rigid_bind`).

        Returns
        -------
        positions, normals : (V, 3) float64 ndarrays, read-only
            v̂ = Σ wᵢ S_{jᵢ} v and normalize(Σ wᵢ S_{jᵢ})⁻ᵀ n.

        Examples
        --------
        >>> from quatrig.mesh import limb
        >>> sk, m = limb()
        >>> p, n = m.dqs_bind_vertices()
        >>> m.rigid_bind, p is m.positions
        (True, True)
        """
        p, n = self._dqs_input()
        for a in (p, n):
            if a.flags.writeable:
                a.flags.writeable = False
        return p, n

    @cached_property
    def _affine_bind(self) -> bool:
        """True when every inverse bind matrix has the last row [0 0 0 1] (exactly, as glTF requires)."""
        return bool(np.all(self.inverse_bind[:, 3, :] == np.array([0.0, 0.0, 0.0, 1.0])))

    @cached_property
    def pivots(self) -> np.ndarray:
        """(V,) int64: a slot of each vertex's heaviest joint, the DQS pivot.

        A joint's weight is the sum over the slots that name it (a joint listed twice counts once, with
        both weights), so the pivot does not depend on how influences are split over slots.
        """
        same = self.joints[:, :, None] == self.joints[:, None, :]
        total = np.einsum("vab,vb->va", same, self.weights)
        return np.argmax(total, axis=1).astype(np.int64)

    # ------------------------------------------------------------------ skinning
    def _check_pose(self, world_pose) -> tuple[np.ndarray, np.ndarray]:
        rot, pos = _pose_arrays(world_pose)
        nj = rot.shape[-2]
        if nj < self.n_joints:
            raise QuatrigError(f"the mesh has {self.n_joints} inverse bind matrices but world_pose has {nj} joints "
                               "(is it the mesh's skeleton?)")  # fmt: skip
        return rot, pos

    def _bind_full(self, nj: int) -> np.ndarray:
        if nj == self.n_joints:
            return self.inverse_bind
        out = np.broadcast_to(np.eye(4), (nj, 4, 4)).copy()
        out[: self.n_joints] = self.inverse_bind
        return out

    def skin_matrices(self, world_pose) -> np.ndarray:
        """Skinning matrices X_j = M_j · B_j (world joint matrix times inverse bind).

        Parameters
        ----------
        world_pose : WorldPose
            Rotations (..., J, 4) and positions (..., J, 3) from ``skeleton.fk`` or ``clip.fk(times)``.

        Returns
        -------
        (..., J, 4, 4) float64 ndarray
            Column-vector matrices; joints beyond the mesh's inverse binds use B = I.

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> from quatrig.mesh import body_mesh
        >>> sk = humanoid()
        >>> x = body_mesh(sk).skin_matrices(sk.fk())   # rest pose: identity
        >>> x.shape, bool(np.allclose(x, np.eye(4)))
        ((31, 4, 4), True)
        """
        rows = self._skin_rows(world_pose)
        out = np.empty(rows.shape[:-2] + (4, 4))
        out[..., :3, :] = rows
        out[..., 3, :] = self._bind_full(rows.shape[-3])[:, 3, :]  # [0 0 0 1] · B_j
        return out

    def _skin_rows(self, world_pose) -> np.ndarray:
        """(..., J, 3, 4) rows 0–2 of the skinning matrices, [R_j t_j] · B_j = R_j B_j[:3] + t_j ⊗ B_j[3]."""
        rot, pos = self._check_pose(world_pose)
        bind = self._bind_full(rot.shape[-2])
        rows = np.matmul(to_matrix(rot), bind[:, :3, :])
        if self._affine_bind:
            rows[..., 3] += pos
        else:
            rows += pos[..., None] * bind[:, 3, None, :]
        return rows

    def skin_dualquats(self, world_pose) -> np.ndarray:
        """Unit dual quaternions of the rigid part of the skinning transforms: q̂(M_j) q̂(rigid B_j).

        Where B_j is not rigid (scale, shear), its residual is applied to the bind vertices first
        (see the class notes); this is the transform DQS blends.

        Parameters
        ----------
        world_pose : WorldPose
            Batch (..., J).

        Returns
        -------
        (..., J, 8) float64 ndarray, real part then dual part

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> from quatrig.mesh import body_mesh
        >>> sk = humanoid()
        >>> d = body_mesh(sk).skin_dualquats(sk.fk([sk.rest_rotations] * 2))
        >>> d.shape, bool(np.allclose(np.abs(d[..., 0]), 1))
        ((2, 31, 8), True)
        """
        rot, pos = self._check_pose(world_pose)
        nj = rot.shape[-2]
        bdq, _, _ = self._bind_split()
        if nj > len(bdq):
            bdq = np.concatenate([bdq, dualquat.identity(nj - len(bdq))])
        return dualquat.mul(dualquat.from_rotation_translation(rot, pos), bdq)

    def deform(self, world_pose, method: str = "lbs", normals: bool = False, dtype=np.float64, out=None):
        """World vertex positions (and normals) for a batch of poses.

        LBS: v' = Σ wᵢ X_{jᵢ} v (glTF's formula, the mesh node's transform ignored); normals by the
        blended linear part, renormalized (as three.js).  DQS: v' = DLB(q̂_{jᵢ}, wᵢ) v̂ (Kavan et al.
        2008; signs aligned to each vertex's largest-weight influence; v̂ see the class notes); normals
        rotated by the blend.  The pivot is each vertex's heaviest joint (:attr:`pivots`).

        Parameters
        ----------
        world_pose : WorldPose
            Rotations (..., J, 4), positions (..., J, 3) — ``skeleton.fk(...)`` or ``clip.fk(times)``.
        method : {'lbs', 'dqs'}
        normals : bool
            Also return the deformed unit normals.
        dtype : numpy float dtype
            float64 (default) or float32 (for rendering); the blend is computed in that precision.
        out : ndarray or (ndarray, ndarray), optional
            Preallocated C-contiguous (..., V, 3) array(s) of ``dtype`` (positions, or positions and
            normals when ``normals=True``).

        Returns
        -------
        (..., V, 3) ndarray, or a tuple (positions, normals) of them

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> from quatrig.mesh import body_mesh
        >>> sk = humanoid()
        >>> body = body_mesh(sk)
        >>> bool(np.allclose(body.deform(sk.fk()), body.positions))   # the rest pose is the bind pose
        True
        >>> p, n = body.deform(sk.fk(np.tile(sk.rest_rotations, (4, 1, 1))), "dqs", normals=True, dtype=np.float32)
        >>> p.shape, p.dtype, n.shape
        ((4, 3796, 3), dtype('float32'), (4, 3796, 3))
        """
        from . import _kernels

        if method not in SKINNING_METHODS:
            raise QuatrigError(f"method must be 'lbs' or 'dqs', got {method!r}")
        dtype = np.dtype(dtype)
        if dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
            raise QuatrigError(f"dtype must be float64 or float32, got {dtype}")
        rot, _ = self._check_pose(world_pose)
        if self.joints.max() >= rot.shape[-2]:
            raise QuatrigError(f"the mesh refers to joint {int(self.joints.max())} but world_pose has "
                               f"{rot.shape[-2]} joints")  # fmt: skip
        lead = rot.shape[:-2]
        shape = lead + (self.n_vertices, 3)
        outs = _outputs(out, shape, dtype, normals)
        if method == "lbs":
            x = self._skin_rows(world_pose)
            _kernels.lbs(x.reshape((-1,) + x.shape[-3:]), self.positions, self.normals if normals else None,
                         self.joints, self.weights, outs[0].reshape(-1, self.n_vertices, 3),
                         outs[1].reshape(-1, self.n_vertices, 3) if normals else None)  # fmt: skip
        else:
            q = self.skin_dualquats(world_pose)
            p, n = self._dqs_input()
            _kernels.dqs(q.reshape((-1,) + q.shape[-2:]), p, n if normals else None, self.joints, self.weights,
                         self.pivots, outs[0].reshape(-1, self.n_vertices, 3),
                         outs[1].reshape(-1, self.n_vertices, 3) if normals else None)  # fmt: skip
        return (outs[0], outs[1]) if normals else outs[0]


def _outputs(out, shape: tuple, dtype: np.dtype, normals: bool) -> tuple:
    if out is None:
        return (np.empty(shape, dtype), np.empty(shape, dtype) if normals else None)
    arrays = tuple(out) if isinstance(out, (tuple, list)) else (out,)
    if len(arrays) != (2 if normals else 1):
        raise QuatrigError(f"out must be {'a pair of arrays (positions, normals)' if normals else 'one array'}")
    for a in arrays:
        check_out(a, "out", shape, dtype, QuatrigError)
    return arrays if normals else (arrays[0], None)


def _rigid_inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of rigid 4×4 matrices [R t] → [Rᵀ −Rᵀt]."""
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ab,...b->...a", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out
