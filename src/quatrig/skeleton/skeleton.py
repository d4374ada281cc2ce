"""The Skeleton: a tree (or forest) of joints with rest offsets, and its kinematics."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from .. import _kernels
from ..errors import SkeletonError

__all__ = ["Skeleton", "Pose", "WorldPose"]


class Pose(NamedTuple):
    """Local joint transforms of a batch of poses, what :meth:`Skeleton.fk` takes.

    Attributes
    ----------
    rotations : (..., J, 4) ndarray, (w, x, y, z)
        Local rotation of each joint relative to its parent.
    translations : (..., J, 3) ndarray
        Local translation of each joint (its offset from the parent joint).
    """

    rotations: np.ndarray
    translations: np.ndarray


class WorldPose(NamedTuple):
    """World transforms from :meth:`Skeleton.fk`.

    Attributes
    ----------
    rotations : (..., J, 4) ndarray, (w, x, y, z)
    positions : (..., J, 3) ndarray
    """

    rotations: np.ndarray
    positions: np.ndarray


def _topological_order(parents: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Stable parents-before-children order; raises on cycles (iterative, no recursion)."""
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    roots = []
    for j, p in enumerate(parents):
        if p < 0:
            roots.append(j)
        else:
            children[p].append(j)
    order = []
    stack = list(reversed(roots))
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    if len(order) != n:
        seen = np.zeros(n, dtype=bool)
        seen[order] = True
        bad = int(np.flatnonzero(~seen)[0])
        raise SkeletonError(f"joint {names[bad]!r} (index {bad}) is part of a cycle: it never reaches a root")
    order_arr = np.asarray(order, dtype=np.int64)
    # keep the input order whenever it is already parents-before-children
    if np.all(parents < np.arange(n)):
        return np.arange(n)
    return order_arr


