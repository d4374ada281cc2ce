"""The gimbal-lock demo: one limb, two ways from the same orientation A to the same orientation B.

Left, the three Euler angles (order 'ZXY', as BVH files store them) are interpolated linearly;
right, the quaternions are slerped.  With the middle angle near 90° the two outer axes almost line
up (gimbal lock): A and B are only ~32° apart, yet the Euler path swings the limb's tip around a long
detour while slerp takes the shortest arc.  Both tips leave a trace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anim import FrameClip
from ..quat import angle, from_euler, slerp, to_euler
from ..skeleton import Skeleton

__all__ = ["GimbalDemo", "gimbal_demo", "gimbal_scene", "EULER_A", "EULER_B", "ORDER"]

#: Euler order of the demo (intrinsic, scipy naming: Rz·Rx·Ry).
ORDER = "ZXY"
#: Start and end orientations (degrees, in ORDER): the middle angle is 85°, near the 90° lock.
EULER_A = (90.0, 85.0, 90.0)
EULER_B = (-90.0, 85.0, -60.0)


@dataclass
class GimbalDemo:
    """The demo's data: the same move done two ways.

    Attributes
    ----------
    times : (T,) seconds
    u : (T,) eased interpolation parameter, 0 → 1
    euler_lerp : (T, 3) degrees — the Euler path (straight lines in angle space)
    euler_of_slerp : (T, 3) degrees — the slerp path's Euler angles, on the branch of A and B (same start,
        same end; an angle crossing ±180° wraps)
    q_euler, q_slerp : (T, 4) quaternions of the two paths
    tip_euler, tip_slerp : (T, 3) tip positions of the two limbs (world)
    clip_euler, clip_slerp : FrameClip
    """

    times: np.ndarray
    u: np.ndarray
    euler_lerp: np.ndarray
    euler_of_slerp: np.ndarray
    q_euler: np.ndarray
    q_slerp: np.ndarray
    tip_euler: np.ndarray
    tip_slerp: np.ndarray
    clip_euler: FrameClip
    clip_slerp: FrameClip
    order: str = ORDER

    @property
    def path_lengths(self) -> tuple[float, float]:
        """Distance travelled by each tip (Euler, slerp), world units."""
        le = float(np.linalg.norm(np.diff(self.tip_euler, axis=0), axis=1).sum())
        ls = float(np.linalg.norm(np.diff(self.tip_slerp, axis=0), axis=1).sum())
        return le, ls

    @property
    def angular_speed(self) -> tuple[np.ndarray, np.ndarray]:
        """(T-1,) degrees per second of each path (Euler, slerp)."""
        dt = np.diff(self.times)
        we = np.degrees(angle(self.q_euler[:-1], self.q_euler[1:])) / dt
        ws = np.degrees(angle(self.q_slerp[:-1], self.q_slerp[1:])) / dt
        return we, ws


def limb_skeleton(length: float = 1.0) -> Skeleton:
    """A straight limb along +X from a shoulder, with a small fin that shows its roll."""
    names = ["Shoulder", "Elbow", "Tip_End", "Fin_End"]
    parents = [-1, 0, 1, 1]
    offsets = [[0.0, 0.0, 0.0], [0.55 * length, 0.0, 0.0], [0.45 * length, 0.0, 0.0], [0.0, 0.22 * length, 0.0]]
    return Skeleton(names, parents, offsets, end_sites=[False, False, True, True])


def gimbal_demo(duration: float = 4.0, hold: float = 0.6, fps: float = 60.0, spacing: float = 1.45) -> GimbalDemo:
    """Build both paths: ``hold`` s at A, the move, ``hold`` s at B; limbs ``2·spacing`` apart.

    Examples
    --------
    >>> d = gimbal_demo(fps=30)
    >>> le, ls = d.path_lengths
    >>> bool(le > 3 * ls), bool(np.allclose(np.abs(np.sum(d.q_euler[-1] * d.q_slerp[-1])), 1))
    (True, True)
    >>> bool(np.allclose(d.euler_of_slerp[[0, -1]], d.euler_lerp[[0, -1]]))   # same start, same end angles
    True
    """
    n = int(round((duration + 2 * hold) * fps)) + 1
    times = np.arange(n) / fps
    s = np.clip((times - hold) / duration, 0.0, 1.0)
    u = s * s * (3 - 2 * s)  # smoothstep: both start and stop gently
    ea, eb = np.array(EULER_A), np.array(EULER_B)
    e = ea + (eb - ea) * u[:, None]
    q_euler = from_euler(e, ORDER, degrees=True)
    qa, qb = from_euler(ea, ORDER, degrees=True), from_euler(eb, ORDER, degrees=True)
    q_slerp = slerp(qa, qb, u)
    # on the branch of A and B, (-180°, 180°]: slerp ends at the very angles the Euler path ends at (an angle
    # passing ±180° wraps, 180° ≡ -180°; the plot breaks the line there instead of unwrapping to 270°)
    e_slerp = to_euler(q_slerp, ORDER, degrees=True)
    e_slerp = e_slerp + 360.0 * np.round((e_slerp[-1:] - eb) / -360.0)

    sk = limb_skeleton()
    base = np.array([0.0, 1.15, 0.0])

    def clip(q, x, name):
        rot = np.tile(sk.rest_rotations, (n, 1, 1))
        rot[:, 0] = q
        tr = np.broadcast_to(sk.offsets, (n, len(sk), 3)).copy()
        tr[:, 0] = base + [x, 0.0, 0.0]
        return FrameClip(sk, rot, tr, fps=fps, name=name)

    c_e, c_s = clip(q_euler, -spacing, "Euler lerp"), clip(q_slerp, spacing, "slerp")
    tip = sk.index("Tip_End")
    tip_e = c_e.world_positions()[:, tip]
    tip_s = c_s.world_positions()[:, tip]
    return GimbalDemo(times, u, e, e_slerp, q_euler, q_slerp, tip_e, tip_s, c_e, c_s)


def gimbal_scene(demo: GimbalDemo | None = None):
    """The side-by-side :class:`~quatrig.render.scene.Scene` of the demo (traces, labels) and the data."""
    from .scene import Character, Label, Path, Scene

    d = demo if demo is not None else gimbal_demo()
    euler_col, slerp_col = "#f28e2b", "#4c9be8"
    le, ls = d.path_lengths
    scene = Scene(
        [
            Character(d.clip_euler, color=euler_col, thickness=2.0),
            Character(d.clip_slerp, color=slerp_col, thickness=2.0),
        ],
        paths=[
            Path(d.tip_euler, color="#7a4a1e", radius=0.006),
            Path(d.tip_slerp, color="#264d74", radius=0.006),
            Path(d.tip_euler, color="#ffb366", radius=0.012, times=d.times),
            Path(d.tip_slerp, color="#8cc4ff", radius=0.012, times=d.times),
        ],
        title="gimbal lock: Euler angles vs slerp",
    )
    top = max(d.tip_euler[:, 1].max(), d.tip_slerp[:, 1].max()) + 0.3
    xe = (d.tip_euler[:, 0].min() + d.tip_euler[:, 0].max()) / 2
    xs = (d.tip_slerp[:, 0].min() + d.clip_slerp.translations[0, 0, 0]) / 2
    scene.labels = [
        Label(
            np.array([xe, top, 0.0]),
            f"Euler angles ({d.order}), interpolated\nthe tip travels {le:.2f} m",
            "#ffcf99",
            20,
        ),
        Label(np.array([xs, top, 0.0]), f"quaternions, slerp\nthe tip travels {ls:.2f} m", "#bfe0ff", 20),
    ]
    scene.view_angles = (0.0, np.radians(10.0))
    scene.margin = 1.12
    return scene, d
