"""What to draw: characters (a clip, a colour, a place), traced paths, labels, display toggles.

Pure numpy: a :class:`Scene` turns a time into world-space geometry (:class:`Frame`), which the
renderer uploads.  Several characters share one scene, each with its own clip and colour.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..anim import Clip
from ..errors import RenderError

__all__ = ["Character", "Path", "Label", "Scene", "PALETTE", "parse_color", "match_sizes"]

#: Character colours, in the order characters get them.
PALETTE = ["#4c9be8", "#f28e2b", "#59c26b", "#e15759", "#b07aa1", "#76b7b2", "#edc948", "#ff9da7", "#9c755f"]


def parse_color(color) -> np.ndarray:
    """'#rrggbb', a name from matplotlib-free basics, or an (r, g, b[, a]) tuple in 0..1 → (4,) float.

    Examples
    --------
    >>> parse_color('#ff8000')
    array([1.   , 0.502, 0.   , 1.   ])
    >>> parse_color((0, 1, 0))
    array([0., 1., 0., 1.])
    """
    named = {
        "red": "#e15759", "green": "#59c26b", "blue": "#4c9be8", "orange": "#f28e2b", "white": "#ffffff",
        "black": "#000000", "grey": "#888888", "gray": "#888888", "yellow": "#edc948", "purple": "#b07aa1",
    }  # fmt: skip
    if isinstance(color, str):
        s = named.get(color.lower(), color)
        if not (s.startswith("#") and len(s) in (7, 9)):
            raise RenderError(f"colour must be '#rrggbb' or one of {', '.join(named)}; got {color!r}")
        try:
            vals = [int(s[k : k + 2], 16) / 255.0 for k in range(1, len(s), 2)]
        except ValueError:
            raise RenderError(f"colour must be '#rrggbb'; got {color!r}") from None
        c = np.array(vals + [1.0] * (4 - len(vals)))
        return np.round(c, 3)
    c = np.asarray(color, dtype=np.float64).reshape(-1)
    if c.shape not in ((3,), (4,)):
        raise RenderError(f"colour must have 3 or 4 components, got {c.shape}")
    return np.concatenate([c, [1.0]]) if len(c) == 3 else c


@dataclass
class Character:
    """One animated figure.

    Parameters
    ----------
    clip : Clip
        Any quatrig clip (FrameClip or KeyframeClip); sampled with ``clip.fk(t)``.
    color : colour, optional
        Default: the next :data:`PALETTE` colour.
    offset : (3,) array_like
        World translation added to every joint (to stand figures side by side).
    loop : bool
        Wrap times past the end (else hold the last pose).
    scale : float
        Uniform display scale about the world origin (to show clips in different units together).
    thickness : float
        Multiplies the bone and joint thickness (1 suits a human figure).
    meshes : 'auto', None or sequence of SkinnedMesh
        Skinned meshes drawn on the skeleton (GPU-skinned): 'auto' takes the file's own (``clip.meshes``),
        None draws none.
    body : bool
        Draw the generated capsule body (:func:`quatrig.mesh.body_mesh`) instead of the file's meshes.
    skin : {'dqs', 'lbs'}, optional
        This figure's skinning method (default: the scene's).
    """

    clip: Clip
    color: object = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    loop: bool = True
    name: str = ""
    scale: float = 1.0
    thickness: float = 1.0
    meshes: object = "auto"
    body: bool = False
    skin: str | None = None

    def __post_init__(self) -> None:
        from .skinning import body_of

        if not isinstance(self.clip, Clip):
            raise RenderError(f"a Character needs a quatrig Clip, got {type(self.clip).__name__}")
        self.offset = np.asarray(self.offset, dtype=np.float64).reshape(3)
        sk = self.clip.skeleton
        if self.body:
            self.meshes = (body_of(sk, self.clip),)
        elif isinstance(self.meshes, str) and self.meshes == "auto":
            self.meshes = tuple(self.clip.meshes)
        elif self.meshes is None:
            self.meshes = ()
        else:
            self.meshes = tuple(self.meshes)
        self._samples = [_mesh_samples(m) for m in self.meshes]
        if self.skin is not None and self.skin not in ("dqs", "lbs"):
            raise RenderError(f"skin must be 'dqs' or 'lbs', got {self.skin!r}")
        self.parents = np.asarray(sk.parents)
        self.end_sites = np.asarray(getattr(sk, "end_sites", np.zeros(len(sk), bool)), dtype=bool)
        self.name = self.name or self.clip.name
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # raw FK: times, rotations, positions
        self._cache_index: tuple | None = None  # (the cache it indexes, {time: frame})
        first = self.world_at(np.array([self.clip.start]))[1][0]
        #: Figure size (largest extent of the first pose), used for joint and bone thickness.
        self.size = float(max(np.ptp(first, axis=0).max(), 1e-3))
        #: Joints not drawn: reference points (e.g. on the floor under the hips), not body joints.
        self.hidden = reference_joints(self.parents, first, self.size)
        if self.hidden.any():
            self.size = float(max(np.ptp(first[~self.hidden], axis=0).max(), 1e-3))
        if self.meshes:  # a skinned figure is as big as its mesh (whose joints may all sit in one spot)
            r, p = self.raw_at(np.array([self.clip.start]))
            pts = self.mesh_points(r, p)[0]
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts):
                self.size = float(max(self.size, np.ptp(pts, axis=0).max()))

    def wrap(self, times) -> np.ndarray:
        """Clip times of scene ``times``: wrapped past the end when looping (the end itself shows the last frame)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        c = self.clip
        if self.loop and c.duration > 0:
            t = np.where(t > c.end, c.start + np.mod(t - c.start, c.duration), t)
        return t

    def raw_at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (T, J, 4) and positions (T, J, 3) of the clip alone (no offset, no scale)."""
        t = self.wrap(times)
        if self._cache is not None:
            ct, r, p = self._cache
            k = np.clip(np.searchsorted(ct, t), 0, len(ct) - 1)
            k = np.where((k > 0) & (np.abs(ct[k - 1] - t) < np.abs(ct[k] - t)), k - 1, k)
            if np.all(np.abs(ct[k] - t) < 1e-9):
                return r[k], p[k]
        wp = self.clip.fk(t)
        return wp.rotations, wp.positions

    def raw_one(self, time: float) -> tuple[float, np.ndarray, np.ndarray]:
        """(clip time, world rotations (J, 4), positions (J, 3)) of the clip alone at one scene ``time``.

        What the renderer asks for every character and frame: when ``time`` is one of the precomputed times
        this is a dictionary look-up (no array work; the arrays are read-only views of the cache), else
        :meth:`raw_at`; the same values either way.  A character whose ``raw_at`` is replaced (the window's
        IK targets pose it) is always asked through it.
        """
        t = float(time)
        c = self.clip
        if self.loop and c.duration > 0 and t > c.end:  # as wrap(): Python's float % is numpy's np.mod
            t = c.start + (t - c.start) % c.duration
        cache = self._cache
        if cache is not None and "raw_at" not in self.__dict__:
            index = self._cache_index
            if index is None or index[0] is not cache:
                index = self._cache_index = (cache, {float(x): k for k, x in enumerate(cache[0])})
            k = index[1].get(t)
            if k is not None:
                return t, cache[1][k], cache[2][k]
        r, p = self.raw_at([t])
        return t, r[0], p[0]

    def world_at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (T, J, 4) and positions (T, J, 3) at ``times`` (offset and scale applied)."""
        r, p = self.raw_at(times)
        return r, p * self.scale + self.offset

    def precompute(self, times, shared: dict | None = None) -> None:
        """Evaluate FK at ``times`` once (rendering a whole clip); later look-ups at those times are free.

        ``shared`` maps (clip id, loop) to a cache already computed for another character with the same clip.
        """
        key = (id(self.clip), self.loop)
        if shared is not None and key in shared:
            self._cache = shared[key]
            return
        t = np.unique(self.wrap(times))
        if self._cache is None or not np.array_equal(self._cache[0], t):  # the same times: already done
            wp = self.clip.fk(t)
            for a in (t, wp.rotations, wp.positions):
                a.setflags(write=False)  # raw_one hands out views of these
            self._cache = (t, wp.rotations, wp.positions)
            self._cache_index = None
        if shared is not None:
            shared[key] = self._cache

    def pose(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (J, 4) and positions (J, 3) at one time."""
        r, p = self.world_at([time])
        return r[0], p[0]

    def all_positions(self, max_samples: int = 600, times=None) -> np.ndarray:
        """(T, J' + S, 3) world positions of the drawn joints, and of S sample vertices of the meshes (their
        extremes), over the clip or at ``times`` (at most ``max_samples``)."""
        ft = np.asarray(self.clip.frame_times if times is None else times, dtype=np.float64).reshape(-1)
        if len(ft) == 0:
            ft = np.array([self.clip.start])
        if len(ft) > max_samples:
            ft = ft[np.linspace(0, len(ft) - 1, max_samples).astype(int)]
        r, p = self.raw_at(ft)
        joints = p[:, ~self.hidden] * self.scale + self.offset
        if not self.meshes:
            return joints
        return np.concatenate([joints, self.mesh_points(r, p)], axis=1)

    def mesh_points(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """(T, S, 3) world positions (offset and scale applied) of the meshes' sample vertices in raw world
        poses (T, J, ·) — the points the camera frames a skinned figure by."""
        from ..skeleton.skeleton import WorldPose
        from .skinning import lbs_points, mesh_skin_matrices

        wp = WorldPose(rotations, positions)
        pts = [lbs_points(mesh_skin_matrices(m, wp), *smp) for m, smp in zip(self.meshes, self._samples, strict=True)]
        return np.concatenate(pts, axis=-2) * self.scale + self.offset

    def _mesh_colour(self, mesh):
        """The linear base colour a mesh is drawn in: the figure's for a plain mesh (the body), else None."""
        key = (id(mesh), str(self.color))
        cache = self.__dict__.setdefault("_colours", {})
        if key not in cache:
            cache[key] = tuple(_srgb_to_linear(parse_color(self.color))) if _plain(mesh) else None
        return cache[key]

    def model_matrix(self) -> np.ndarray:
        """(4, 4) placement of the figure in the scene: translation by ``offset`` after uniform ``scale``."""
        m = np.diag([self.scale, self.scale, self.scale, 1.0])
        m[:3, 3] = self.offset
        return m


def match_sizes(characters, ratio: float = 2.5) -> list[float] | None:
    """Show figures in different units (cm, m, inches) at the first one's size.

    When the largest :attr:`Character.size` exceeds ``ratio`` × the smallest, every figure after the first
    gets ``scale = size₀ / size`` (uniform, about the world origin) and ``size = size₀``; the desktop window,
    the renderer and the browser player (``quatrig play/render/serve/export-html A B``) all do this.

    Parameters
    ----------
    characters : sequence of Character
        Changed in place (``scale``, ``size``).
    ratio : float
        Largest size ratio shown as it is.

    Returns
    -------
    list of float or None
        The sizes before matching when figures were rescaled (for a note to the user), else None.

    Examples
    --------
    >>> from quatrig.skeleton import humanoid
    >>> from quatrig.anim import FrameClip
    >>> sk = humanoid()
    >>> rest = sk.rest_pose((1,)).rotations
    >>> chars = [Character(FrameClip(sk, rest)), Character(FrameClip(sk.replace(offsets=sk.offsets * 100), rest))]
    >>> [round(s, 2) for s in match_sizes(chars)], round(chars[1].scale, 6), chars[1].size == chars[0].size
    ([1.71, 171.0], 0.01, True)
    """
    sizes = [float(ch.size) for ch in characters]
    if len(sizes) < 2 or max(sizes) <= ratio * min(sizes):
        return None
    for ch in characters[1:]:
        ch.scale = sizes[0] / ch.size
        ch.size = sizes[0]
    return sizes


def _mesh_samples(mesh, n_random: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, joints and weights of a mesh's extreme vertices along 26 directions, plus a few at random."""
    pos = np.asarray(mesh.positions, dtype=np.float64)
    d = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)])
    pick = np.argmax(pos @ d.T, axis=0)
    rng = np.random.default_rng(0)
    pick = np.unique(np.concatenate([pick, rng.integers(0, len(pos), min(n_random, len(pos)))]))
    w = np.asarray(mesh.weights, dtype=np.float64)[pick]
    s = w.sum(axis=1, keepdims=True)
    j = np.asarray(mesh.joints, dtype=np.int64)[pick]
    w = np.where(s > 0, w / np.where(s > 0, s, 1.0), np.eye(w.shape[1])[0])
    return pos[pick], j, w


