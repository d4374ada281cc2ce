"""The candy-wrapper demo: one arm, skinned two ways — linear blend (LBS) and dual quaternions (DQS).

A closed capsule from the shoulder to the wrist is bound to two joints (upper arm and forearm) and blended
smoothly across the elbow.  The forearm twists about its own axis to 179° and back, then the elbow bends
135° and back.  With LBS the skin matrices are averaged: halfway between a 0° and a 179° rotation lies a
near-degenerate matrix, so the cross-section at the elbow shrinks towards a point (the "candy wrapper")
and a bent elbow collapses inwards.  DQS blends the rigid transforms as dual quaternions and stays a
rotation: the volume is kept.  (Exactly 180° is a tie — both halves are as near — decided by round-off in
every implementation; the demo stops a degree short.)  The volume of each deformed mesh is measured on the
CPU (divergence theorem over the closed mesh) and printed above each arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anim import FrameClip
from ..skeleton import Skeleton
from .skinning import lbs_points, matrices_to_dualquats, mesh_skin_matrices

__all__ = ["TwistDemo", "twist_demo", "twist_scene", "twist_curves", "arm_mesh", "arm_skeleton", "mesh_volume",
           "deform", "stripes", "TWIST_DEG", "BEND_DEG"]  # fmt: skip

#: Largest forearm twist (degrees) — a degree short of the 180° tie.
TWIST_DEG = 179.0
#: Largest elbow bend (degrees).
BEND_DEG = 135.0


def arm_skeleton(length: float = 1.0) -> Skeleton:
    """Shoulder → Elbow → Wrist (an End Site), along +X, the elbow halfway."""
    return Skeleton(["Shoulder", "Elbow", "Wrist"], [-1, 0, 1],
                    [[0.0, 0.0, 0.0], [0.5 * length, 0.0, 0.0], [0.5 * length, 0.0, 0.0]],
                    end_sites=[False, False, True])  # fmt: skip


def stripes(color, n: int = 8) -> np.ndarray:
    """(4, 16·n, 4) uint8 sRGB texture: ``n`` stripes around the arm, ``color`` and a lighter shade of it."""
    from .scene import parse_color

    c = parse_color(color)[:3]
    light = c + (1.0 - c) * 0.55
    row = np.where((np.arange(16 * n) // 8) % 2 == 0, 0, 1)
    rgb = np.stack([c, light])[row]
    img = np.concatenate([rgb, np.ones((len(row), 1))], axis=1)
    return np.ascontiguousarray(np.broadcast_to(np.round(img * 255).astype(np.uint8), (4, len(row), 4)))


def arm_mesh(skeleton: Skeleton, radius: float = 0.09, sides: int = 32, segments: int = 40, blend: float = 0.16,
             color=None):  # fmt: skip
    """A closed capsule around Shoulder → Wrist, bound to Shoulder and Elbow, blended across the elbow.

    ``blend``: half the length (a fraction of the arm) over which the weights go smoothly from the upper arm
    to the forearm (smoothstep, ½ each at the elbow).  With ``color``, the arm is textured with stripes along
    it (they wind around a twisted arm).  Returns a mesh bound in the rest pose.
    """
    from ..mesh import Material, SkinnedMesh, capsule

    world = skeleton.fk().positions
    a, b = world[0], world[2]
    pos, nrm, tri, along = capsule(a, b, radius, radius, sides=sides, cap_rings=6, segments=segments)
    elbow = float(np.linalg.norm(world[1] - a) / np.linalg.norm(b - a))
    s = np.clip((along - (elbow - blend)) / (2 * blend), 0.0, 1.0)
    w_fore = s * s * (3 - 2 * s)
    joints = np.tile([0, 1, 0, 0], (len(pos), 1))
    weights = np.stack([1.0 - w_fore, w_fore, np.zeros_like(s), np.zeros_like(s)], axis=1)
    extra = {}
    if color is not None:
        axis = (b - a) / np.linalg.norm(b - a)
        rel = pos - a - np.outer((pos - a) @ axis, axis)
        u = (np.arctan2(rel[:, 2], rel[:, 1]) / (2 * np.pi)) % 1.0
        extra = {"uvs": np.stack([u, np.clip(along, 0, 1)], axis=1),
                 "material": Material(texture=stripes(color), name="stripes")}  # fmt: skip
    return SkinnedMesh.from_bind_pose(pos, nrm, tri, joints, weights, skeleton.fk(), name="arm", **extra)


def mesh_volume(positions, indices) -> np.ndarray:
    """(...,) volume enclosed by closed triangle meshes (..., V, 3): Σ p₀·(p₁ × p₂) / 6 over the triangles.

    Examples
    --------
    >>> p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    >>> float(mesh_volume(p, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    0.16666666666666666
    """
    from ..mesh import volume

    return np.asarray(volume(positions, indices))


def deform(mesh, world_pose, method: str) -> np.ndarray:
    """(..., V, 3) CPU-skinned positions, numpy LBS / DQS (Kavan 2008, signs aligned to the largest-weight
    influence), for rigid inverse binds — the same numbers as ``mesh.deform`` (tested), without compiling its
    numba kernels for a demo of a few hundred thousand vertex-frames."""
    m = mesh_skin_matrices(mesh, world_pose)
    j, w = np.asarray(mesh.joints), np.asarray(mesh.weights)
    used = np.any(w > 0, axis=0)  # influence columns that are zero everywhere add nothing
    j, w = j[:, used], w[:, used]
    if method == "lbs":
        return lbs_points(m, np.asarray(mesh.positions), j, w)
    from ..quat import mul, rotate

    dq = matrices_to_dualquats(m)[..., j, :]  # (..., V, K, 8)
    pivot = dq[..., np.arange(len(w)), np.argmax(w, axis=1), :][..., None, :]  # (..., V, 1, 8)
    sign = np.where(np.sum(dq[..., :4] * pivot[..., :4], axis=-1) < 0, -1.0, 1.0)
    b = np.einsum("vk,...vk,...vki->...vi", w, sign, dq)
    n = np.linalg.norm(b[..., :4], axis=-1, keepdims=True)
    r, d = b[..., :4] / n, b[..., 4:] / n
    conj = r * np.array([1.0, -1.0, -1.0, -1.0])
    t = 2.0 * mul(d, conj)[..., 1:]
    return rotate(r, np.asarray(mesh.positions)) + t


@dataclass
class TwistDemo:
    """The demo's data.

    Attributes
    ----------
    times : (T,) seconds
    twist, bend : (T,) degrees of forearm twist and elbow bend
    volume_lbs, volume_dqs : (T,) volume kept (deformed / rest) by each method
    clip_lbs, clip_dqs : FrameClip (the same motion, each arm at its own place)
    mesh : the arm's skinned mesh (bound in the rest pose)
    """

    times: np.ndarray
    twist: np.ndarray
    bend: np.ndarray
    volume_lbs: np.ndarray
    volume_dqs: np.ndarray
    clip_lbs: FrameClip
    clip_dqs: FrameClip
    mesh: object

    def kept_at(self, time: float) -> tuple[float, float]:
        """Volume kept (LBS, DQS) at the frame nearest ``time``."""
        k = int(np.clip(np.searchsorted(self.times, time), 0, len(self.times) - 1))
        return float(self.volume_lbs[k]), float(self.volume_dqs[k])

    def extremes(self) -> dict:
        """Volume kept by each method at full twist and at full bend: {'twist': (lbs, dqs), 'bend': (lbs, dqs)}."""
        kt, kb = int(np.argmax(self.twist)), int(np.argmax(self.bend))
        return {"twist": (float(self.volume_lbs[kt]), float(self.volume_dqs[kt])),
                "bend": (float(self.volume_lbs[kb]), float(self.volume_dqs[kb]))}  # fmt: skip


def _profile(times: np.ndarray, keys) -> np.ndarray:
    """Piecewise smoothstep through (time, value) keys."""
    out = np.zeros_like(times)
    for (t0, v0), (t1, v1) in zip(keys[:-1], keys[1:], strict=True):
        s = np.clip((times - t0) / (t1 - t0), 0.0, 1.0)
        seg = (times >= t0) & (times <= t1)
        out[seg] = v0 + (v1 - v0) * (s * s * (3 - 2 * s))[seg]
    out[times > keys[-1][0]] = keys[-1][1]
    return out


def twist_demo(fps: float = 60.0, spacing: float = 0.75, twist: float = TWIST_DEG, bend: float = BEND_DEG) -> TwistDemo:
    """Build the motion (10 s): twist to ``twist`` degrees and back, then bend to ``bend`` and back.

    Examples
    --------
    >>> d = twist_demo(fps=10)
    >>> lbs, dqs = d.extremes()["twist"]
    >>> bool(dqs > 0.99 > 0.9 > lbs), bool(d.volume_dqs.min() > 0.99)
    (True, True)
    """
    from ..quat import from_axis_angle

    duration = 10.0
    n = int(round(duration * fps)) + 1
    times = np.arange(n) / fps
    tw = _profile(times, [(0.0, 0.0), (0.6, 0.0), (3.0, twist), (3.8, twist), (5.0, 0.0)])
    bd = _profile(times, [(0.0, 0.0), (5.4, 0.0), (7.4, bend), (8.2, bend), (9.4, 0.0)])
    sk = arm_skeleton()
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    bend_q = from_axis_angle([0.0, 0.0, 1.0], np.radians(bd))
    twist_q = from_axis_angle([1.0, 0.0, 0.0], np.radians(tw))
    from ..quat import mul

    rot[:, 1] = mul(bend_q, twist_q)  # the forearm twists about its own axis, then the elbow bends
    mesh = arm_mesh(sk)

    def clip(x: float, name: str) -> FrameClip:
        tr = np.broadcast_to(sk.offsets, (n, len(sk), 3)).copy()
        tr[:, 0] = [x, 1.0, 0.0]
        return FrameClip(sk, rot, tr, fps=fps, name=name)

    c_lbs, c_dqs = clip(-spacing - 0.5, "linear blend skinning"), clip(spacing - 0.5, "dual-quaternion skinning")
    # volumes at 20 samples a second (and at the extremes), interpolated between: the curves are smooth
    step = max(int(round(fps / 20)), 1)
    k = np.unique(np.concatenate([np.arange(0, n, step), [n - 1, np.argmax(tw), np.argmax(bd)]]))
    wp = sk.fk(sk.rest_pose((len(k),))._replace(rotations=rot[k]))
    rest = float(mesh_volume(mesh.positions, mesh.indices))
    v_lbs = np.interp(times, times[k], mesh_volume(deform(mesh, wp, "lbs"), mesh.indices) / rest)
    v_dqs = np.interp(times, times[k], mesh_volume(deform(mesh, wp, "dqs"), mesh.indices) / rest)
    return TwistDemo(times, tw, bd, v_lbs, v_dqs, c_lbs, c_dqs, mesh)


def twist_scene(demo: TwistDemo | None = None, show_bones: bool = True):
    """The side-by-side :class:`~quatrig.render.scene.Scene` (LBS left, DQS right, live volume labels) and the data."""
    from .scene import Character, Label, Scene

    d = demo if demo is not None else twist_demo()
    lbs_col, dqs_col = "#f28e2b", "#4c9be8"
    sk = d.clip_lbs.skeleton
    arms = [
        Character(d.clip_lbs, color=lbs_col, meshes=[arm_mesh(sk, color=lbs_col)], skin="lbs", thickness=2.5),
        Character(d.clip_dqs, color=dqs_col, meshes=[arm_mesh(sk, color=dqs_col)], skin="dqs", thickness=2.5),
    ]
    scene = Scene(arms, show_bones=show_bones, title="candy wrapper: LBS vs DQS")
    x_l = float(d.clip_lbs.translations[0, 0, 0]) + 0.5
    x_d = float(d.clip_dqs.translations[0, 0, 0]) + 0.5

    def text(k: int, name: str):
        return lambda t: f"{name}\nvolume kept {100 * d.kept_at(t)[k]:.1f} %"

    def motion(t: float) -> str:
        k = int(np.clip(np.searchsorted(d.times, t), 0, len(d.times) - 1))
        return f"forearm twist {d.twist[k]:5.1f} deg   elbow bend {d.bend[k]:5.1f} deg"

    scene.labels = [
        Label(np.array([x_l, 1.75, 0.0]), text(0, "linear blend skinning (LBS)"), "#ffcf99", 20),
        Label(np.array([x_d, 1.75, 0.0]), text(1, "dual quaternions (DQS)"), "#bfe0ff", 20),
        Label(np.array([0.0, 0.45, 0.0]), motion, "#e8ecf2", 18),
    ]
    scene.view_angles = (0.0, np.radians(6.0))
    scene.margin = 1.1
    return scene, d


def twist_curves(demo: TwistDemo):
    """A matplotlib figure: the motion's angles and the volume kept by LBS and DQS over time, and the volume kept
    against the twist and the bend angle (both methods)."""
    import matplotlib.pyplot as plt

    d = demo
    fig, (ax0, ax1, ax2) = plt.subplots(3, 1, figsize=(8.0, 8.4), constrained_layout=True)
    ax0.plot(d.times, d.twist, color="#59c26b", label="forearm twist")
    ax0.plot(d.times, d.bend, color="#b07aa1", label="elbow bend")
    ax0.set_ylabel("degrees")
    ax0.set_title("the motion")
    ax0.legend(loc="upper right")
    ax1.plot(d.times, 100 * d.volume_lbs, color="#f28e2b", label="LBS")
    ax1.plot(d.times, 100 * d.volume_dqs, color="#4c9be8", label="DQS")
    ax1.set_ylabel("volume kept (%)")
    ax1.set_xlabel("time (s)")
    ax1.set_title("volume of the skinned arm / rest volume")
    ax1.legend(loc="lower left")
    sk = d.clip_lbs.skeleton
    from ..quat import from_axis_angle

    angles = np.linspace(0.0, TWIST_DEG, 90)
    for axis, style, what in (([1.0, 0.0, 0.0], "-", "twist"), ([0.0, 0.0, 1.0], "--", "bend")):
        rot = np.tile(sk.rest_rotations, (len(angles), 1, 1))
        rot[:, 1] = from_axis_angle(axis, np.radians(angles))
        wp = sk.fk(sk.rest_pose((len(angles),))._replace(rotations=rot))
        rest = float(mesh_volume(d.mesh.positions, d.mesh.indices))
        for method, col in (("lbs", "#f28e2b"), ("dqs", "#4c9be8")):
            v = mesh_volume(deform(d.mesh, wp, method), d.mesh.indices) / rest
            ax2.plot(angles, 100 * v, style, color=col, label=f"{method.upper()}, {what}")
    ax2.set_xlabel("angle (degrees)")
    ax2.set_ylabel("volume kept (%)")
    ax2.set_title("volume kept against the twist / bend angle")
    ax2.legend(loc="lower left", ncol=2)
    return fig
