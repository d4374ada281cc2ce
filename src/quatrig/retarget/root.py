"""Root motion: split a clip into an in-place clip and a ground trajectory, join them back, align a clip.

The **trajectory** of a clip is, per frame, the hips' position on the ground (x, 0, z) and the figure's
heading: the yaw (about +Y) of its forward direction, measured from +Z (so the humanoid facing +Z has
heading 0; positive headings turn towards +X).  The forward direction is the hips' world rotation change
from the rest pose applied to the rest forward (from the canonical slots; +Z when the figure is not
recognised), flattened onto the ground.

Splitting applies (Y⁻¹, −Y⁻¹g) to the whole figure at each frame — Y the heading's yaw, g the ground
point — so the in-place clip stays over the origin facing +Z (up, down, sway and turns other than yaw
are kept); joining applies (Y, g) and gives the original back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError
from ..quat import conj, from_axis_angle, mul, rotate
from .slots import NotHumanoid, auto_slots

__all__ = ["RootMotion", "trajectory", "split_root", "join_root", "align"]


@dataclass(frozen=True)
class RootMotion:
    """A ground trajectory: per frame a point on the ground and a heading.

    Attributes
    ----------
    times : (F,) ndarray, seconds
    positions : (F, 3) ndarray
        Ground points (x, 0, z) under the hips, clip units.
    headings : (F,) ndarray, radians
        Yaw about +Y from +Z (unwrapped: continuous over full turns).
    """

    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray

    @property
    def rotations(self) -> np.ndarray:
        """(F, 4) yaw quaternions of the headings (w, x, y, z)."""
        return from_axis_angle([0.0, 1.0, 0.0], self.headings)

    def __len__(self) -> int:
        return len(self.times)


def _hips_and_forward(sk):
    try:
        slots = auto_slots(sk)
        hips = sk.index(slots.joint("hips"))
        fwd = slots.body_frame[2]
    except NotHumanoid:
        hips, fwd = sk.roots[0], np.array([0.0, 0.0, 1.0])
    return hips, fwd


def trajectory(clip, *, joint=None) -> RootMotion:
    """The clip's ground trajectory (see the module docstring); ``joint`` overrides the hips."""
    sk = clip.skeleton
    hips, fwd0 = _hips_and_forward(sk)
    if joint is not None:
        hips = sk.index(joint)
    frames = clip if hasattr(clip, "rotations") else clip.to_frames()
    world = sk.fk(frames.rotations, frames.translations)
    rest = sk.fk().rotations[hips]
    fwd = rotate(mul(world.rotations[:, hips], conj(rest)), fwd0)
    flat = np.stack([fwd[:, 0], fwd[:, 2]], axis=1)
    small = np.linalg.norm(flat, axis=1) < 1e-9  # facing straight up or down: keep the previous heading
    heading = np.arctan2(flat[:, 0], flat[:, 1])
    if small.any():
        idx = np.where(~small, np.arange(len(heading)), 0)
        heading = heading[np.maximum.accumulate(idx)]
    heading = np.unwrap(heading)
    pos = world.positions[:, hips].copy()
    pos[:, 1] = 0.0
    return RootMotion(frames.frame_times, pos, heading)


def _transform(frames, yaw, shift_before, shift_after):
    """Apply p ↦ yaw·(p − shift_before) + shift_after to every frame (through the roots)."""
    from ..anim.clip import FrameClip

    sk = frames.skeleton
    rot = frames.rotations.copy()
    trans = frames.translations.copy()
    for r in sk.roots:
        rot[:, r] = mul(yaw, rot[:, r])
        trans[:, r] = rotate(yaw, trans[:, r] - shift_before) + shift_after
    return FrameClip(sk, rot, trans, fps=frames.fps, start=frames.start, name=frames.name,
                     metadata=dict(frames.metadata), interpolation=frames.interpolation)  # fmt: skip


def split_root(clip, *, joint=None):
    """Split a clip into an in-place clip (over the origin, facing +Z) and its :class:`RootMotion`.

    Returns
    -------
    (FrameClip, RootMotion)

    Examples
    --------
    >>> from quatrig.anim import FrameClip
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> tr = np.broadcast_to(sk.offsets, (3, 31, 3)).copy(); tr[:, 0, 0] += [0, 1, 2]   # walks along +X
    >>> clip = FrameClip(sk, np.tile(sk.rest_rotations, (3, 1, 1)), tr)
    >>> still, motion = split_root(clip)
    >>> motion.positions[:, 0].tolist(), still.world_positions()[:, 0, 0].tolist()
    ([0.0, 1.0, 2.0], [0.0, 0.0, 0.0])
    >>> bool(np.allclose(join_root(still, motion).world_positions(), clip.world_positions()))
    True
    """
    frames = clip if hasattr(clip, "rotations") else clip.to_frames()
    motion = trajectory(frames, joint=joint)
    yaw_inv = conj(motion.rotations)[:, None]
    out = _transform(frames, yaw_inv[:, 0], motion.positions, np.zeros(3))
    return out, motion


def join_root(clip, motion: RootMotion):
    """The inverse of :func:`split_root`: put an in-place clip back on a trajectory (same frame count)."""
    frames = clip if hasattr(clip, "rotations") else clip.to_frames()
    if len(motion) != len(frames):
        raise QuatrigError(f"join_root: the clip has {len(frames)} frames, the trajectory {len(motion)}")
    return _transform(frames, motion.rotations, np.zeros(3), motion.positions)


def align(clip, position=(0.0, 0.0), heading: float = 0.0, *, degrees: bool = False, frame: int = 0):
    """Move and turn a clip on the ground so that it starts at ``position`` facing ``heading``.

    Parameters
    ----------
    clip : Clip
    position : (2,) (x, z) or (3,) (x, y, z) array_like
        Where the hips' ground point goes (y is ignored: heights are kept).
    heading : float
        Yaw of the figure's forward from +Z (radians unless ``degrees``); 0 faces +Z.
    frame : int
        The frame that is aligned (default the first).

    Returns
    -------
    FrameClip

    Examples
    --------
    >>> from quatrig.anim import demos
    >>> out = align(demos.wave(10), position=(2.0, -1.0), heading=90, degrees=True)
    >>> m = trajectory(out)
    >>> m.positions[0].round(9).tolist(), round(float(np.degrees(m.headings[0])), 9)
    ([2.0, 0.0, -1.0], 90.0)
    """
    frames = clip if hasattr(clip, "rotations") else clip.to_frames()
    p = np.asarray(position, dtype=np.float64).reshape(-1)
    if p.shape == (2,):
        p = np.array([p[0], 0.0, p[1]])
    elif p.shape == (3,):
        p = np.array([p[0], 0.0, p[2]])
    else:
        raise QuatrigError(f"align: position must be (x, z) or (x, y, z), got shape {p.shape}")
    h = float(np.radians(heading) if degrees else heading)
    motion = trajectory(frames)
    f = int(frame)
    if not -len(frames) <= f < len(frames):
        raise QuatrigError(f"align: frame {f} is outside 0..{len(frames) - 1}")
    turn = from_axis_angle([0.0, 1.0, 0.0], h - motion.headings[f])
    return _transform(frames, turn, motion.positions[f], p)