def _descendants(parents: np.ndarray, j: int) -> int:
    """How many joints lie below joint ``j`` (parents stored before children)."""
    below = np.zeros(len(parents), dtype=bool)
    for k in range(j + 1, len(parents)):
        p = parents[k]
        below[k] = p == j or (p >= 0 and below[p])
    return int(below.sum())


def reference_joints(parents: np.ndarray, positions: np.ndarray, size: float) -> np.ndarray:
    """(J,) bool: roots that are reference points rather than body joints (not drawn).

    From each root, a chain of joints with one child at zero distance is walked down (glTF rigs often
    stack an empty root node on an armature root); the joint reached is a reference point when it is
    far from all its children (more than a quarter of the figure), and either much farther than a typical
    bone or on the floor with them above it (e.g. under the hips): it, and the chain above it, are hidden.

    Examples
    --------
    >>> par = np.array([-1, 0, 1, 2, 2])           # root, a zero-length child, far hips, two legs
    >>> pos = np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0], [0.1, 0.9, 0], [-0.1, 0.9, 0]], float)
    >>> reference_joints(par, pos, 1.0)
    array([ True,  True, False, False, False])
    """
    parents = np.asarray(parents)
    hidden = np.zeros(len(parents), dtype=bool)
    child_bones = parents >= 0
    bones = np.linalg.norm(positions[child_bones] - positions[parents[child_bones]], axis=1)
    typical = float(np.median(bones[bones > 1e-9 * size])) if np.any(bones > 1e-9 * size) else 0.0
    for r in np.nonzero(parents < 0)[0]:
        chain = [int(r)]
        while True:
            kids = np.nonzero(parents == chain[-1])[0]
            if len(kids) == 1 and np.linalg.norm(positions[kids[0]] - positions[chain[-1]]) <= 1e-6 * size:
                chain.append(int(kids[0]))
                continue
            break
        j = chain[-1]
        kids = np.nonzero(parents == j)[0]
        d = np.linalg.norm(positions[kids] - positions[j], axis=1)
        if not len(kids) or not np.all(d > 0.25 * size):
            continue
        # far from its children compared to the other bones, or on the floor with the body above it
        on_floor = positions[j, 1] - positions[:, 1].min() < 0.05 * size
        above = np.all(positions[kids, 1] - positions[j, 1] > 0.2 * size)
        if np.all(d > 3.0 * typical) or (on_floor and above and _descendants(parents, j) >= 4):
            hidden[chain] = True
    return hidden