class Skeleton:
    """An immutable tree (or forest) of joints, stored parents before children.

    Parameters
    ----------
    names : sequence of str, (J,)
        Unique joint names.
    parents : sequence of int, (J,)
        Parent index of each joint, -1 for a root (several roots allowed).
        Any order is accepted; joints are reordered (stably) so that parents
        come first, and :attr:`input_order` maps back.
    offsets : (J, 3) array_like
        Rest translation of each joint from its parent (from the origin for roots).
    rest_rotations : (J, 4) array_like, (w, x, y, z), optional
        Rest local rotation of each joint (identity by default, as in BVH;
        glTF nodes carry one).
    end_sites : (J,) array_like of bool, optional
        Joints that are BVH End Sites (leaf markers with no channels).
    limits : quatrig.ik.Limits, optional
        Joint limits (kept as given; None when unset).  Not part of equality.

    Examples
    --------
    >>> sk = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], [[0, 1, 0], [0, -0.5, 0], [0, -0.5, 0]])
    >>> sk.fk(None).positions.round(12).tolist()
    [[0.0, 1.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0]]
    """

    __slots__ = ("names", "parents", "offsets", "rest_rotations", "end_sites", "input_order", "_index", "_levels",
                 "_children", "limits")  # fmt: skip

    def __init__(
        self,
        names: Iterable[str],
        parents: Iterable[int],
        offsets,
        rest_rotations=None,
        end_sites=None,
        limits=None,
    ) -> None:
        names = [str(n) for n in names]
        parents = np.asarray(list(parents) if not isinstance(parents, np.ndarray) else parents)
        n = len(names)
        if parents.shape != (n,) or (n and not np.issubdtype(parents.dtype, np.integer)):
            raise SkeletonError(f"expected parents as {n} integers (one per name), got shape {parents.shape}")
        parents = parents.astype(np.int64)
        try:
            offsets = np.asarray(offsets, dtype=np.float64)
        except (TypeError, ValueError):
            raise SkeletonError("expected offsets as numbers of shape (J, 3)") from None
        if offsets.shape != (n, 3):
            raise SkeletonError(f"expected offsets of shape ({n}, 3), got {offsets.shape}")
        if not np.all(np.isfinite(offsets)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(offsets), axis=1))[0])
            raise SkeletonError(f"offset of joint {names[bad]!r} contains NaN or infinity")
        seen: dict[str, int] = {}
        for j, name in enumerate(names):
            if name in seen:
                raise SkeletonError(f"duplicate joint name {name!r} (joints {seen[name]} and {j})")
            seen[name] = j
        for j, p in enumerate(parents):
            if p < -1 or p >= n:
                raise SkeletonError(f"joint {names[j]!r} has parent index {p}, outside -1..{n - 1}")
            if p == j:
                raise SkeletonError(f"joint {names[j]!r} is its own parent")
        if rest_rotations is None:
            rest = np.zeros((n, 4))
            rest[:, 0] = 1
        else:
            rest = np.asarray(rest_rotations, dtype=np.float64)
            if rest.shape != (n, 4):
                raise SkeletonError(f"expected rest_rotations of shape ({n}, 4), got {rest.shape}")
            nr = np.linalg.norm(rest, axis=1)
            if not np.all(np.isfinite(rest)) or np.any(nr == 0):
                raise SkeletonError("rest_rotations must be finite, non-zero quaternions")
            rest = rest / nr[:, None]
        ends = np.zeros(n, dtype=bool) if end_sites is None else np.asarray(end_sites, dtype=bool)
        if ends.shape != (n,):
            raise SkeletonError(f"expected end_sites of shape ({n},), got {ends.shape}")

        order = _topological_order(parents, names)
        if not np.array_equal(order, np.arange(n)):
            new_index = np.empty(n, dtype=np.int64)
            new_index[order] = np.arange(n)
            old_parents = parents[order]
            parents = np.where(old_parents < 0, -1, new_index[np.maximum(old_parents, 0)])
            names = [names[i] for i in order]
            offsets, rest, ends = offsets[order], rest[order], ends[order]
        self.names: tuple[str, ...] = tuple(names)
        self.parents: np.ndarray = parents
        self.offsets: np.ndarray = offsets
        self.rest_rotations: np.ndarray = rest
        self.end_sites: np.ndarray = ends
        self.input_order: np.ndarray = order
        for a in (self.parents, self.offsets, self.rest_rotations, self.end_sites, self.input_order):
            a.flags.writeable = False
        if limits is not None and tuple(getattr(limits, "names", ())) != self.names:
            raise SkeletonError("limits were made for another skeleton (joint names differ); rebuild them for this one")
        self.limits = limits
        self._index = {name: j for j, name in enumerate(self.names)}
        self._levels: list[np.ndarray] | None = None
        self._children: list[list[int]] | None = None

    # ------------------------------------------------------------------ basic queries
    def __len__(self) -> int:
        return len(self.names)

    @property
    def n_joints(self) -> int:
        """Number of joints J (End Sites included)."""
        return len(self.names)

    def index(self, joint: str | int) -> int:
        """Index of a joint given by name (or an index, checked)."""
        if isinstance(joint, (int, np.integer)):
            j = int(joint)
            if not -len(self) <= j < len(self):
                raise SkeletonError(f"joint index {j} is outside 0..{len(self) - 1}")
            return j % len(self)
        try:
            return self._index[joint]
        except KeyError:
            close = [n for n in self.names if joint.lower() in n.lower()][:5]
            hint = f"; similar: {', '.join(close)}" if close else ""
            raise SkeletonError(f"no joint named {joint!r} in this skeleton of {len(self)} joints{hint}") from None

    def children(self, joint: str | int) -> list[int]:
        """Indices of the direct children of a joint."""
        j = self.index(joint)
        if self._children is None:
            ch: list[list[int]] = [[] for _ in range(len(self))]
            for k, p in enumerate(self.parents):
                if p >= 0:
                    ch[p].append(k)
            self._children = ch
        return list(self._children[j])

    @property
    def roots(self) -> list[int]:
        """Indices of the root joints."""
        return [int(j) for j in np.flatnonzero(self.parents < 0)]

    @property
    def leaves(self) -> list[int]:
        """Indices of joints without children."""
        has_child = np.zeros(len(self), dtype=bool)
        has_child[self.parents[self.parents >= 0]] = True
        return [int(j) for j in np.flatnonzero(~has_child)]

    @property
    def depth(self) -> np.ndarray:
        """(J,) int array: 0 for roots, parent's depth + 1 otherwise."""
        d = np.zeros(len(self), dtype=np.int64)
        for j, p in enumerate(self.parents):
            if p >= 0:
                d[j] = d[p] + 1
        return d

    def ancestors(self, joint: str | int) -> list[int]:
        """The joint's parent, grandparent, … up to its root."""
        j = self.index(joint)
        out = []
        while self.parents[j] >= 0:
            j = int(self.parents[j])
            out.append(j)
        return out

    def chain(self, a: str | int, b: str | int) -> list[int]:
        """Joints on the path from a to b, both included (through their common ancestor).

        Raises
        ------
        SkeletonError
            If a and b are in different trees of a forest.
        """
        ia, ib = self.index(a), self.index(b)
        up_a = [ia] + self.ancestors(ia)
        up_b = [ib] + self.ancestors(ib)
        set_b = {j: k for k, j in enumerate(up_b)}
        for k, j in enumerate(up_a):
            if j in set_b:
                return up_a[: k + 1] + list(reversed(up_b[: set_b[j]]))
        raise SkeletonError(f"joints {self.names[ia]!r} and {self.names[ib]!r} are in different trees")

    def subtree(self, joint: str | int) -> list[int]:
        """The joint and all its descendants, in stored (parents-first) order."""
        j = self.index(joint)
        inside = np.zeros(len(self), dtype=bool)
        inside[j] = True
        for k in range(j + 1, len(self)):
            p = self.parents[k]
            if p >= 0 and inside[p]:
                inside[k] = True
        return [int(k) for k in np.flatnonzero(inside)]

    @property
    def levels(self) -> list[np.ndarray]:
        """Joint indices grouped by depth, roots first (used by the numpy FK path)."""
        if self._levels is None:
            d = self.depth
            self._levels = [np.flatnonzero(d == k) for k in range(int(d.max()) + 1 if len(d) else 0)]
        return self._levels

    def bone_lengths(self) -> np.ndarray:
        """(J,) length of each joint's rest offset."""
        return np.linalg.norm(self.offsets, axis=1)

    # ------------------------------------------------------------------ display
    def tree(self) -> str:
        """A printable tree, one joint a line (iterative: deep chains are fine)."""
        lines = []
        ch = [self.children(j) for j in range(len(self))]
        stack: list[tuple[int, str, bool, bool]] = [(r, "", True, True) for r in reversed(self.roots)]
        while stack:
            j, prefix, last, is_root = stack.pop()
            mark = "" if is_root else ("└─ " if last else "├─ ")
            end = " (end site)" if self.end_sites[j] else ""
            off = ", ".join(f"{v:.4g}" for v in self.offsets[j])
            lines.append(f"{prefix}{mark}{self.names[j]}  [{off}]{end}")
            child_prefix = prefix if is_root else prefix + ("   " if last else "│  ")
            kids = ch[j]
            for k, c in enumerate(reversed(kids)):
                stack.append((c, child_prefix, k == 0, False))
        return "\n".join(lines)

    def __str__(self) -> str:
        return f"Skeleton with {len(self)} joints\n" + self.tree()

    def __repr__(self) -> str:
        return f"Skeleton(n_joints={len(self)}, roots={[self.names[r] for r in self.roots]})"

    def __eq__(self, other) -> bool:
        if not isinstance(other, Skeleton):
            return NotImplemented
        return (
            self.names == other.names
            and np.array_equal(self.parents, other.parents)
            and np.allclose(self.offsets, other.offsets)
            and np.allclose(self.rest_rotations, other.rest_rotations)
            and np.array_equal(self.end_sites, other.end_sites)
        )

    __hash__ = object.__hash__

    def replace(self, **changes) -> Skeleton:
        """A new skeleton with some of names, parents, offsets, rest_rotations, end_sites, limits changed.

        Limits are kept when the names, parents and rest rotations stay the same, else dropped (unless given)."""
        args = dict(
            names=self.names,
            parents=self.parents,
            offsets=self.offsets,
            rest_rotations=self.rest_rotations,
            end_sites=self.end_sites,
        )
        args.update(changes)
        if "limits" not in changes:
            same = (
                tuple(str(n) for n in args["names"]) == self.names
                and np.array_equal(args["parents"], self.parents)
                and np.array_equal(args["rest_rotations"], self.rest_rotations)
            )
            args["limits"] = self.limits if same else None
        return Skeleton(**args)

    # ------------------------------------------------------------------ poses
    def rest_pose(self, shape: tuple[int, ...] = ()) -> Pose:
        """The rest pose (rest rotations, rest offsets) broadcast to ``shape + (J, ·)``."""
        return Pose(
            np.broadcast_to(self.rest_rotations, tuple(shape) + (len(self), 4)).copy(),
            np.broadcast_to(self.offsets, tuple(shape) + (len(self), 3)).copy(),
        )

    def _check_pose(self, rotations, translations):
        if isinstance(rotations, tuple) and translations is None and len(rotations) == 2:
            rotations, translations = rotations
        nj = len(self)
        if rotations is None:
            rotations = self.rest_rotations
        try:
            rot = np.asarray(rotations, dtype=np.float64)
        except (TypeError, ValueError):
            raise SkeletonError("expected rotations as numbers of shape (..., J, 4)") from None
        if rot.ndim < 2 or rot.shape[-2:] != (nj, 4):
            raise SkeletonError(f"expected rotations of shape (..., {nj}, 4) for {nj} joints, got {rot.shape}")
        if translations is None:
            trans = self.offsets
        else:
            try:
                trans = np.asarray(translations, dtype=np.float64)
            except (TypeError, ValueError):
                raise SkeletonError("expected translations as numbers of shape (..., J, 3)") from None
            if trans.ndim < 2 or trans.shape[-2:] != (nj, 3):
                raise SkeletonError(f"expected translations of shape (..., {nj}, 3) for {nj} joints, got {trans.shape}")
        lead = np.broadcast_shapes(rot.shape[:-2], trans.shape[:-2])
        return rot, trans, lead

    def fk(self, rotations=None, translations=None, *, out: WorldPose | None = None) -> WorldPose:
        """Forward kinematics: world rotations and positions of every joint.

        R_j = R_parent · r_j,  p_j = p_parent + R_parent t_j  (roots: R = r, p = t),
        one forward loop over joints in parents-first order, vectorized over poses.

        Parameters
        ----------
        rotations : (..., J, 4) array_like, (w, x, y, z), unit, or a :class:`Pose`
            Local rotations; None gives the rest rotations.
        translations : (..., J, 3) array_like, optional
            Local translations; None gives the rest offsets.  A root translation
            moves the figure.
        out : WorldPose of preallocated (N..., J, 4) and (N..., J, 3) arrays, optional
            Written in place; nothing else is allocated for contiguous input.

        Returns
        -------
        WorldPose
            ``rotations`` (..., J, 4) and ``positions`` (..., J, 3).

        Examples
        --------
        >>> sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 0, 0]])
        >>> z90 = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
        >>> sk.fk([z90, [1, 0, 0, 0]]).positions.round(12)
        array([[0., 0., 0.],
               [0., 1., 0.]])
        >>> sk.fk([[[1, 0, 0, 0]] * 2, [z90, [1, 0, 0, 0]]]).positions.shape
        (2, 2, 3)
        """
        if isinstance(rotations, Pose):
            rotations, translations = rotations.rotations, rotations.translations
        rot, trans, lead = self._check_pose(rotations, translations)
        nj = len(self)
        if out is None:
            # broadcast inputs (the default rest offsets, one pose for many frames) are not copied
            return WorldPose(*_kernels.fk(self.parents, self.levels, rot, trans))
        try:
            out_rot, out_pos = out
        except (TypeError, ValueError):
            raise SkeletonError("expected out as a WorldPose of two arrays (rotations, positions)") from None
        for name, arr, shape in (("rotations", out_rot, lead + (nj, 4)), ("positions", out_pos, lead + (nj, 3))):
            if not isinstance(arr, np.ndarray) or arr.shape != shape:
                found = f"shape {arr.shape}" if isinstance(arr, np.ndarray) else type(arr).__name__
                raise SkeletonError(f"expected out.{name} as an array of shape {shape}, got {found}")
            if not arr.flags.writeable or arr.dtype.kind != "f":
                state = "writable" if arr.flags.writeable else "read-only"
                raise SkeletonError(f"expected out.{name} as a writable float array, got a {state} {arr.dtype} one")
        _kernels.fk(self.parents, self.levels, rot, trans, out_rot, out_pos)
        return out

    def world_positions(self, rotations=None, translations=None) -> np.ndarray:
        """(..., J, 3) world joint positions; see :meth:`fk`."""
        return self.fk(rotations, translations).positions

    def inverse_fk(self, world_rotations, world_positions=None) -> Pose:
        """World → local: the local pose whose FK gives these world transforms.

        r_j = R_parent⁻¹ R_j,  t_j = R_parent⁻¹ (p_j - p_parent).

        Parameters
        ----------
        world_rotations : (..., J, 4) array_like, (w, x, y, z), unit
        world_positions : (..., J, 3) array_like, optional
            If None, local translations are the rest offsets.

        Returns
        -------
        Pose
            Local ``rotations`` (..., J, 4) and ``translations`` (..., J, 3).
        """
        from ..quat import conj, mul, rotate

        wr = np.asarray(world_rotations, dtype=np.float64)
        nj = len(self)
        if wr.ndim < 2 or wr.shape[-2:] != (nj, 4):
            raise SkeletonError(f"expected world_rotations of shape (..., {nj}, 4), got {wr.shape}")
        p = np.maximum(self.parents, 0)
        is_root = self.parents < 0
        parent_rot = np.where(is_root[:, None], np.array([1.0, 0, 0, 0]), wr[..., p, :])
        pinv = conj(parent_rot)
        local_rot = mul(pinv, wr)
        if world_positions is None:
            local_t = np.broadcast_to(self.offsets, wr.shape[:-1] + (3,)).copy()
        else:
            wp = np.asarray(world_positions, dtype=np.float64)
            if wp.shape[-2:] != (nj, 3):
                raise SkeletonError(f"expected world_positions of shape (..., {nj}, 3), got {wp.shape}")
            parent_pos = np.where(is_root[:, None], 0.0, wp[..., p, :])
            local_t = rotate(pinv, wp - parent_pos)
        return Pose(local_rot, local_t)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_bones(cls, bones: Sequence[dict]) -> Skeleton:
        """Build a skeleton the seed's way: bones with a direction and a length.

        Each bone is a dict with ``name``, ``parent`` (a bone name, or None for a
        root), ``direction`` (the seed's ``v_base``, any non-zero length),
        ``length``, and optionally ``start`` (a root's start position; default
        origin) and ``attach`` (``"end"``, default: the bone starts where its
        parent bone ends, as in the seed; ``"start"``: at the parent's start).

        Each bone becomes a joint at its start; a bone without child bones gets
        an End Site joint ``<name>_End`` at its tip, so every bone is drawn.

        Examples
        --------
        >>> sk = Skeleton.from_bones([
        ...     {"name": "upper", "parent": None, "direction": [0, -1, 0], "length": 0.3},
        ...     {"name": "lower", "parent": "upper", "direction": [0, -1, 0], "length": 0.25},
        ... ])
        >>> sk.names
        ('upper', 'lower', 'lower_End')
        >>> sk.world_positions().round(12)[:, 1].tolist()
        [0.0, -0.3, -0.55]
        """
        by_name: dict[str, dict] = {}
        for k, b in enumerate(bones):
            if not isinstance(b, dict) or "name" not in b:
                raise SkeletonError(f"bone {k} must be a dict with at least 'name', 'direction' and 'length'")
            if b["name"] in by_name:
                raise SkeletonError(f"duplicate bone name {b['name']!r}")
            by_name[b["name"]] = b
        vec: dict[str, np.ndarray] = {}
        for name, b in by_name.items():
            try:
                d = np.asarray(b.get("direction"), dtype=np.float64)
                length = float(b.get("length"))
            except (TypeError, ValueError):
                raise SkeletonError(f"bone {name!r} needs a numeric 'direction' (3 numbers) and 'length'") from None
            if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
                raise SkeletonError(f"bone {name!r}: direction must be 3 finite numbers, not all zero")
            if not np.isfinite(length) or length < 0:
                raise SkeletonError(f"bone {name!r}: length must be a finite number ≥ 0, got {length}")
            vec[name] = d / np.linalg.norm(d) * length
        names, parents, offsets = [], [], []
        index: dict[str, int] = {}
        pending = list(by_name)
        # place bones once their parent is placed (iterative; detects unknown parents and cycles)
        progress = True
        while pending and progress:
            progress = False
            rest = []
            for name in pending:
                b = by_name[name]
                parent = b.get("parent")
                if parent is not None and parent not in by_name:
                    raise SkeletonError(f"bone {name!r} names parent {parent!r}, which is not a bone")
                if parent is not None and parent not in index:
                    rest.append(name)
                    continue
                if parent is None:
                    start = b.get("start", (0.0, 0.0, 0.0))
                    off = np.asarray(start, dtype=np.float64)
                    if off.shape != (3,) or not np.all(np.isfinite(off)):
                        raise SkeletonError(f"bone {name!r}: start must be 3 finite numbers")
                    parents.append(-1)
                else:
                    attach = b.get("attach", "end")
                    if attach not in ("end", "start"):
                        raise SkeletonError(f"bone {name!r}: attach must be 'end' or 'start', got {attach!r}")
                    off = vec[parent] if attach == "end" else np.zeros(3)
                    parents.append(index[parent])
                index[name] = len(names)
                names.append(name)
                offsets.append(off)
                progress = True
            pending = rest
        if pending:
            raise SkeletonError(f"bones {pending[:3]} form a cycle of parents")
        has_child = {by_name[n].get("parent") for n in by_name if by_name[n].get("attach", "end") == "end"}
        ends = [False] * len(names)
        for name in list(names):
            if name not in has_child:
                end_name = name + "_End"
                while end_name in index:
                    end_name += "_"
                index[end_name] = len(names)
                names.append(end_name)
                parents.append(index[name])
                offsets.append(vec[name])
                ends.append(True)
        return cls(names, parents, np.array(offsets), end_sites=ends)
