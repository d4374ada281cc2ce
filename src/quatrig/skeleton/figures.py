"""Built-in figures: a humanoid in metres, Y up, facing +Z (its left is +X)."""

from __future__ import annotations

import numpy as np

from .skeleton import Skeleton

__all__ = ["humanoid", "HUMANOID_JOINTS"]

# (name, parent, offset from parent in metres); T-pose, arms along ±X
_HUMANOID = [
    ("Hips", None, (0.0, 0.95, 0.0)),
    ("Spine", "Hips", (0.0, 0.10, 0.0)),
    ("Spine1", "Spine", (0.0, 0.12, 0.0)),
    ("Chest", "Spine1", (0.0, 0.12, 0.0)),
    ("Neck", "Chest", (0.0, 0.14, 0.0)),
    ("Head", "Neck", (0.0, 0.10, 0.01)),
    ("Head_End", "Head", (0.0, 0.19, 0.0)),
]
for side, sx in (("Left", 1.0), ("Right", -1.0)):
    _HUMANOID += [
        (f"{side}Shoulder", "Chest", (sx * 0.03, 0.10, 0.0)),
        (f"{side}UpperArm", f"{side}Shoulder", (sx * 0.15, 0.0, 0.0)),
        (f"{side}LowerArm", f"{side}UpperArm", (sx * 0.28, 0.0, 0.0)),
        (f"{side}Hand", f"{side}LowerArm", (sx * 0.25, 0.0, 0.0)),
        (f"{side}Hand_End", f"{side}Hand", (sx * 0.09, 0.0, 0.0)),
        (f"{side}Thumb", f"{side}Hand", (sx * 0.02, 0.0, 0.03)),
        (f"{side}Thumb_End", f"{side}Thumb", (sx * 0.03, 0.0, 0.03)),
    ]
for side, sx in (("Left", 1.0), ("Right", -1.0)):
    _HUMANOID += [
        (f"{side}UpperLeg", "Hips", (sx * 0.09, -0.05, 0.0)),
        (f"{side}LowerLeg", f"{side}UpperLeg", (0.0, -0.42, 0.0)),
        (f"{side}Foot", f"{side}LowerLeg", (0.0, -0.41, 0.0)),
        (f"{side}Toe", f"{side}Foot", (0.0, -0.06, 0.12)),
        (f"{side}Toe_End", f"{side}Toe", (0.0, 0.0, 0.06)),
    ]

#: Joint names of :func:`humanoid`, in stored order.
HUMANOID_JOINTS: tuple[str, ...] = tuple(n for n, _, _ in _HUMANOID)


def humanoid() -> Skeleton:
    """A 31-joint humanoid (End Sites included), 1.72 m tall, in a T-pose.

    Named bones: Hips, Spine, Spine1, Chest, Neck, Head, Left/Right Shoulder,
    UpperArm, LowerArm, Hand, Thumb, UpperLeg, LowerLeg, Foot, Toe, and End Sites
    ``*_End``.  Metres, Y up, facing +Z; the figure's left is +X.  ``.limits`` holds human
    ranges of motion (:func:`quatrig.ik.human_limits`: knees and elbows are hinges).

    Examples
    --------
    >>> sk = humanoid()
    >>> len(sk), sk.names[:3]
    (31, ('Hips', 'Spine', 'Spine1'))
    >>> round(float(sk.world_positions()[:, 1].max()), 2)
    1.72
    >>> sk.limits["LeftLowerArm"].kind     # human joint limits (quatrig.ik.human)
    'hinge'
    """
    index = {n: k for k, (n, _, _) in enumerate(_HUMANOID)}
    names = [n for n, _, _ in _HUMANOID]
    parents = [-1 if p is None else index[p] for _, p, _ in _HUMANOID]
    offsets = np.array([o for _, _, o in _HUMANOID], dtype=np.float64)
    ends = [n.endswith("_End") for n in names]
    sk = Skeleton(names, parents, offsets, end_sites=ends)
    if "limits" not in _CACHE:
        from ..ik.human import human_limits  # lazy: ik sits above skeleton

        _CACHE["limits"] = human_limits(sk)  # immutable (read-only arrays): shared by every humanoid()
    return sk.replace(limits=_CACHE["limits"])


_CACHE: dict = {}