@dataclass
class Path:
    """A polyline drawn as a thin tube: points (N, 3) in world space.

    With ``times`` (N,) the path grows: only the points up to the current time are drawn (a trace).
    """

    points: np.ndarray
    color: object = "#ffffff"
    radius: float | None = None
    times: np.ndarray | None = None

    def __post_init__(self) -> None:
        self._color: np.ndarray | None = None
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        if self.times is not None:
            self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
            if self.times.shape != (len(self.points),):
                raise RenderError(f"path times must be ({len(self.points)},), got {self.times.shape}")

    def visible(self, time: float) -> np.ndarray:
        """The points drawn at ``time`` (all of them without ``times``; looping past the end)."""
        if self.times is None or len(self.times) == 0:
            return self.points
        t0, t1 = self.times[0], self.times[-1]
        if time > t1 and t1 > t0:
            time = t0 + float(np.mod(time - t0, t1 - t0))
        return self.points[: int(np.searchsorted(self.times, time + 1e-9, side="right"))]


@dataclass
class Label:
    """Text anchored at a world position (drawn on top, centred); ``text`` may be a function of the time."""

    position: np.ndarray
    text: object
    color: object = "#ffffff"
    size: int = 18


@dataclass
class Frame:
    """World-space geometry of one instant, ready for upload (all float32)."""

    bone_models: np.ndarray  # (B, 4, 4)
    bone_colors: np.ndarray  # (B, 4)
    joint_models: np.ndarray  # (N, 4, 4)
    joint_colors: np.ndarray  # (N, 4)
    tube_models: np.ndarray  # (M, 4, 4) axes and paths
    tube_colors: np.ndarray  # (M, 4)
    shadow_segments: np.ndarray  # (S, 7) a.xyz, b.xyz, radius
    names: list  # [(position (3,), text, colour (4,), priority)] (higher priority wins where names overlap)
    labels: list  # [Label]
    shadow_boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (C, 4) x0, z0, x1, z1 per figure
    #: skinned meshes: (mesh, palette (J, 5, 4) float32, model (4, 4), linear colour (4,) or None, dqs bool)
    skins: list = field(default_factory=list)
    mesh_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (S, 3) sample vertices (framing)
    bone_front: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (B,) drawn over the meshes
    joint_front: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (N,)


