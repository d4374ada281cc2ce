"""A naive, seed-style pure-Python implementation: the baseline quatrig replaces.

Written the way the seed paper (Forootaninia 2016, "Using Quaternions for Skeleton
Animation") describes its C++ code: a ``myQuaternion`` class with
``quaternionProduct``, ``rotateVector`` and ``normalizeQuat``, bones holding a
position, a direction ``v_base``, a length, a quaternion and their children, and
forward kinematics done recursively down the tree, one frame and one bone at a
time, normalizing "throughout the process".  Python floats, no numpy in the hot
path: this is what a straightforward port of the seed costs.

Used by ``bench_core.py`` (on few elements, scaled) and importable on its own.
"""

from __future__ import annotations

import math

__all__ = ["myQuaternion", "Bone", "build_bones", "fk_recursive", "fk_frames", "slerp", "to_matrix"]


class myQuaternion:  # noqa: N801 - the seed's name
    """A quaternion w + xi + yj + zk (scalar first), one at a time."""

    __slots__ = ("w", "x", "y", "z")

    def __init__(self, w: float = 1.0, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        self.w, self.x, self.y, self.z = w, x, y, z

    @classmethod
    def fromAxisAngle(cls, axis, theta: float) -> myQuaternion:  # noqa: N802
        """q = cos(θ/2) + (u_x i + u_y j + u_z k) sin(θ/2), the seed's equation (1)."""
        ux, uy, uz = axis
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        s = math.sin(theta / 2) / n
        return cls(math.cos(theta / 2), ux * s, uy * s, uz * s)

    def quaternionProduct(self, o: myQuaternion) -> myQuaternion:  # noqa: N802
        """Hamilton product self · o."""
        return myQuaternion(
            self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        )

    def inverse(self) -> myQuaternion:
        """The seed's q⁻¹: negate the imaginary part (unit quaternions), equation (3)."""
        return myQuaternion(self.w, -self.x, -self.y, -self.z)

    def rotateVector(self, v) -> list[float]:  # noqa: N802
        """p' = q p q⁻¹ with p = (0, v), the seed's equation (2), by two quaternion products."""
        p = myQuaternion(0.0, v[0], v[1], v[2])
        r = self.quaternionProduct(p).quaternionProduct(self.inverse())
        return [r.x, r.y, r.z]

    def normalizeQuat(self) -> myQuaternion:  # noqa: N802
        n = math.sqrt(self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z)
        return myQuaternion(self.w / n, self.x / n, self.y / n, self.z / n)

    def toMatrix(self) -> list[list[float]]:  # noqa: N802
        w, x, y, z = self.w, self.x, self.y, self.z
        return [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]


class Bone:
    """The seed's bone record: start position, direction v_base, length, quaternion, parent and children."""

    __slots__ = ("id", "parentId", "children", "v_base", "len", "q", "pos")

    def __init__(self, id: int, parentId: int, v_base, length: float) -> None:  # noqa: A002, N803
        self.id = id
        self.parentId = parentId
        self.children: list[int] = []
        self.v_base = list(v_base)
        self.len = length
        self.q = myQuaternion()
        self.pos = [0.0, 0.0, 0.0]


def build_bones(parents, offsets) -> list[Bone]:
    """Bones from a parent list and per-joint offsets (offset = v_base · len)."""
    bones = []
    for j, (p, off) in enumerate(zip(parents, offsets, strict=True)):
        length = math.sqrt(sum(float(c) * float(c) for c in off))
        v = [float(c) / length for c in off] if length > 0 else [0.0, 0.0, 0.0]
        bones.append(Bone(j, int(p), v, length))
    for b in bones:
        if b.parentId >= 0:
            bones[b.parentId].children.append(b.id)
    return bones


def fk_recursive(bones: list[Bone], local: list[myQuaternion], j: int, parent_q: myQuaternion, parent_pos) -> None:
    """The seed's recursion: accumulate rotations down the tree, rotate v_base, accumulate positions."""
    b = bones[j]
    offset = parent_q.rotateVector([c * b.len for c in b.v_base])
    b.pos = [parent_pos[0] + offset[0], parent_pos[1] + offset[1], parent_pos[2] + offset[2]]
    b.q = parent_q.quaternionProduct(local[j]).normalizeQuat()
    for c in b.children:
        fk_recursive(bones, local, c, b.q, b.pos)


def fk_frames(bones: list[Bone], frames) -> tuple[list, list]:
    """FK of every frame: ``frames`` is a list (F) of lists (J) of myQuaternion local rotations.

    Returns per-frame lists of world quaternions and world positions (roots at their offset).
    """
    world_q, world_p = [], []
    for local in frames:
        for b in bones:
            if b.parentId < 0:
                fk_recursive(bones, local, b.id, myQuaternion(), [0.0, 0.0, 0.0])
        world_q.append([b.q for b in bones])
        world_p.append([b.pos for b in bones])
    return world_q, world_p


def slerp(a: myQuaternion, b: myQuaternion, t: float) -> myQuaternion:
    """Shortest-arc slerp, textbook form (acos of the dot product)."""
    d = a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z
    if d < 0:
        b, d = myQuaternion(-b.w, -b.x, -b.y, -b.z), -d
    if d > 0.9995:
        wa, wb = 1 - t, t
    else:
        th = math.acos(d)
        s = math.sin(th)
        wa, wb = math.sin((1 - t) * th) / s, math.sin(t * th) / s
    r = myQuaternion(wa * a.w + wb * b.w, wa * a.x + wb * b.x, wa * a.y + wb * b.y, wa * a.z + wb * b.z)
    return r.normalizeQuat()


def to_matrix(q: myQuaternion) -> list[list[float]]:
    return q.toMatrix()
