"""Clips: a skeleton plus how its pose changes in time.

Two storages, one interface:

- :class:`FrameClip` — dense frames at a fixed rate (motion capture, BVH);
- :class:`KeyframeClip` — per-joint keyframe tracks (glTF, timelines, reduced clips).

Both give ``sample(times)`` → :class:`~quatrig.skeleton.Pose`, ``fk()`` and
``world_positions()``, ``duration``.  Playback state (current time, speed,
loop) lives in players and viewers, never in a clip.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .. import _kernels
from ..errors import QuatrigError
from ..quat.interp import unroll
from ..skeleton import Pose, Skeleton, WorldPose
from .interpolants import Cubic, Linear, Step, StepLeft, _slerp_unit, _slerp_unit_np, hermite_basis
from .tracks import Track

__all__ = ["Clip", "FrameClip", "KeyframeClip"]


#: A KeyframeClip whose keys lie on a grid of this rate or more (1/s) is sampled motion (a capture exported to
#: glTF: a key every 1/24 … 1/120 s): ``to_frames()`` keeps its rate.  Sparser keys are authored poses,
#: sampled at 30 fps by default so that their interpolation between keys is kept.
DENSE_KEY_RATE = 24.0


def _grid_rate(step: float) -> float:
    """Keys per second of a key grid ``step`` seconds apart; a rate within 10⁻⁴ of a whole number is that number
    (glTF stores float32 times, BVH rounded frame times)."""
    rate = 1.0 / step
    return float(np.round(rate)) if abs(rate - np.round(rate)) <= 1e-4 * rate else rate


class Clip:
    """What every clip offers; see :class:`FrameClip` and :class:`KeyframeClip`."""

    skeleton: Skeleton
    name: str
    metadata: dict
    #: skinned meshes bound to the skeleton (``quatrig.mesh.SkinnedMesh``), kept by every clip operation
    meshes: tuple = ()

    # subclasses define: start, end, _sample(t (T,)) -> Pose (T, J, ·), frame_times
    @property
    def start(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def end(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample/key."""
        return self.end - self.start

    @property
    def names(self) -> tuple[str, ...]:
        return self.skeleton.names

    @property
    def frame_times(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _wrap(self, t: np.ndarray, loop: bool) -> np.ndarray:
        if loop and self.duration > 0:
            return self.start + np.mod(t - self.start, self.duration)
        return np.clip(t, self.start, self.end)

    def sample(self, times, loop: bool = False) -> Pose:
        """Local pose at ``times``.

        Parameters
        ----------
        times : float or (...) array_like
            Seconds, any shape.  Outside [start, end] times clamp to the ends; with
            ``loop=True`` they wrap with **period = duration** (end - start):
            t ↦ start + (t - start) mod duration, as three.js and glTF players do.
            So ``sample(end, loop=True)`` is the pose at ``start``: a cyclic clip
            (mocap or a timeline that returns to its first pose) has its last frame
            equal to its first, and playing it looped repeats that pose once per cycle.

        Returns
        -------
        Pose
            rotations (..., J, 4) and translations (..., J, 3), the leading axes those
            of ``times``; (J, ·) for a scalar time.

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> clip = KeyframeClip(humanoid(), translations={"Hips": Track([0, 2], [[0, 0, 0], [2, 0, 0]])})
        >>> clip.sample(0.5).translations.shape, clip.sample([[0.5, 1.0, 3.0]]).translations[..., 0, 0]
        ((31, 3), array([[0.5, 1. , 2. ]]))
        >>> clip.sample([1.5, 2.0, 2.5], loop=True).translations[:, 0, 0]  # period = duration = 2 s
        array([1.5, 0. , 0.5])
        """
        t = np.asarray(times, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise QuatrigError("sample times must be finite")
        shape = t.shape
        pose = self._sample(self._wrap(t.reshape(-1), loop))
        j = len(self.skeleton)
        return Pose(pose.rotations.reshape(shape + (j, 4)), pose.translations.reshape(shape + (j, 3)))

    def fk(self, times=None, loop: bool = False) -> WorldPose:
        """World rotations (..., J, 4) and positions (..., J, 3) at ``times`` (any shape; default: its frames)."""
        if times is None:
            pose = self._pose_at_frames()
        else:
            pose = self.sample(times, loop)
        return self.skeleton.fk(pose.rotations, pose.translations)

    def world_positions(self, times=None, loop: bool = False) -> np.ndarray:
        """(..., J, 3) world joint positions at ``times`` (any shape; default: the clip's frames)."""
        return self.fk(times, loop).positions

    def _pose_at_frames(self) -> Pose:
        return self.sample(self.frame_times)

    def to_frames(self, fps: float | None = None) -> FrameClip:
        """This clip as dense frames at ``fps`` (default: its own rate — a FrameClip's fps, a KeyframeClip's
        :attr:`~KeyframeClip.key_rate` when it is :data:`DENSE_KEY_RATE` or more (sampled motion) — or 30).

        Frames at start, start + 1/fps, …: ⌈duration·fps⌉ + 1 of them, the times
        clamped to ``end``, so the last frame is always the pose at ``end`` (when
        the duration is not a multiple of 1/fps the result is up to 1/fps longer,
        holding that final pose).  Sampled motion at its own rate (``fps`` not
        given, or given as its :attr:`~KeyframeClip.key_rate`) gets one frame per key, at the key times.

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> clip = KeyframeClip(humanoid(), translations={"Hips": Track([0, 1.05], [[0, 0, 0], [1, 0, 0]])})
        >>> f = clip.to_frames(10)
        >>> len(f), f.translations[-1, 0].tolist()
        (12, [1.0, 0.0, 0.0])
        """
        key_step = getattr(self, "_key_step", None) if getattr(self, "fps", None) is None else None
        step = key_step() if key_step is not None else None
        if step is not None:
            rate = _grid_rate(step)
            if fps == rate if fps else rate >= DENSE_KEY_RATE:
                # its own keys: one frame per key, at the key times (key_rate may be rounded: 1/0.0416667 s
                # is 24, and 100 of those steps would be 100.0001 frames at 24/s, one too many after ⌈ ⌉)
                fps = rate
            else:
                step = None
        fps = float(fps or getattr(self, "fps", None) or 30.0)
        if fps <= 0 or not np.isfinite(fps):
            raise QuatrigError(f"fps must be a positive number, got {fps}")
        if step is not None:
            n = max(1, round(self.duration / step) + 1)
            t = self.start + np.arange(n) * step
        else:
            n = max(1, int(np.ceil(self.duration * fps - 1e-9)) + 1)
            t = self.start + np.arange(n) / fps
        pose = self._sample(np.clip(t, self.start, self.end))
        from ..quat.interp import unroll

        return FrameClip(self.skeleton, unroll(pose.rotations), pose.translations, fps=fps, start=self.start,
                         name=self.name, metadata=dict(self.metadata), meshes=self.meshes)  # fmt: skip

    def resample(self, fps: float) -> FrameClip:
        """Dense frames at a new rate (slerp between the old samples/keys); the last frame is the pose at
        ``end`` (see :meth:`to_frames`)."""
        return self.to_frames(fps)

    # ------------------------------------------------------------------ editing (each returns a new clip)
    def slice(self, t0: float, t1: float) -> Clip:
        """The part between ``t0`` and ``t1`` seconds; see :func:`quatrig.anim.edit.slice_clip`."""
        from .edit import slice_clip

        return slice_clip(self, t0, t1)

    def reverse(self) -> Clip:
        """Played backwards over the same span; see :func:`quatrig.anim.edit.reverse`."""
        from .edit import reverse

        return reverse(self)

    def scale_time(self, factor: float) -> Clip:
        """Time stretched by ``factor`` (2 = half speed); see :func:`quatrig.anim.edit.scale_time`."""
        from .edit import scale_time

        return scale_time(self, factor)

    def shift(self, dt: float) -> Clip:
        """Moved in time by ``dt`` seconds."""
        from .edit import shift

        return shift(self, dt)

    def then(self, *others: Clip, fps: float | None = None) -> FrameClip:
        """This clip followed by ``others``; see :func:`quatrig.anim.edit.concatenate`."""
        from .edit import concatenate

        return concatenate([self, *others], fps=fps)

    def trim_idle(self, threshold: float | None = None, *, keep: float = 0.0, joints=None) -> FrameClip:
        """Without the still frames at both ends; see :func:`quatrig.retarget.idle.trim_idle`."""
        from ..retarget.idle import trim_idle

        return trim_idle(self, threshold, keep=keep, joints=joints)

    def show(self, **options):
        """Play this clip in a Jupyter notebook (``quatrig.web.show``; needs ``pip install quatrig[notebook]``)."""
        from ..web.widget import show

        return show(self, **options)

    def reduce(self, tolerance: float) -> KeyframeClip:
        """Fewer keys, every joint's world position within ``tolerance`` at every original frame.

        See :func:`quatrig.anim.reduce.reduce_clip`; the result's ``.reduction`` (also
        ``metadata['reduction']``) tells the ratio of keys kept and the error reached.
        """
        from .reduce import reduce_clip

        return reduce_clip(self, tolerance)


def _meshes(meshes) -> tuple:
    """``meshes`` as a tuple of SkinnedMesh (checked)."""
    from ..mesh import SkinnedMesh

    out = tuple(meshes or ())
    for k, m in enumerate(out):
        if not isinstance(m, SkinnedMesh):
            raise QuatrigError(f"meshes[{k}] is a {type(m).__name__}, expected a SkinnedMesh")
    return out


class FrameClip(Clip):
    """Dense frames at a fixed rate, as motion capture stores them.

    Parameters
    ----------
    skeleton : Skeleton
    rotations : (F, J, 4) array_like, (w, x, y, z)
        Local rotations per frame (normalized here).
    translations : (F, J, 3) array_like, optional
        Local translations per frame; default: the rest offsets every frame.
    fps : float
        Frames per second.
    start : float
        Time of frame 0 in seconds.
    name : str
    metadata : dict, optional
        Format-specific extras (e.g. ``metadata['bvh']['channels']``).
    interpolation : {'linear', 'step'}
        How :meth:`sample` fills between frames.
    meshes : sequence of SkinnedMesh, optional
        Meshes skinned to ``skeleton`` (``clip.meshes``, a tuple; kept by slicing, resampling …).

    Examples
    --------
    >>> from quatrig.skeleton import humanoid
    >>> sk = humanoid()
    >>> clip = FrameClip(sk, np.tile(sk.rest_rotations, (10, 1, 1)), fps=30)
    >>> len(clip), round(clip.duration, 4), clip.world_positions().shape
    (10, 0.3, (10, 31, 3))
    """

    def __init__(
        self,
        skeleton: Skeleton,
        rotations,
        translations=None,
        fps: float = 30.0,
        start: float = 0.0,
        name: str = "",
        metadata: dict | None = None,
        interpolation: str = "linear",
        meshes=(),
    ) -> None:
        if not isinstance(skeleton, Skeleton):
            raise QuatrigError(f"expected a Skeleton, got {type(skeleton).__name__}")
        nj = len(skeleton)
        rot = np.asarray(rotations, dtype=np.float64)
        if rot.ndim != 3 or rot.shape[1:] != (nj, 4):
            raise QuatrigError(f"expected rotations of shape (F, {nj}, 4), got {rot.shape}")
        if rot.shape[0] == 0:
            raise QuatrigError("a clip needs at least one frame")
        # one pass over the squared norms: NaN/inf propagate into them, zeros show as 0
        n2 = np.einsum("...i,...i->...", rot, rot)
        lo, hi = float(n2.min()), float(n2.max())
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo == 0.0:
            raise QuatrigError("rotations must be finite and non-zero")
        if lo < 1.0 - 2e-12 or hi > 1.0 + 2e-12:
            rot = rot / np.sqrt(n2)[..., None]
        if rot.shape[0] > 1 and np.any(np.einsum("fji,fji->fj", rot[1:], rot[:-1]) < 0):
            rot = unroll(rot, axis=0)  # sign continuity: consecutive frames in one hemisphere
        if translations is None:
            trans = np.broadcast_to(skeleton.offsets, rot.shape[:2] + (3,)).copy()
        else:
            trans = np.asarray(translations, dtype=np.float64)
            if trans.shape != rot.shape[:2] + (3,):
                raise QuatrigError(f"expected translations of shape {rot.shape[:2] + (3,)}, got {trans.shape}")
            if not np.all(np.isfinite(trans)):
                raise QuatrigError("translations must be finite")
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise QuatrigError(f"fps must be a positive number, got {fps}")
        if interpolation not in ("linear", "step"):
            raise QuatrigError(f"FrameClip interpolation must be 'linear' or 'step', got {interpolation!r}")
        self.skeleton = skeleton
        self.rotations = np.ascontiguousarray(rot)
        self.translations = np.ascontiguousarray(trans)
        self.fps = fps
        self._start = float(start)
        self.name = name
        self.metadata = {} if metadata is None else dict(metadata)
        self.interpolation = interpolation
        self.meshes = _meshes(meshes)

    @classmethod
    def _trusted(
        cls,
        skeleton: Skeleton,
        rotations: np.ndarray,
        translations: np.ndarray,
        fps: float,
        start: float = 0.0,
        name: str = "",
        metadata: dict | None = None,
        interpolation: str = "linear",
        meshes=(),
    ) -> FrameClip:
        """A clip from arrays the caller vouches for: no checks, no copies (internal producers only).

        ``rotations`` (F, J, 4) C-contiguous float64 unit quaternions, sign-continuous along frames;
        ``translations`` (F, J, 3) C-contiguous finite float64; ``fps`` > 0. The result is what the
        checked constructor gives for the same arrays (``tests/anim/test_clip_trusted.py``); a producer whose
        arrays come from a validated clip through kernels that keep these properties (FK, retargeting, the
        BVH reader) skips the constructor's 3 passes over the frames.
        """
        self = cls.__new__(cls)
        self.skeleton = skeleton
        self.rotations = rotations
        self.translations = translations
        self.fps = float(fps)
        self._start = float(start)
        self.name = name
        self.metadata = {} if metadata is None else dict(metadata)
        self.interpolation = interpolation
        self.meshes = _meshes(meshes)
        return self

    def __len__(self) -> int:
        return self.rotations.shape[0]

    @property
    def n_frames(self) -> int:
        return len(self)

    @property
    def frame_time(self) -> float:
        """Seconds between frames, 1/fps."""
        return 1.0 / self.fps

    @property
    def start(self) -> float:
        return self._start

    @property
    def end(self) -> float:
        return self._start + (len(self) - 1) / self.fps

    @property
    def frame_times(self) -> np.ndarray:
        """(F,) time of each frame in seconds."""
        return self._start + np.arange(len(self)) / self.fps

    def _pose_at_frames(self) -> Pose:
        return Pose(self.rotations, self.translations)

    def _sample(self, t: np.ndarray) -> Pose:
        f = len(self)
        u = (t - self._start) * self.fps
        if f == 1:
            i0 = np.zeros(t.shape, dtype=np.int64)
            return Pose(self.rotations[i0], self.translations[i0])
        if self.interpolation == "step":
            i0 = np.clip(np.floor(u + 1e-9).astype(np.int64), 0, f - 1)
            return Pose(self.rotations[i0], self.translations[i0])
        i0 = np.clip(np.floor(u).astype(np.int64), 0, f - 2)
        a = np.clip(u - i0, 0.0, 1.0)
        if len(t) >= 4096:  # joint by joint: (T, 4) temporaries stay in cache
            r = np.empty((len(t), self.rotations.shape[1], 4))
            for j in range(self.rotations.shape[1]):
                q = self.rotations[:, j]
                if _kernels.gather_slerp(q, i0, a, out=r[:, j]) is None:
                    r[:, j] = _slerp_unit_np(q[i0], q[i0 + 1], a)
        else:
            r = _slerp_unit(self.rotations[i0], self.rotations[i0 + 1], a[:, None])
        t0, t1 = self.translations[i0], self.translations[i0 + 1]
        tr = t0 + (t1 - t0) * a[:, None, None]
        return Pose(r, tr)

    def frames(self, index) -> FrameClip:
        """A clip of some frames (a slice or index array), same fps."""
        idx = np.arange(len(self))[index]
        idx = np.atleast_1d(idx)
        if len(idx) == 0:
            raise QuatrigError("frame selection is empty")
        return FrameClip(self.skeleton, self.rotations[idx], self.translations[idx], self.fps,
                         start=self._start + idx[0] / self.fps, name=self.name, metadata=dict(self.metadata),
                         interpolation=self.interpolation, meshes=self.meshes)  # fmt: skip

    def __repr__(self) -> str:
        return (f"FrameClip({self.name!r}, {len(self)} frames at {self.fps:g} fps, {self.duration:.3f} s, "
                f"{len(self.skeleton)} joints)")  # fmt: skip


#: Largest (times × padded keys of a group) sampled by the packed path of KeyframeClip._sample.
_PACKED_WORK = 1 << 16


class _Pack:
    """Tracks of one interpolant (step, step-left, linear or cubic) and kind, padded to (n, K+1) arrays.

    Sampling a few times costs a handful of numpy calls for all n tracks instead of ~10 per track.
    """

    def __init__(self, kind, rotation: bool, members: list[tuple[int, Track]]) -> None:
        self.kind = kind
        self.rotation = rotation
        self.tracks = members
        self.joints = np.array([j for j, _ in members], dtype=np.int64)
        k = max(len(tr) for _, tr in members) + 1
        c = 4 if rotation else 3
        self.times = np.full((len(members), k), np.inf)
        self.values = np.empty((len(members), k, c))
        self.lens = np.array([len(tr) for _, tr in members], dtype=np.int64)
        for n, (_, tr) in enumerate(members):
            self.times[n, : len(tr)] = tr.times
            self.values[n, : len(tr)] = tr.values
            self.values[n, len(tr) :] = tr.values[-1]
        self.rows = np.arange(len(members))
        self.mode = None
        if kind is Cubic:  # per-key data of the cubic form, padded like the values
            first = members[0][1]
            self.mode = "hermite" if first.tangents is not None else ("bezier" if rotation else "catmull")
            shape = (len(members), k, c)
            extra = (
                [np.zeros(shape), np.zeros(shape)]
                if self.mode != "bezier"
                else [self.values.copy(), self.values.copy()]
            )
            for n, (_, tr) in enumerate(members):
                m = len(tr)
                if self.mode == "hermite":
                    extra[0][n, :m], extra[1][n, :m] = tr.tangents[:, 0], tr.tangents[:, 1]
                elif m >= 2:
                    prep = tr.prepared()
                    if self.mode == "catmull":
                        extra[0][n, :m] = extra[1][n, :m] = prep
                    else:
                        extra[0][n, : m - 1], extra[1][n, : m - 1] = prep
            self.extra = extra

    def sample(self, t: np.ndarray) -> np.ndarray:
        """(T, n, C) values of the n tracks at times t (T,); identical to each Track.sample."""
        tt = t[:, None, None]
        if self.kind is StepLeft:
            i = np.minimum(np.sum(self.times < tt, axis=-1), self.lens - 1)
            return self.values[self.rows, i]
        count = np.sum(self.times <= tt, axis=-1)
        if self.kind is Step:
            return self.values[self.rows, np.clip(count - 1, 0, self.lens - 1)]
        i = np.clip(count - 1, 0, np.maximum(self.lens - 2, 0))
        t0 = self.times[self.rows, i]
        u = np.clip((t[:, None] - t0) / (self.times[self.rows, i + 1] - t0), 0.0, 1.0)
        a, b = self.values[self.rows, i], self.values[self.rows, i + 1]
        if self.mode is None:
            if self.rotation:
                return _slerp_unit(a, b, u)
            return a + (b - a) * u[..., None]
        if self.mode == "bezier":  # De Casteljau with slerp, as Cubic.evaluate
            p1, p2 = self.extra[0][self.rows, i], self.extra[1][self.rows, i]
            x, y, z = _slerp_unit(a, p1, u), _slerp_unit(p1, p2, u), _slerp_unit(p2, b, u)
            return _slerp_unit(_slerp_unit(x, y, u), _slerp_unit(y, z, u), u)
        t1 = self.times[self.rows, i + 1]
        dt = np.where(np.isfinite(t1), t1 - t0, 1.0)[..., None]
        h00, h10, h01, h11 = (h[..., None] for h in hermite_basis(u))
        m0, m1 = self.extra[1][self.rows, i], self.extra[0][self.rows, i + 1]  # out-tangent of i, in of i + 1
        out = h00 * a + h10 * dt * m0 + h01 * b + h11 * dt * m1
        if self.rotation:
            out /= np.linalg.norm(out, axis=-1, keepdims=True)
        return out


def _joint_key(skeleton: Skeleton, joint) -> int:
    return skeleton.index(joint)


class KeyframeClip(Clip):
    """Per-joint keyframe tracks; joints without a track keep their rest value.

    Parameters
    ----------
    skeleton : Skeleton
    rotations : mapping joint (name or index) → Track with (K, 4) values
    translations : mapping joint → Track with (K, 3) values
    name : str
    metadata : dict, optional
    window : (float, float), optional
        Time span of the clip, seconds (default: from the first to the last key of
        any track).  Sampling clamps (or wraps) to it; tracks may hold keys outside
        it (that is how :func:`~quatrig.anim.edit.slice_clip` cuts cubic tracks exactly).
    meshes : sequence of SkinnedMesh, optional
        Meshes skinned to ``skeleton`` (``clip.meshes``, a tuple).

    Examples
    --------
    >>> from quatrig.skeleton import humanoid
    >>> sk = humanoid()
    >>> z90 = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    >>> clip = KeyframeClip(sk, {"LeftUpperArm": Track([0, 2], [[1, 0, 0, 0], z90])})
    >>> clip.duration, clip.sample(1.0).rotations.shape
    (2.0, (31, 4))
    """

    def __init__(
        self,
        skeleton: Skeleton,
        rotations: Mapping | None = None,
        translations: Mapping | None = None,
        name: str = "",
        metadata: dict | None = None,
        window: tuple[float, float] | None = None,
        meshes=(),
    ) -> None:
        if not isinstance(skeleton, Skeleton):
            raise QuatrigError(f"expected a Skeleton, got {type(skeleton).__name__}")
        self.skeleton = skeleton
        self.rotation_tracks: dict[int, Track] = {}
        self.translation_tracks: dict[int, Track] = {}
        for src, dst, c, kind in ((rotations, self.rotation_tracks, 4, "rotation"),
                                  (translations, self.translation_tracks, 3, "translation")):  # fmt: skip
            for joint, track in (src or {}).items():
                if not isinstance(track, Track):
                    raise QuatrigError(f"{kind} track of joint {joint!r} must be a Track, got {type(track).__name__}")
                if track.values.shape[1] != c:
                    raise QuatrigError(f"{kind} track of joint {joint!r} needs values of width {c}")
                dst[_joint_key(skeleton, joint)] = track
        if not self.rotation_tracks and not self.translation_tracks:
            self._span = (0.0, 0.0)
        else:
            tracks = list(self.rotation_tracks.values()) + list(self.translation_tracks.values())
            self._span = (min(t.start for t in tracks), max(t.end for t in tracks))
        self.window = None
        if window is not None:
            w0, w1 = (float(x) for x in window)
            if not (np.isfinite(w0) and np.isfinite(w1)) or w1 < w0:
                raise QuatrigError(f"window must be finite (t0, t1) with t0 ≤ t1, got {window!r}")
            self.window = (w0, w1)
            self._span = self.window
        self.name = name
        self.metadata = {} if metadata is None else dict(metadata)
        self.fps = None
        self.meshes = _meshes(meshes)

    @property
    def start(self) -> float:
        return self._span[0]

    @property
    def end(self) -> float:
        return self._span[1]

    @property
    def key_rate(self) -> float | None:
        """The frame rate (1/s) of a clip whose keys all lie on one grid from :attr:`start`, as sampled motion
        exported to glTF has (a key every 1/120 s of a 120 fps capture); None when they do not (or with fewer
        than 3 key times).  A rate within 10⁻⁴ of a whole number is that number (glTF stores float32 times).

        Examples
        --------
        >>> from quatrig.figures import humanoid
        >>> moves = lambda t: KeyframeClip(humanoid(), translations={"Hips": Track(t, np.zeros((len(t), 3)))})
        >>> moves(np.arange(9, dtype=np.float32) / 120).key_rate, moves([0, 0.5, 0.7]).key_rate
        (120.0, None)
        """
        step = self._key_step()
        return None if step is None else _grid_rate(step)

    def _key_step(self) -> float | None:
        """Seconds between the keys of a clip whose keys all lie on one grid (see :attr:`key_rate`), else None."""
        t = self.frame_times
        if len(t) < 3:
            return None
        # the spacing of the first keys (float32 times late in a long capture are coarser than it: 546 or 547
        # float32 steps of 1/120 s past 128 s, so a median over all keys is off by 1e-3), then the grid from end
        # to end
        step = float(np.median(np.diff(t[:65])))
        if not step > 0:
            return None
        step = float(t[-1] - t[0]) / max(1, round(float(t[-1] - t[0]) / step))
        u = (t - t[0]) / step
        # float32 times (glTF): each off the grid by up to ~6e-8 of its size, i.e. ~6e-8·t/step steps (0.002 at
        # 140 s of 120/s), and the step measured from them as much again; a key between grid points is off by
        # ~0.5 step
        slack = 1e-3 + 4.0 * float(np.finfo(np.float32).eps) * float(np.max(np.abs(t))) / step
        if np.max(np.abs(u - np.round(u))) > min(slack, 0.1):
            return None
        if not 1e-3 <= 1.0 / step <= 1e4:
            return None
        return step

    @property
    def tracks(self) -> list[tuple[int, str, Track]]:
        """All tracks as (joint index, 'rotation' | 'translation', Track)."""
        return [(j, "rotation", t) for j, t in sorted(self.rotation_tracks.items())] + [
            (j, "translation", t) for j, t in sorted(self.translation_tracks.items())
        ]

    @property
    def n_keys(self) -> int:
        """Total number of keys over all tracks."""
        return sum(len(t) for _, _, t in self.tracks)

    @property
    def frame_times(self) -> np.ndarray:
        """Sorted union of every track's key times."""
        ts = [t.times for _, _, t in self.tracks]
        if self.window is not None:
            t0, t1 = self.window
            keys = np.concatenate(ts) if ts else np.zeros(0)
            return np.unique(np.concatenate([[t0], keys[(keys > t0) & (keys < t1)], [t1]]))
        if not ts:
            return np.array([0.0])
        return np.unique(np.concatenate(ts))

    def _sample(self, t: np.ndarray) -> Pose:
        sk = self.skeleton
        if self.window is not None:
            t = np.clip(t, *self.window)
        n = len(t)
        rot = np.empty((n, len(sk), 4))
        rot[:] = sk.rest_rotations
        trans = np.empty((n, len(sk), 3))
        trans[:] = sk.offsets
        packs, rest = self._packed()
        for pack in packs:
            if n * pack.times.size <= _PACKED_WORK:  # few times (a player's frame): all tracks of a kind at once
                (rot if pack.rotation else trans)[:, pack.joints] = pack.sample(t)
            else:
                rest = rest + pack.tracks
        out = {True: rot, False: trans}
        for j, track in rest:
            out[track.is_rotation][:, j] = track.sample(t)
        return Pose(rot, trans)

    def _packed(self) -> tuple[list[_Pack], list[tuple[int, Track]]]:
        """Step, linear and cubic tracks grouped into padded arrays (cached; rebuilt if the track dicts change)."""
        key = tuple((j, id(tr)) for j, tr in self.rotation_tracks.items()) + tuple(
            (-1 - j, id(tr)) for j, tr in self.translation_tracks.items()
        )
        cached = getattr(self, "_pack_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        groups: dict[tuple, list[tuple[int, Track]]] = {}
        rest: list[tuple[int, Track]] = []
        for src in (self.rotation_tracks, self.translation_tracks):
            for j, tr in src.items():
                kind = type(tr.interpolation)
                if kind in (Linear, Step, StepLeft, Cubic):
                    groups.setdefault((kind, tr.is_rotation, tr.tangents is not None), []).append((j, tr))
                else:
                    rest.append((j, tr))
        packs = [_Pack(kind, rotation, members) for (kind, rotation, _), members in groups.items()]
        self._pack_cache = (key, packs, rest)
        return packs, rest

    @classmethod
    def from_frames(cls, clip: FrameClip, interpolation: str = "linear") -> KeyframeClip:
        """Every frame of a FrameClip as a key of every joint."""
        t = clip.frame_times
        rots = {j: Track(t, clip.rotations[:, j], interpolation) for j in range(len(clip.skeleton))}
        trans = {j: Track(t, clip.translations[:, j], interpolation) for j in range(len(clip.skeleton))}
        return cls(clip.skeleton, rots, trans, name=clip.name, metadata=dict(clip.metadata), meshes=clip.meshes)

    def __repr__(self) -> str:
        return (
            f"KeyframeClip({self.name!r}, {len(self.rotation_tracks)} rotation and "
            f"{len(self.translation_tracks)} translation tracks, {self.n_keys} keys, {self.duration:.3f} s)"
        )
