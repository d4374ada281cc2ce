"""Small motions made by quatrig itself for the web tests (no third-party files needed)."""

from __future__ import annotations

import numpy as np

from quatrig import FrameClip, quat
from quatrig.anim.demos import wave


def travelling_wave(seconds: float = 2.0, fps: float = 30.0, speed: float = 0.4) -> FrameClip:
    """quatrig's wave demo, its first ``seconds``, the hips moving along +X at ``speed`` units/s."""
    base = wave(fps)
    n = int(round(seconds * fps)) + 1
    sk = base.skeleton
    trans = np.tile(sk.offsets, (n, 1, 1)).astype(np.float64)
    t = np.arange(n) / fps
    trans[:, 0, 0] += speed * t
    return FrameClip(sk, base.rotations[:n], trans, fps=fps, name="travel")


def two_animations() -> list[FrameClip]:
    """Two clips on one skeleton: the wave and the wave with the spine bent forward 60°."""
    a = travelling_wave(speed=0.0)
    rot = a.rotations.copy()
    spine = next(j for j, n in enumerate(a.skeleton.names) if "spine" in n.lower() or "chest" in n.lower())
    bend = quat.from_axis_angle([1.0, 0.0, 0.0], np.radians(60.0))
    rot[:, spine] = quat.mul(bend, rot[:, spine])
    b = FrameClip(a.skeleton, rot, a.translations, fps=a.fps, name="bow")
    return [FrameClip(a.skeleton, a.rotations, a.translations, fps=a.fps, name="wave"), b]


def twisted_cylinder(degrees: float = 150.0, radius: float = 0.15, sides: int = 32, rings: int = 41):
    """A two-bone cylinder (y from 0 to 2, joint at y = 1) and a clip twisting its upper bone about Y.

    Weights blend from the lower to the upper bone between y = 0.6 and 1.4 (smoothstep), so under LBS the
    cross-section at the joint shrinks by cos(twist / 2) while DQS keeps it.
    """
    from quatrig import Skeleton
    from quatrig.mesh import SkinnedMesh

    sk = Skeleton(["root", "upper", "tip"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]],
                  end_sites=[False, False, True])  # fmt: skip
    y = np.linspace(0.0, 2.0, rings)
    a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    pos = np.stack(np.broadcast_arrays(radius * np.cos(a)[None, :], y[:, None], radius * np.sin(a)[None, :]), -1)
    nrm = np.stack(np.broadcast_arrays(np.cos(a)[None, :], 0 * y[:, None], np.sin(a)[None, :]), -1)
    s = np.clip((y - 0.6) / 0.8, 0, 1)
    w = (s * s * (3 - 2 * s))[:, None].repeat(sides, 1).reshape(-1)
    tri = []
    for r in range(rings - 1):
        for k in range(sides):
            i0, i1 = r * sides + k, r * sides + (k + 1) % sides
            tri += [[i0, i1 + sides, i1], [i0, i0 + sides, i1 + sides]]
    joints = np.zeros((rings * sides, 4), np.int64)
    joints[:, 1] = 1
    weights = np.zeros((rings * sides, 4))
    weights[:, 0], weights[:, 1] = 1 - w, w
    mesh = SkinnedMesh.from_bind_pose(pos.reshape(-1, 3), nrm.reshape(-1, 3), np.array(tri), joints, weights, sk.fk())
    rot = np.tile(sk.rest_rotations, (2, 1, 1))
    rot[:, 1] = quat.from_axis_angle([0.0, 1.0, 0.0], np.radians(degrees))
    return FrameClip(sk, rot, fps=1.0, name="twist"), mesh