def _plain(mesh) -> bool:
    """True for a mesh drawn in its character's colour (so figures side by side stay apart): the generated body,
    a mesh with no material, or a plain white one with no texture."""
    m = getattr(mesh, "material", None)
    if m is None or getattr(m, "name", "") == "body":
        return True
    return getattr(m, "texture", None) is None and np.allclose(np.asarray(m.base_color, dtype=float), 1.0)


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """(4,) sRGB-encoded RGBA (alpha linear) → linear RGBA."""
    c = np.asarray(c, dtype=np.float64).copy()
    rgb = c[:3]
    c[:3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return c


def _translate_scale(pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
    m = np.zeros(pos.shape[:-1] + (4, 4))
    m[..., 0, 0] = m[..., 1, 1] = m[..., 2, 2] = radius
    m[..., :3, 3] = pos
    m[..., 3, 3] = 1.0
    return m


def _shade(color: np.ndarray, k: float) -> np.ndarray:
    c = color.copy()
    c[:3] = np.clip(c[:3] * k if k < 1 else c[:3] + (1 - c[:3]) * (k - 1), 0, 1)
    return c


_MINOR_JOINT = ("finger", "thumb", "index", "middle", "ring", "pinky", "little", "toe", "_end", "end site", "eye",
                "jaw", "tongue", "ear")  # fmt: skip


class _Layout:
    """What stays the same from frame to frame for a list of characters (index arrays, colours, radii)."""

    def __init__(self, characters) -> None:
        counts = np.array([len(ch.parents) for ch in characters], dtype=int)
        base = np.concatenate([[0], np.cumsum(counts)[:-1]])
        bp, bc_, bchar, bmin, bmax, beps, bshadow, bcol = [], [], [], [], [], [], [], []
        jidx, jrad, jcol, jchar, jnames, jprio, axl, scale = [], [], [], [], [], [], [], []
        for c, (ch, b0) in enumerate(zip(characters, base, strict=True)):
            par = ch.parents
            col = parse_color(ch.color)
            k, s = ch.thickness, ch.size
            kids = np.nonzero((par >= 0) & ~ch.hidden[np.maximum(par, 0)])[0]
            n = len(kids)
            bp.append(b0 + par[kids])
            bc_.append(b0 + kids)
            bchar.append(np.full(n, c))
            bmin.append(np.full(n, 0.016 * k * s))
            bmax.append(np.full(n, 0.028 * k * s))
            beps.append(np.full(n, 1e-6 * s))
            bshadow.append(np.full(n, 0.02 * s))
            bcol.append(np.broadcast_to(col, (n, 4)))
            joints = np.nonzero(~ch.end_sites & ~ch.hidden)[0]
            r = np.full(len(joints), 0.016 * k * s)
            r[par[joints] < 0] *= 1.4
            jidx.append(b0 + joints)
            jrad.append(r)
            jcol.append(np.broadcast_to(_shade(col, 1.35), (len(joints), 4)))
            jchar.append(np.full(len(joints), c))
            axl.append(np.full(len(joints), 0.07 * s))
            scale.append(np.full(len(par), ch.scale))
            names = ch.clip.skeleton.names
            jnames += [names[j] for j in joints]
            jprio.append(_name_priority(ch, joints))
        cat = np.concatenate
        self.counts = counts
        self.bone_parent, self.bone_child, self.bone_char = cat(bp), cat(bc_), cat(bchar)
        self.bone_min, self.bone_max, self.bone_eps, self.bone_shadow = cat(bmin), cat(bmax), cat(beps), cat(bshadow)
        self.bone_color = cat(bcol).reshape(-1, 4)
        self.joint, self.joint_radius, self.joint_char = cat(jidx), cat(jrad), cat(jchar)
        self.joint_color = cat(jcol).reshape(-1, 4)
        self.axis_length = cat(axl)
        self.joint_names = jnames
        self.joint_priority = cat(jprio)
        self.scale = cat(scale)[:, None]


def _name_priority(ch, joints: np.ndarray) -> np.ndarray:
    """Priority of each joint's name: roots first, then joints with long bones; fingers, toes and ends last."""
    first = ch.world_at(np.array([ch.clip.start]))[1][0]
    par = ch.parents
    reach = np.zeros(len(par))
    has = par >= 0
    seg = np.linalg.norm(first[has] - first[par[has]], axis=1)
    np.maximum.at(reach, np.nonzero(has)[0], seg)  # bone to the parent
    np.maximum.at(reach, par[has], seg)  # bones to the children
    prio = reach[joints] / max(ch.size, 1e-12)
    prio[par[joints] < 0] = 10.0
    names = [ch.clip.skeleton.names[j].lower() for j in joints]
    minor = np.array([any(m in n for m in _MINOR_JOINT) for n in names], dtype=bool)
    return np.where(minor, prio - 5.0, prio)


def _shadow_boxes(seg: np.ndarray, owner: np.ndarray, n: int, ground_y: float) -> np.ndarray:
    """(n, 4) x0, z0, x1, z1 of each character's contact-shadow footprint (as the shadow shader spreads it)."""
    h = np.maximum(np.minimum(seg[:, 1], seg[:, 4]) - ground_y, 0.0)
    soft = seg[:, 6] * 2.0 + 0.6 * h
    lo = np.minimum(seg[:, [0, 2]], seg[:, [3, 5]]) - soft[:, None]
    hi = np.maximum(seg[:, [0, 2]], seg[:, [3, 5]]) + soft[:, None]
    out = np.empty((n, 4))
    out[:, :2], out[:, 2:] = np.inf, -np.inf
    np.minimum.at(out[:, :2], owner, lo)
    np.maximum.at(out[:, 2:], owner, hi)
    return out[np.all(np.isfinite(out), axis=1)]


class Scene:
    """Characters plus paths and labels, and what to show.

    Parameters
    ----------
    characters : sequence of Character or Clip
        Clips are wrapped in :class:`Character` with palette colours.
    show_axes, show_names, show_grid, show_shadows : bool
        Local joint axes (red X, green Y, blue Z), joint names, the ground grid, contact shadows.
    paths, labels : sequences of :class:`Path`, :class:`Label`
    skin : {'dqs', 'lbs'}
        How the GPU skins the characters' meshes: dual-quaternion (Kavan 2008) or linear blend skinning.
    show_bones : bool
        Draw the skeleton of characters that have meshes too, over the mesh (seen through it).  Characters
        without a mesh always show their bones.
    show_meshes : bool
        Draw the characters' meshes (False: bones only).
    """

    def __init__(self, characters=(), *, show_axes: bool = False, show_names: bool = False, show_grid: bool = True,
                 show_shadows: bool = True, paths=(), labels=(), title: str = "", skin: str = "dqs",
                 show_bones: bool = False, show_meshes: bool = True) -> None:  # fmt: skip
        self.characters: list[Character] = []
        for c in characters:
            self.add(c)
        self.skin = skin
        self.show_bones = show_bones
        self.show_meshes = show_meshes
        self.show_axes = show_axes
        self.show_names = show_names
        self.show_grid = show_grid
        self.show_shadows = show_shadows
        self.paths: list[Path] = list(paths)
        self.labels: list[Label] = list(labels)
        self.title = title
        #: (yaw, pitch) in radians of the default camera.
        self.view_angles = (np.radians(28.0), np.radians(14.0))
        #: How much room the default camera leaves around the motion's bounding box.
        self.margin = 1.02
        self.background_top = np.array([0.30, 0.34, 0.40])
        self.background_bottom = np.array([0.10, 0.11, 0.13])
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None
        self._layout_cache: tuple | None = None

    def add(self, character, **kw) -> Character:
        """Add a Character (or wrap a Clip in one with ``**kw``); returns it."""
        if not isinstance(character, Character):
            character = Character(character, **kw)
        if character.color is None:
            character.color = PALETTE[len(self.characters) % len(PALETTE)]
        self.characters.append(character)
        self._bounds = None
        return character

    def arrange(self, gap: float | None = None) -> None:
        """Stand the characters side by side along X (by their footprints over the whole clip), row centred."""
        if len(self.characters) < 2:
            return
        gap = 0.3 * self.size if gap is None else float(gap)
        spans = []
        for ch in self.characters:
            p = ch.all_positions(120).reshape(-1, 3) - ch.offset
            spans.append((p[:, 0].min(), p[:, 0].max(), (p[:, 2].min() + p[:, 2].max()) / 2))
        x = 0.0
        for ch, (x0, x1, zc) in zip(self.characters, spans, strict=True):
            ch.offset = np.array([x - x0, 0.0, -zc])
            x += (x1 - x0) + gap
        shift = (x - gap) / 2.0
        for ch in self.characters:
            ch.offset[0] -= shift
            ch._cache = None
        self._bounds = None

    @property
    def skin(self) -> str:
        """'dqs' or 'lbs': how meshes are skinned."""
        return self._skin

    @skin.setter
    def skin(self, value: str) -> None:
        v = str(value).lower()
        if v not in ("dqs", "lbs"):
            raise RenderError(f"skin must be 'dqs' or 'lbs', got {value!r}")
        self._skin = v

    @property
    def has_meshes(self) -> bool:
        """True when some character has a mesh."""
        return any(ch.meshes for ch in self.characters)

    # -- time -----------------------------------------------------------------------------------
    @property
    def start(self) -> float:
        return min((c.clip.start for c in self.characters), default=0.0)

    @property
    def end(self) -> float:
        return max((c.clip.end for c in self.characters), default=0.0)

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def fps(self) -> float:
        """Highest frame rate among the characters' clips (30 for keyframe-only scenes)."""
        rates = [float(getattr(c.clip, "fps", 0) or 0) for c in self.characters]
        return max(rates + [0.0]) or 30.0

    # -- space ----------------------------------------------------------------------------------
    def bounds(self, times=None) -> tuple[np.ndarray, np.ndarray]:
        """(lo (3,), hi (3,)) of every drawn joint over every clip (or at scene ``times``), paths and labels too."""
        if times is not None:
            return self._bounds_of(times)
        if self._bounds is None:
            self._bounds = self._bounds_of(None)
        return self._bounds

    def _bounds_of(self, times) -> tuple[np.ndarray, np.ndarray]:
        pts = [c.all_positions(times=times).reshape(-1, 3) for c in self.characters]
        pts += [p.points for p in self.paths if len(p.points)]
        pts += [np.asarray(lb.position, dtype=np.float64).reshape(1, 3) for lb in self.labels]
        if not pts:
            allp = np.array([[-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]])
        else:
            allp = np.concatenate(pts)
            allp = allp[np.all(np.isfinite(allp), axis=1)]
            if len(allp) == 0:
                raise RenderError("the clip has no finite joint positions to draw")
        return allp.min(axis=0), allp.max(axis=0)

    @property
    def size(self) -> float:
        """Typical figure size: the largest character's extent (or the scene's, without characters)."""
        if self.characters:
            return max(c.size for c in self.characters)
        lo, hi = self.bounds()
        return float(max(np.ptp(np.stack([lo, hi]), axis=0).max(), 1e-3))

    def ground(self) -> tuple[float, np.ndarray, float]:
        """Ground height, centre (x, z) and half extent of the ground square."""
        lo, hi = self.bounds()
        ground_y = float(lo[1]) if self.characters else 0.0
        centre = np.array([(lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2])
        half = float(max(np.max(hi[[0, 2]] - lo[[0, 2]]) * 0.9, 2.5 * self.size))
        return ground_y, centre, half

    def grid_spacing(self) -> float:
        """Minor grid spacing: a 1-2-5 number near a fifth of the figure size."""
        s = self.size / 5.0
        e = 10.0 ** np.floor(np.log10(s))
        for m in (1.0, 2.0, 5.0, 10.0):
            if m * e >= s * 0.7:
                return float(m * e)
        return float(10 * e)  # pragma: no cover

    # -- geometry -------------------------------------------------------------------------------
    def precompute(self, times) -> None:
        """Evaluate every clip's FK at scene ``times`` once (characters sharing a clip share it too)."""
        shared: dict = {}
        for ch in self.characters:
            ch.precompute(times, shared)

    def _layout(self) -> _Layout:
        key = tuple((id(ch), id(ch.clip), str(ch.color), ch.thickness, ch.size, ch.hidden.tobytes())
                    for ch in self.characters)  # fmt: skip
        if self._layout_cache is None or self._layout_cache[0] != key:
            self._layout_cache = (key, _Layout(self.characters))
        return self._layout_cache[1]

    def _raw(self, time: float) -> list:
        """Per character: (clip time, raw world rotations (J, 4), positions (J, 3)) at scene ``time`` — one FK
        look-up per character and frame, shared by the bones and the skinned meshes (and by the characters
        showing the same clip at the same time)."""
        seen: dict = {}
        out = []
        for ch in self.characters:
            key = (id(ch.clip), ch.loop)
            if key not in seen:
                seen[key] = ch.raw_one(time)
            out.append(seen[key])
        return out

    def _world(self, time: float, raw: list | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Concatenated world rotations (ΣJ, 4) and positions (ΣJ, 3) of all characters at ``time``."""
        raw = self._raw(time) if raw is None else raw
        if not raw:
            return np.zeros((0, 4)), np.zeros((0, 3))
        lay = self._layout()
        offsets = np.repeat(np.array([ch.offset for ch in self.characters]), lay.counts, axis=0)
        return np.concatenate([r for _, r, _ in raw]), np.concatenate([p for *_, p in raw]) * lay.scale + offsets

    def frame(self, time: float, pixel_size: float | None = None) -> Frame:
        """World-space instances of everything at ``time`` (seconds).

        ``pixel_size`` (world units per pixel near the figures) gives the local axes a minimum on-screen length.
        """
        from .meshes import bone_frames

        f32 = np.float32
        tm, tc = [], []
        names: list = []
        boxes = np.zeros((0, 4))
        skins: list = []
        mesh_pts = np.zeros((0, 3))
        bone_front = joint_front = np.zeros(0, bool)
        if self.characters:
            lay = self._layout()
            raw = self._raw(time)
            rot, pos = self._world(time, raw)
            skins, mesh_pts, skinned = self._skins(time, raw)
            # per character: 0 bones hidden (mesh shown), 1 bones as usual, 2 bones drawn over the mesh
            mode = np.where(skinned, 2 if self.show_bones else 0, 1)
            head, tail = pos[lay.bone_parent], pos[lay.bone_child]
            length = np.linalg.norm(tail - head, axis=1)
            keep = length > lay.bone_eps
            bp, head, tail, length = lay.bone_parent[keep], head[keep], tail[keep], length[keep]
            # half-width of the waist: Blender's 0.1·length, kept between 1.6 % and 2.8 % of the figure size
            half = np.clip(0.1 * length, np.minimum(lay.bone_min[keep], 0.3 * length), lay.bone_max[keep])
            width = half / (0.1 * np.maximum(length, 1e-12))
            jpos = pos[lay.joint]
            bmode, jmode = mode[lay.bone_char[keep]], mode[lay.joint_char]
            # instances only for the bones and joints drawn (a character's mesh hides its bones)
            bd, jd = bmode > 0, jmode > 0
            bm = bone_frames(head[bd], tail[bd], rot[bp[bd]], width[bd]) if bd.any() else np.zeros((0, 4, 4))
            bc = lay.bone_color[keep][bd]
            jm = _translate_scale(jpos[jd], lay.joint_radius[jd])
            jc = lay.joint_color[jd]
            sh = np.concatenate([
                np.concatenate([head, tail, lay.bone_shadow[keep, None]], axis=1),
                np.concatenate([jpos, jpos, lay.joint_radius[:, None]], axis=1),
            ])  # fmt: skip
            owner = np.concatenate([lay.bone_char[keep], lay.joint_char])
            # parts high above the ground cast next to nothing (the shader weighs by exp(-h / 0.35 size)): skip them
            ground_y = self.ground()[0]
            low = np.minimum(sh[:, 1], sh[:, 4]) - ground_y < 0.35 * self.size * 1.2
            sh, owner = sh[low], owner[low]
            boxes = _shadow_boxes(sh, owner, len(self.characters), ground_y)
            if self.show_axes:
                from ..quat import rotate

                L = lay.axis_length
                if pixel_size is not None:
                    L = np.maximum(L, 28.0 * pixel_size)
                tips = jpos[:, None, :] + L[:, None, None] * rotate(rot[lay.joint][:, None, :], np.eye(3))
                for k, axc in enumerate(([0.9, 0.2, 0.2, 1.0], [0.3, 0.85, 0.3, 1.0], [0.25, 0.45, 1.0, 1.0])):
                    tm.append(bone_frames(jpos, tips[:, k], None, 0.045))
                    tc.append(np.broadcast_to(np.array(axc), (len(jpos), 4)))
            if self.show_names:
                white = np.ones(4)
                names = [(jpos[k], lay.joint_names[k], white, lay.joint_priority[k]) for k in range(len(jpos))]
            # the shadows above come from every bone; hidden bones only have no instances
            bone_front, joint_front = bmode[bd] == 2, jmode[jd] == 2
            if bone_front.any() or joint_front.any():  # thin bones over the mesh (it stays visible)
                bm, jm, bc, jc = bm.copy(), jm.copy(), bc.copy(), jc.copy()
                bm[bone_front, :3, 0] *= 0.4
                bm[bone_front, :3, 2] *= 0.4
                jm[joint_front, :3, :3] *= 0.5
                # over a mesh drawn in the figure's colour (the body) the bones are lighter; over a textured
                # or coloured mesh they keep the figure's colour
                plain = np.array([bool(ch.meshes) and all(_plain(m) for m in ch.meshes) for ch in self.characters])
                lb = bone_front & plain[lay.bone_char[keep][bd]]
                lj = joint_front & plain[lay.joint_char[jd]]
                bc[lb, :3] = 0.55 + 0.45 * bc[lb, :3]
                jc[lj, :3] = 0.7 + 0.3 * jc[lj, :3]
        else:
            bm, bc, jm, jc, sh = (np.zeros((0, 4, 4)), np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4)),
                                  np.zeros((0, 7)))  # fmt: skip
        for p in self.paths:
            pts = p.visible(time)
            if len(pts) < 2:
                continue
            a, b = pts[:-1], pts[1:]
            ok = np.linalg.norm(b - a, axis=1) > 1e-9
            a, b = a[ok], b[ok]
            radius = p.radius if p.radius is not None else 0.006 * self.size
            lengths = np.linalg.norm(b - a, axis=1)
            tm.append(bone_frames(a, b, None, radius / np.maximum(lengths, 1e-12)))
            if p._color is None:
                p._color = parse_color(p.color)
            tc.append(np.broadcast_to(p._color, (len(a), 4)))
        tmodels = np.concatenate(tm).astype(f32) if tm else np.zeros((0, 4, 4), f32)
        tcolors = np.concatenate(tc).astype(f32) if tc else np.zeros((0, 4), f32)
        labels = [lb if not callable(lb.text) else Label(lb.position, lb.text(time), lb.color, lb.size)
                  for lb in self.labels]  # fmt: skip
        return Frame(bm.astype(f32), bc.astype(f32), jm.astype(f32), jc.astype(f32), tmodels, tcolors,
                     sh.astype(f32), names, labels, boxes, skins, mesh_pts, bone_front, joint_front)  # fmt: skip

    def _skins(self, time: float, raw: list | None = None) -> tuple[list, np.ndarray, np.ndarray]:
        """The skinned meshes to draw at ``time``: palettes, sample points, and which characters have them."""
        from ..skeleton.skeleton import WorldPose
        from .skinning import lbs_points, mesh_skin_dualquats, mesh_skin_matrices, palette_texels

        skinned = np.zeros(len(self.characters), bool)
        if not self.show_meshes:
            return [], np.zeros((0, 3)), skinned
        raw = self._raw(time) if raw is None else raw
        specs, seen, todo = [], {}, {}
        for c, ch in enumerate(self.characters):
            if not ch.meshes:
                continue
            skinned[c] = True
            t, r, p = raw[c]
            model = ch.model_matrix()
            dqs = (ch.skin or self.skin) == "dqs"
            for mesh, smp in zip(ch.meshes, ch._samples, strict=True):
                key = (id(mesh), id(ch.clip), t)  # characters sharing a clip and a mesh share the palette
                if key not in seen:
                    seen[key] = None
                    job = todo.setdefault(id(mesh), {"mesh": mesh, "samples": smp, "keys": [], "r": [], "p": []})
                    job["keys"].append(key)
                    job["r"].append(r)
                    job["p"].append(p)
                specs.append((mesh, key, model, ch._mesh_colour(mesh), dqs, ch.scale, ch.offset))
        # one batched evaluation per mesh: the palettes and framing points of all its poses at once
        for job in todo.values():
            wp = WorldPose(np.stack(job["r"]), np.stack(job["p"]))
            m = mesh_skin_matrices(job["mesh"], wp)
            palettes = palette_texels(m, mesh_skin_dualquats(job["mesh"], wp, m))
            points = lbs_points(m, *job["samples"])
            for k, key in enumerate(job["keys"]):
                seen[key] = (palettes[k], points[k])
        items, pts = [], []
        for mesh, key, model, colour, dqs, scale, offset in specs:
            palette, points = seen[key]
            items.append((mesh, palette, model, colour, dqs))
            pts.append(points * scale + offset)
        return items, (np.concatenate(pts) if pts else np.zeros((0, 3))), skinned

    def camera_for(self, aspect: float = 16 / 9, times=None, yaw: float | None = None, pitch: float | None = None):
        """A camera at the scene's view angles (or ``yaw``/``pitch``) framing the motion at ``times`` (default all)."""
        from .camera import Camera

        lo, hi = self.bounds(times)
        cam = Camera(
            yaw=self.view_angles[0] if yaw is None else yaw, pitch=self.view_angles[1] if pitch is None else pitch
        )
        return cam.frame(np.stack([lo, hi]), aspect, margin=self.margin)

    def default_camera(self, aspect: float = 16 / 9):
        """A camera a little to the figure's right and above, framing the whole motion."""
        return self.camera_for(aspect)
