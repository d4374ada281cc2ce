"""Matplotlib figures of clips: rotation curves, angular speed, joint trajectories, 3D pose snapshots.

Every function returns a ``matplotlib.figure.Figure`` (shown inline in Jupyter); nothing is imported
until called.  In scripts and the CLI call :func:`use_agg` first (no display needed).

>>> from quatrig.anim.demos import DEMOS          # doctest: +SKIP
>>> fig = rotation_curves(DEMOS["wave"](), ["LeftLowerArm"])   # doctest: +SKIP
"""

from __future__ import annotations

import numpy as np

from ..anim import Clip
from ..errors import QuatrigError

__all__ = [
    "use_agg", "choose_joints", "MINOR_JOINTS", "euler_order", "rotation_curves", "angular_speed", "trajectories",
    "pose_3d", "overview", "gimbal_curves",
]  # fmt: skip

_COMP = ("w", "x", "y", "z")
_COMP_COLORS = ("#444444", "#e15759", "#59a14f", "#4c78a8")


def use_agg() -> None:
    """Select matplotlib's Agg backend (files only, no window)."""
    import matplotlib

    matplotlib.use("Agg", force=True)


def _frames(clip: Clip, max_samples: int = 2000) -> np.ndarray:
    t = np.asarray(clip.frame_times, dtype=np.float64)
    if len(t) > max_samples:
        t = t[np.linspace(0, len(t) - 1, max_samples).astype(int)]
    return t


#: Name parts of joints that are never chosen automatically (with everything below them): their small,
#: noisy rotations would win on travel over the limbs that carry the motion.
MINOR_JOINTS = ("finger", "thumb", "index", "middle", "ring", "pinky", "little", "toe", "eye", "jaw", "tongue")


def _minor(names, parents) -> np.ndarray:
    """(J,) bool: finger, thumb, toe, ... joints and everything below them."""
    minor = np.array([any(m in n.lower() for m in MINOR_JOINTS) for n in names], dtype=bool)
    for j, p in enumerate(parents):  # parents come before children
        if p >= 0 and minor[p]:
            minor[j] = True
    return minor


def median_filter_frames(x: np.ndarray, size: int) -> np.ndarray:
    """Running median of ``x`` (F, ...) over ``size`` (odd) frames along axis 0, edges repeated.

    y[f] = median(x[f - size//2 : f + size//2 + 1]), indices clamped to [0, F-1] (scipy's
    ``median_filter(x, size=(size, 1, ...), mode="nearest")``).

    Examples
    --------
    >>> median_filter_frames(np.array([0.0, 9.0, 1.0, 2.0, 3.0]), 3)
    array([0., 1., 2., 2., 3.])
    >>> median_filter_frames(np.zeros((4, 2, 3)), 3).shape
    (4, 2, 3)
    """
    if size < 1 or size % 2 == 0:
        raise ValueError(f"expected an odd size ≥ 1, got {size}")
    h = size // 2
    padded = np.concatenate([np.repeat(x[:1], h, axis=0), x, np.repeat(x[-1:], h, axis=0)], axis=0)
    windows = np.lib.stride_tricks.sliding_window_view(padded, size, axis=0)
    return np.median(windows, axis=-1)


