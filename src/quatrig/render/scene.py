"""What to draw: characters (a clip, a colour, a place), traced paths, labels, display toggles.

Pure numpy: a :class:`Scene` turns a time into world-space geometry (:class:`Frame`), which the
renderer uploads.  Several characters share one scene, each with its own clip and colour.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..anim import Clip
from ..errors import RenderError

__all__ = ["Character", "Path", "Label", "Scene", "PALETTE", "parse_color"]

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
    """

    clip: Clip
    color: object = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    loop: bool = True
    name: str = ""
    scale: float = 1.0
    thickness: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.clip, Clip):
            raise RenderError(f"a Character needs a quatrig Clip, got {type(self.clip).__name__}")
        self.offset = np.asarray(self.offset, dtype=np.float64).reshape(3)
        sk = self.clip.skeleton
        self.parents = np.asarray(sk.parents)
        self.end_sites = np.asarray(getattr(sk, "end_sites", np.zeros(len(sk), bool)), dtype=bool)
        self.name = self.name or self.clip.name
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        first = self.world_at(np.array([self.clip.start]))[1][0]
        #: Figure size (largest extent of the first pose), used for joint and bone thickness.
        self.size = float(max(np.ptp(first, axis=0).max(), 1e-3))
        # A root far from all its children is a reference point (e.g. on the floor under the hips), not a
        # body joint: its bones and sphere are not drawn.
        self.hidden = np.zeros(len(sk), dtype=bool)
        bones = np.linalg.norm(first[self.parents >= 0] - first[self.parents[self.parents >= 0]], axis=1)
        typical = float(np.median(bones)) if len(bones) else 0.0
        for r in np.nonzero(self.parents < 0)[0]:
            kids = np.nonzero(self.parents == r)[0]
            d = np.linalg.norm(first[kids] - first[r], axis=1)
            if len(kids) and np.all(d > 0.25 * self.size) and np.all(d > 3.0 * typical):
                self.hidden[r] = True
        if self.hidden.any():
            self.size = float(max(np.ptp(first[~self.hidden], axis=0).max(), 1e-3))

    def world_at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (T, J, 4) and positions (T, J, 3) at ``times`` (offset applied)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        c = self.clip
        if self.loop and c.duration > 0:  # wrap only past the end: the end time itself shows the last frame
            t = np.where(t > c.end, c.start + np.mod(t - c.start, c.duration), t)
        wp = c.fk(t)
        return wp.rotations, wp.positions * self.scale + self.offset

    def precompute(self, times) -> None:
        """Evaluate FK at ``times`` once (rendering a whole clip); :meth:`world_at` then looks up."""
        t = np.asarray(times, dtype=np.float64)
        r, p = self.world_at(t)
        self._cache = (t, r, p)

    def pose(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (J, 4) and positions (J, 3) at one time."""
        if self._cache is not None:
            t, r, p = self._cache
            k = int(np.searchsorted(t, time))
            for i in (k, k - 1):
                if 0 <= i < len(t) and abs(t[i] - time) < 1e-9:
                    return r[i], p[i]
        r, p = self.world_at([time])
        return r[0], p[0]

    def all_positions(self, max_samples: int = 600) -> np.ndarray:
        """(T, J', 3) world positions of the drawn joints over the clip (at most ``max_samples`` times)."""
        ft = np.asarray(self.clip.frame_times, dtype=np.float64)
        if len(ft) == 0:
            ft = np.array([self.clip.start])
        if len(ft) > max_samples:
            ft = ft[np.linspace(0, len(ft) - 1, max_samples).astype(int)]
        return self.world_at(ft)[1][:, ~self.hidden]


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
    """Text anchored at a world position (drawn on top, centred)."""

    position: np.ndarray
    text: str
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
    names: list  # [(position (3,), text, colour (4,))]
    labels: list  # [Label]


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


class Scene:
    """Characters plus paths and labels, and what to show.

    Parameters
    ----------
    characters : sequence of Character or Clip
        Clips are wrapped in :class:`Character` with palette colours.
    show_axes, show_names, show_grid, show_shadows : bool
        Local joint axes (red X, green Y, blue Z), joint names, the ground grid, contact shadows.
    paths, labels : sequences of :class:`Path`, :class:`Label`
    """

    def __init__(self, characters=(), *, show_axes: bool = False, show_names: bool = False, show_grid: bool = True,
                 show_shadows: bool = True, paths=(), labels=(), title: str = "") -> None:  # fmt: skip
        self.characters: list[Character] = []
        for c in characters:
            self.add(c)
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
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo (3,), hi (3,)) of every world position over every clip, paths and labels included."""
        if self._bounds is None:
            pts = [c.all_positions().reshape(-1, 3) for c in self.characters]
            pts += [p.points for p in self.paths if len(p.points)]
            pts += [np.asarray(lb.position, dtype=np.float64).reshape(1, 3) for lb in self.labels]
            if not pts:
                allp = np.array([[-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]])
            else:
                allp = np.concatenate(pts)
                allp = allp[np.all(np.isfinite(allp), axis=1)]
                if len(allp) == 0:
                    raise RenderError("the clip has no finite joint positions to draw")
            self._bounds = (allp.min(axis=0), allp.max(axis=0))
        return self._bounds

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
    def frame(self, time: float) -> Frame:
        """World-space instances of everything at ``time`` (seconds)."""
        bm, bc, jm, jc, tm, tc, sh, names = [], [], [], [], [], [], [], []
        from .meshes import bone_frames

        for ch in self.characters:
            rot, pos = ch.pose(time)
            col = parse_color(ch.color)
            par = ch.parents
            kids = np.nonzero((par >= 0) & ~ch.hidden[np.maximum(par, 0)])[0]
            head, tail = pos[par[kids]], pos[kids]
            length = np.linalg.norm(tail - head, axis=1)
            keep = length > 1e-6 * ch.size
            kids, head, tail, length = kids[keep], head[keep], tail[keep], length[keep]
            # half-width of the waist: Blender's 0.1·length, kept between 1.6 % and 2.8 % of the figure size
            k = ch.thickness
            half = np.clip(0.1 * length, np.minimum(0.016 * k * ch.size, 0.3 * length), 0.028 * k * ch.size)
            width = half / (0.1 * np.maximum(length, 1e-12))
            bm.append(bone_frames(head, tail, rot[par[kids]], width))
            bc.append(np.repeat(col[None], len(kids), axis=0))
            joints = np.nonzero(~ch.end_sites & ~ch.hidden)[0]
            r = np.full(len(joints), 0.016 * k * ch.size)
            r[par[joints] < 0] *= 1.4
            jm.append(_translate_scale(pos[joints], r))
            jc.append(np.repeat(_shade(col, 1.35)[None], len(joints), axis=0))
            rad = 0.02 * ch.size
            sh.append(np.concatenate([head, tail, np.full((len(kids), 1), rad)], axis=1))
            sh.append(np.concatenate([pos[joints], pos[joints], r[:, None]], axis=1))
            if self.show_axes:
                from ..quat import rotate

                L = 0.07 * ch.size
                for k, axc in enumerate(([0.9, 0.2, 0.2, 1.0], [0.3, 0.85, 0.3, 1.0], [0.25, 0.45, 1.0, 1.0])):
                    e = np.zeros(3)
                    e[k] = 1.0
                    tip = pos[joints] + L * rotate(rot[joints], e)
                    tm.append(bone_frames(pos[joints], tip, None, 0.045))
                    tc.append(np.repeat(np.array([axc]), len(joints), axis=0))
            if self.show_names:
                for j in joints:
                    names.append((pos[j], ch.clip.skeleton.names[j], np.array([1.0, 1.0, 1.0, 1.0])))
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
            tc.append(np.repeat(parse_color(p.color)[None], len(a), axis=0))

        def cat(xs, shape):
            xs = [x for x in xs if len(x)]
            return np.concatenate(xs).astype(np.float32) if xs else np.zeros((0,) + shape, np.float32)

        return Frame(cat(bm, (4, 4)), cat(bc, (4,)), cat(jm, (4, 4)), cat(jc, (4,)), cat(tm, (4, 4)),
                     cat(tc, (4,)), cat(sh, (7,)), names, list(self.labels))  # fmt: skip

    def default_camera(self, aspect: float = 16 / 9):
        """A camera a little to the figure's right and above, framing the whole motion."""
        from .camera import Camera

        lo, hi = self.bounds()
        cam = Camera(yaw=self.view_angles[0], pitch=self.view_angles[1])
        return cam.frame(np.stack([lo, hi]), aspect, margin=self.margin)