def choose_joints(clip: Clip, n: int = 4) -> list[int]:
    """Up to ``n`` joints that move most: largest rotation travel of the median-filtered local rotations.

    End Sites, fingers, thumbs and toes (and what hangs below them) are left out, unless nothing else
    moves; the quaternions are median-filtered over ~0.1 s first, so jitter (mocap noise on small joints)
    does not add up to travel.  Ties keep the skeleton order.

    Examples
    --------
    >>> from quatrig.anim.demos import DEMOS
    >>> clip = DEMOS["wave"]()
    >>> [clip.skeleton.names[j] for j in choose_joints(clip, 2)]
    ['LeftLowerArm', 'RightLowerArm']
    """
    from ..quat import angle, normalize, unroll

    t = _frames(clip, 600)
    rot = clip.sample(t).rotations
    if len(t) > 2:
        rate = (len(t) - 1) / max(float(t[-1] - t[0]), 1e-9)
        k = int(max(3, min(2 * (int(0.05 * rate) // 1) + 1, 15)))
        q = normalize(median_filter_frames(unroll(rot, axis=0), k))
        travel = np.sum(angle(q[:-1], q[1:]), axis=0)
    else:
        travel = np.zeros(rot.shape[1])
    ends = np.asarray(clip.skeleton.end_sites, dtype=bool)
    minor = _minor(clip.skeleton.names, clip.skeleton.parents)
    travel[ends] = -1.0
    order = np.argsort(-travel, kind="stable")
    picked = [int(j) for j in order if travel[j] > 1e-6 and not minor[j]][:n]
    if len(picked) < n:
        picked += [int(j) for j in order if travel[j] > 1e-6 and minor[j]][: n - len(picked)]
    if not picked:
        picked = [int(j) for j in order if not ends[j]][:n]
    return picked


def _joint_indices(clip: Clip, joints) -> list[int]:
    if joints is None or len(joints) == 0:
        return choose_joints(clip)
    out = []
    for j in joints:
        try:
            out.append(clip.skeleton.index(j))
        except Exception:
            raise QuatrigError(_no_joint(j, clip.skeleton.names)) from None
    return out


def _no_joint(name, names) -> str:
    """ "no joint 'lElbw' in the clip; did you mean lElbow?" (case-insensitive close matches).

    >>> _no_joint('lelbw', ['Hips', 'lElbow'])
    "no joint 'lelbw' in the clip; did you mean lElbow?"
    """
    import difflib

    lower: dict[str, str] = {}
    for n in names:
        lower.setdefault(str(n).lower(), str(n))
    close = difflib.get_close_matches(str(name).lower(), list(lower), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(lower[c] for c in close)}?" if close else f" ({len(names)} joints)"
    return f"no joint {name!r} in the clip{hint}"


def euler_order(clip: Clip, joint: int) -> str:
    """The joint's rotation order in its file (BVH channels), or 'ZXY' when the file did not say.

    Examples
    --------
    >>> from quatrig.anim.demos import DEMOS
    >>> euler_order(DEMOS["wave"](), 0)
    'ZXY'
    """
    bvh = clip.metadata.get("bvh") if isinstance(clip.metadata, dict) else None
    name = clip.skeleton.names[joint]
    if isinstance(bvh, dict):
        names = list(bvh.get("names", []))
        orders = bvh.get("rotation_orders")
        if orders is not None and name in names:
            o = orders[names.index(name)]
            if isinstance(o, str) and len(o) == 3:
                return o.upper()
        chans = bvh.get("channels")
        if chans is not None and name in names:
            rot = [c[0].upper() for c in chans[names.index(name)] if c.lower().endswith("rotation")]
            if len(rot) == 3:
                return "".join(rot)
    return "ZXY"


def rotation_curves(clip: Clip, joints=None, degrees: bool = True):
    """Per joint: quaternion components after ``unroll`` (top), Euler angles in the file's order (below).

    The Euler panel shows the flips (jumps of 360° or branch changes) that quaternions avoid.
    """
    import matplotlib.pyplot as plt

    from ..quat import to_euler, unroll

    idx = _joint_indices(clip, joints)
    t = _frames(clip)
    rot = clip.sample(t).rotations
    fig, axes = plt.subplots(2, len(idx), figsize=(4.2 * len(idx) + 0.6, 6.0), squeeze=False, sharex=True)
    for col, j in enumerate(idx):
        name = clip.skeleton.names[j]
        q = unroll(rot[:, j], axis=0)
        ax = axes[0, col]
        for k in range(4):
            ax.plot(t, q[:, k], color=_COMP_COLORS[k], lw=1.4, label=_COMP[k])
        ax.set_title(name)
        ax.set_ylim(-1.05, 1.05)
        ax.grid(alpha=0.3)
        order = euler_order(clip, j)
        e = to_euler(rot[:, j], order, degrees=degrees)
        ax = axes[1, col]
        for k in range(3):
            ax.plot(t, e[:, k], lw=1.3, color=("#e15759", "#59a14f", "#4c78a8")["XYZ".index(order[k])],
                    label=f"{order[k]} ({k + 1}.)")  # fmt: skip
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        if col == 0:
            axes[0, 0].set_ylabel("quaternion (unrolled)")
            ax.set_ylabel(f"Euler angles ({'deg' if degrees else 'rad'})")
        axes[0, col].legend(loc="upper right", fontsize=7, ncol=4)
        ax.legend(loc="upper right", fontsize=7, ncol=3, title=f"order {order}", title_fontsize=7)
    fig.suptitle(f"{clip.name or 'clip'}: joint rotations")
    fig.tight_layout()
    return fig


def angular_speed(clip: Clip, joints=None, ax=None):
    """Angular speed (deg/s) of joints' local rotations, ‖log(q_k⁻¹ q_{k+1})‖·2/Δt."""
    import matplotlib.pyplot as plt

    from ..quat import angle

    idx = _joint_indices(clip, joints)
    t = _frames(clip)
    rot = clip.sample(t).rotations
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 3.2))
    else:
        fig = ax.figure
    top = 0.0
    if len(t) > 1:
        dt = np.diff(t)
        tm = (t[:-1] + t[1:]) / 2
        for j in idx:
            w = np.degrees(angle(rot[:-1, j], rot[1:, j])) / dt
            ax.plot(tm, w, lw=1.3, label=clip.skeleton.names[j])
            top = max(top, float(np.percentile(w, 99)) if len(w) else 0.0)
    if top > 0:  # a single-frame flip (e.g. a 180° jump in the data) would squash every other curve
        ax.set_ylim(0.0, 1.15 * top)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angular speed (deg/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("angular speed of local rotations")
    fig.tight_layout()
    return fig


def trajectories(clip: Clip, joints=None, ax=None):
    """World trajectories of joints seen from above: one line and colour per joint (o start, x end).

    The view looks down the Y axis with X to the right, so Z points down the page (right-handed, as seen
    from above: the plot is not mirrored).
    """
    import matplotlib.pyplot as plt

    idx = _joint_indices(clip, joints)
    t = _frames(clip)
    pos = clip.world_positions(t)
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 5))
    else:
        fig = ax.figure
    colors = plt.get_cmap("tab10").colors
    for k, j in enumerate(idx):
        c = colors[k % len(colors)]
        ax.plot(pos[:, j, 0], pos[:, j, 2], lw=1.4, color=c, label=clip.skeleton.names[j])
        ax.plot(pos[0, j, 0], pos[0, j, 2], "o", color=c, ms=5)
        ax.plot(pos[-1, j, 0], pos[-1, j, 2], "x", color=c, ms=6, mew=1.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()  # seen from above (+Y), +Z points down the page
    ax.set_xlabel("x")
    ax.set_ylabel("z (down the page: seen from above)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("joint trajectories, top view (o start, x end)")
    fig.tight_layout()
    return fig


def pose_3d(clip: Clip, time: float | None = None, ax=None, color: str = "#4c9be8", names: bool = False):
    """A 3D snapshot of the pose at ``time`` (default: the clip's start); Y up drawn as the plot's vertical."""
    import matplotlib.pyplot as plt

    t = clip.start if time is None else float(time)
    pos = clip.world_positions([t])[0]
    par = np.asarray(clip.skeleton.parents)
    if ax is None:
        fig = plt.figure(figsize=(5, 5))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    for j in np.nonzero(par >= 0)[0]:
        a, b = pos[par[j]], pos[j]
        ax.plot([a[0], b[0]], [a[2], b[2]], [a[1], b[1]], color=color, lw=2.2)
    body = ~np.asarray(clip.skeleton.end_sites, dtype=bool)
    ax.scatter(pos[body, 0], pos[body, 2], pos[body, 1], color="#1f3b5a", s=10, depthshade=False)
    if names:
        for j in np.nonzero(body)[0]:
            ax.text(pos[j, 0], pos[j, 2], pos[j, 1], clip.skeleton.names[j], fontsize=6)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    c, r = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[2] - r, c[2] + r)
    ax.set_zlim(c[1] - r, c[1] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x")
    ax.set_ylabel("z")
    ax.set_zlabel("y (up)")
    ax.set_title(f"{clip.name or 'pose'} at {t:.2f} s")
    return fig


def overview(clip: Clip, joints=None):
    """One page: rotation curves of the chosen joints; below, their angular speed, trajectories and a 3D pose."""
    import matplotlib.pyplot as plt

    from ..quat import to_euler, unroll

    idx = _joint_indices(clip, joints)
    t = _frames(clip)
    rot = clip.sample(t).rotations
    fig = plt.figure(figsize=(4.0 * max(len(idx), 3) + 1.0, 10.5))
    gs = fig.add_gridspec(3, max(len(idx), 3))
    for col, j in enumerate(idx):
        q = unroll(rot[:, j], axis=0)
        ax = fig.add_subplot(gs[0, col])
        for k in range(4):
            ax.plot(t, q[:, k], color=_COMP_COLORS[k], lw=1.3, label=_COMP[k])
        ax.set_title(clip.skeleton.names[j])
        ax.set_ylim(-1.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
        if col == 0:
            ax.set_ylabel("quaternion (unrolled)")
        order = euler_order(clip, j)
        e = to_euler(rot[:, j], order, degrees=True)
        ax = fig.add_subplot(gs[1, col])
        for k in range(3):
            ax.plot(t, e[:, k], lw=1.2, color=("#e15759", "#59a14f", "#4c78a8")["XYZ".index(order[k])],
                    label=order[k])  # fmt: skip
        ax.grid(alpha=0.3)
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=7, ncol=3, loc="upper right", title=f"Euler {order}", title_fontsize=7)
        if col == 0:
            ax.set_ylabel("Euler angles (deg)")
    names = [clip.skeleton.names[j] for j in idx]
    cols = max(len(idx), 3)
    a, b = max(cols // 3, 1), max(2 * cols // 3, 2)
    angular_speed(clip, names, ax=fig.add_subplot(gs[2, :a]))
    trajectories(clip, names, ax=fig.add_subplot(gs[2, a:b]))
    pose_3d(clip, t[len(t) // 2], ax=fig.add_subplot(gs[2, b:], projection="3d"))
    fig.suptitle(f"{clip.name or 'clip'}: {len(clip.skeleton)} joints, {clip.duration:.2f} s")
    fig.tight_layout()
    return fig


def gimbal_curves(demo=None):
    """The gimbal-lock demo's curves: the three Euler angles of both paths, and their angular speeds."""
    import matplotlib.pyplot as plt

    from ..render.gimbal import gimbal_demo

    d = demo if demo is not None else gimbal_demo()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.8))
    cols = ("#e15759", "#59a14f", "#4c78a8")
    for k in range(3):
        axis = d.order[k]
        c = cols["XYZ".index(axis)]
        a1.plot(d.times, d.euler_lerp[:, k], color=c, lw=2.0, label=f"{axis}: Euler lerp")
        e = d.euler_of_slerp[:, k].copy()
        jumps = np.nonzero(np.abs(np.diff(e)) > 180.0)[0]
        times = np.insert(d.times, jumps + 1, np.nan)  # break the line where the angle wraps (180° ≡ -180°)
        e = np.insert(e, jumps + 1, np.nan)
        a1.plot(times, e, color=c, lw=1.6, ls="--", label=f"{axis}: slerp")
        for j in jumps:
            a1.annotate(f"{axis} wraps: +180° ≡ −180°", (d.times[j], d.euler_of_slerp[j, k]), xytext=(8, -14),
                        textcoords="offset points", fontsize=7, color=c)  # fmt: skip
    end = ", ".join(f"{v:.0f}°" for v in d.euler_lerp[-1])
    a1.annotate(f"same end ({end})", (d.times[-1], d.euler_lerp[-1, 0]), xytext=(-150, 28),
                textcoords="offset points", fontsize=8, arrowprops={"arrowstyle": "->", "lw": 0.8})  # fmt: skip
    a1.set_xlabel("time (s)")
    a1.set_ylabel("angle (deg)")
    a1.set_title(f"Euler angles ({d.order}) of both paths")
    a1.grid(alpha=0.3)
    a1.set_ylim(-200.0, 200.0)  # room above +180° and below -180°: the wrapping curves end there
    a1.set_yticks(np.arange(-180, 181, 90))
    # legends below the axes: inside they cover the wrap note and the ends of the slerp curves
    a1.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.17), frameon=False)
    we, ws = d.angular_speed
    tm = (d.times[:-1] + d.times[1:]) / 2
    le, ls = d.path_lengths
    a2.plot(tm, we, color="#f28e2b", lw=2.0, label=f"Euler lerp (tip path {le:.2f} m)")
    a2.plot(tm, ws, color="#4c9be8", lw=2.0, label=f"slerp (tip path {ls:.2f} m)")
    a2.set_xlabel("time (s)")
    a2.set_ylabel("angular speed (deg/s)")
    a2.set_title("how fast the limb turns")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.17), frameon=False)
    fig.suptitle("Same start, same end, middle angle 85°: Euler interpolation wanders, slerp takes the short arc")
    fig.tight_layout()
    return fig
