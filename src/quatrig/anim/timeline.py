"""Per-bone timelines: the seed's "time for each bone to start moving", declarative.

A :class:`Timeline` holds a skeleton, each bone's initial orientation and a list
of :class:`Move`\\ s.  A move names a bone, a start time, a duration, a target
rotation (absolute, or relative to the bone's rotation when the move starts), an
easing, and may repeat N times (alternating back and forth for a wave).

Semantics, per bone:

- before its first move a bone holds its initial orientation (default: the
  skeleton's rest rotation);
- a move starts from the bone's rotation at the move's start time ("the current
  one") and reaches its target after ``duration`` (``repeat`` times; with
  ``alternate`` every second repetition goes back; without it an absolute move
  restarts from its start orientation each repetition and a relative move
  accumulates its turns);  afterwards the bone holds where the move ended;
- moves of one bone are applied in start order; a move that starts while an
  earlier one is still running takes over from that instant;
- absolute targets are reached on the shortest arc; a relative target
  ``delta`` gives ``current · delta^e`` with ``relative="local"`` (or True:
  ``delta`` about the bone's own, current axes) or ``delta^e · current`` with
  ``relative="parent"`` (about the parent's axes); e is the eased fraction.
  Relative turns go the way the quaternion says, so an axis-angle of 270°
  really turns 270°.

``timeline.sample(times)`` evaluates this exactly; ``timeline.to_clip(fps)``
gives a :class:`~quatrig.anim.FrameClip` of it (frames at 0, 1/fps, …, up to
``timeline.end``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import QuatrigError
from ..quat import from_axis_angle, from_euler, from_rotvec
from ..skeleton import Pose, Skeleton
from .clip import FrameClip
from .easing import get_easing
from .interpolants import _qexp_vec, _qmul

__all__ = ["Move", "Timeline", "rotation", "timeline_from_dict", "TimelineSpecError", "rotation_from_spec",
           "skeleton_from_spec"]  # fmt: skip

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])

#: Limits on what a timeline may ask for (files are untrusted): frame rate (frames/s), frames of
#: :meth:`Timeline.to_clip`, repetitions of one move, and any time or duration (seconds, ~11.6 days).
MAX_FPS = 1000.0
MAX_FRAMES = 10_000_000
MAX_REPEAT = 100_000
MAX_TIME = 1e6


def rotation(quat=None, *, axis=None, angle=None, euler=None, order: str = "XYZ", rotvec=None,
             degrees: bool = False) -> np.ndarray:  # fmt: skip
    """A unit quaternion (4,) from exactly one spec: ``quat`` (w, x, y, z), ``axis`` + ``angle``,
    ``euler`` (3 angles in ``order``, scipy naming) or ``rotvec``.

    Examples
    --------
    >>> rotation(axis=[0, 0, 1], angle=90, degrees=True).round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    >>> rotation(euler=[0, 0, 90], order="XYZ", degrees=True).round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    given = [k for k, v in (("quat", quat), ("axis", axis), ("euler", euler), ("rotvec", rotvec)) if v is not None]
    if len(given) != 1:
        raise QuatrigError(f"give exactly one of quat, axis (+ angle), euler, rotvec; got {given or 'none'}")
    if quat is not None:
        q = np.asarray(quat, dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or not np.any(q):
            raise QuatrigError(f"quat must be 4 finite numbers (w, x, y, z), not all zero; got {quat!r}")
        return q / np.linalg.norm(q)
    if axis is not None:
        if angle is None:
            raise QuatrigError("axis needs an angle")
        return np.asarray(from_axis_angle(axis, angle, degrees=degrees), dtype=np.float64).reshape(4)
    if euler is not None:
        return np.asarray(from_euler(euler, order, degrees=degrees), dtype=np.float64).reshape(4)
    return np.asarray(from_rotvec(rotvec, degrees=degrees), dtype=np.float64).reshape(4)


def _rotvec_long(q: np.ndarray) -> np.ndarray:
    """Rotation vector of q keeping the turn its sign says (angle in [0, 2π))."""
    v = q[..., 1:]
    vn = np.linalg.norm(v, axis=-1)
    ang = 2 * np.arctan2(vn, q[..., 0])
    return v * np.where(vn < 1e-12, 2.0, ang / np.where(vn < 1e-12, 1.0, vn))[..., None]


@dataclass(frozen=True)
class Move:
    """One bone's move: from its current rotation to ``target`` over ``duration`` seconds.

    Parameters
    ----------
    bone : str
    start, duration : float
        Seconds; ``duration`` ≥ 0 (0 = a jump).
    target : (4,) array_like, (w, x, y, z)
        Absolute local rotation, or with ``relative=True`` a rotation applied
        in the bone's current frame (current · target).
    relative : bool or {'local', 'parent'}
        False: ``target`` is absolute.  True / 'local': current · target.
        'parent': target · current.
    easing : str or callable
        A name in :data:`quatrig.anim.easing.EASINGS`.
    repeat : int
        How many times the move plays (1 … :data:`MAX_REPEAT`).  Without
        ``alternate``, an absolute move restarts from the move's start orientation
        each time (it pops back: that is what repeating "go to this orientation"
        means), while a relative move accumulates (3 × a 1 rad turn ends 3 rad
        from where it started, a spin continues smoothly).
    alternate : bool
        Every second repetition goes back to the start (a wave); relative or not,
        it ends at the target after an odd number of repetitions, at the start
        after an even one.
    """

    bone: str
    start: float
    duration: float
    target: np.ndarray
    relative: bool | str = False
    easing: object = "smoothstep"
    repeat: int = 1
    alternate: bool = False
    _ease: object = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        q = np.asarray(self.target, dtype=np.float64).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or not np.any(q):
            raise QuatrigError(f"move of {self.bone!r}: target must be a quaternion (w, x, y, z)")
        object.__setattr__(self, "target", q / np.linalg.norm(q))
        for k in ("start", "duration"):
            v = float(getattr(self, k))
            if not np.isfinite(v) or (k == "duration" and v < 0) or abs(v) > MAX_TIME:
                raise QuatrigError(f"move of {self.bone!r}: {k} must be a finite number{' ≥ 0' * (k == 'duration')}"
                                   f" of at most {MAX_TIME:g} s, got {v!r}")  # fmt: skip
            object.__setattr__(self, k, v)
        if (isinstance(self.repeat, bool) or not isinstance(self.repeat, (int, float, np.integer, np.floating))
                or not np.isfinite(self.repeat) or int(self.repeat) != self.repeat or self.repeat < 1
                or self.repeat > MAX_REPEAT):  # fmt: skip
            raise QuatrigError(f"move of {self.bone!r}: repeat must be an integer in [1, {MAX_REPEAT}], got "
                               f"{self.repeat!r}")  # fmt: skip
        object.__setattr__(self, "repeat", int(self.repeat))
        rel = {False: False, True: "local", "local": "local", "parent": "parent", "absolute": False}.get(
            self.relative if isinstance(self.relative, (bool, str)) else None, None
        )
        if rel is None:
            raise QuatrigError(f"move of {self.bone!r}: relative must be true, false, 'local' or 'parent'")
        object.__setattr__(self, "relative", rel)
        object.__setattr__(self, "_ease", get_easing(self.easing))

    @property
    def end(self) -> float:
        """When the move (with its repetitions) is over."""
        return self.start + self.duration * self.repeat

    def fraction(self, t: np.ndarray) -> np.ndarray:
        """Eased fraction e(t) of the way from the start rotation to the target (0 before, final after)."""
        t = np.asarray(t, dtype=np.float64)
        final = 0.0 if (self.alternate and self.repeat % 2 == 0) else 1.0
        if self.duration == 0:
            return np.where(t >= self.start, final, 0.0)
        local = np.maximum((t - self.start) / self.duration, 0.0)
        rep = np.floor(local)
        u = np.asarray(self._ease(local - rep), dtype=np.float64)
        back = self.alternate & (rep % 2 == 1)
        e = np.where(back, 1.0 - u, u)
        return np.where(local >= self.repeat, final, e)

    def turns(self, t: np.ndarray) -> np.ndarray:
        """How much of ``target`` is applied at times t: :meth:`fraction`, except for a relative move
        that repeats without alternating, whose turns add up (repetition r + eased fraction; ``repeat``
        at the end: 3 × a 1 rad turn ends 3 rad away)."""
        if not (self.relative and not self.alternate and self.repeat > 1):
            return self.fraction(t)
        t = np.asarray(t, dtype=np.float64)
        if self.duration == 0:
            return np.where(t >= self.start, float(self.repeat), 0.0)
        local = np.maximum((t - self.start) / self.duration, 0.0)
        rep = np.floor(local)
        e = rep + np.asarray(self._ease(local - rep), dtype=np.float64)
        return np.where(local >= self.repeat, float(self.repeat), e)

    def evaluate(self, start_rotation: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(T, 4) the bone's rotation at times t ≥ start when it was ``start_rotation`` at ``start``."""
        delta = _qmul(start_rotation * _CONJ, self.target) if not self.relative else self.target
        if not self.relative and delta[0] < 0:
            delta = -delta  # shortest arc to an absolute target
        e = self.turns(t)
        step = _qexp_vec(e[..., None] * _rotvec_long(delta))
        start = np.broadcast_to(start_rotation, e.shape + (4,))
        return _qmul(step, start) if self.relative == "parent" else _qmul(start, step)


class Timeline:
    """A skeleton, each bone's initial orientation, and per-bone moves; sampling gives a clip.

    Parameters
    ----------
    skeleton : Skeleton
    moves : sequence of Move, optional
    initial : mapping bone → (4,) quaternion, optional
        Initial local orientation of bones (default: the rest rotations).
    duration : float, optional
        Length of the clip (default: when the last move ends).  Longer holds
        the final pose.
    fps : float
        Frame rate of :meth:`to_clip`.
    name : str
    constraints : sequence, optional
        Post-passes applied after the moves, in order, on every sampled batch: objects with
        ``apply(skeleton, times (T,), rotations (T, J, 4), translations (T, J, 3)) -> rotations`` and an
        ``end`` (seconds); e.g. :class:`quatrig.ik.Reach` and :class:`quatrig.ik.LookAt` (IK targets).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> tl = Timeline(humanoid(), fps=10)
    >>> tl = tl.move("LeftUpperArm", start=0.5, duration=1.0, axis=[0, 0, 1], angle=90, degrees=True)
    >>> tl.end, tl.sample([0.0, 1.0, 2.0]).rotations[:, tl.skeleton.index("LeftUpperArm")].round(4)
    (1.5, array([[1.    , 0.    , 0.    , 0.    ],
                 [0.9239, 0.    , 0.    , 0.3827],
                 [0.7071, 0.    , 0.    , 0.7071]]))
    >>> len(tl.to_clip())
    16
    """

    def __init__(
        self,
        skeleton: Skeleton,
        moves: Sequence[Move] = (),
        initial: Mapping | None = None,
        duration: float | None = None,
        fps: float = 30.0,
        name: str = "",
        constraints: Sequence = (),
    ) -> None:
        if not isinstance(skeleton, Skeleton):
            raise QuatrigError(f"expected a Skeleton, got {type(skeleton).__name__}")
        self.skeleton = skeleton
        self.initial = np.array(skeleton.rest_rotations, dtype=np.float64)
        for bone, q in (initial or {}).items():
            q = np.asarray(q, dtype=np.float64).reshape(-1)
            if q.shape != (4,) or not np.all(np.isfinite(q)) or not np.any(q):
                raise QuatrigError(f"initial orientation of {bone!r} must be a quaternion (w, x, y, z)")
            self.initial[self._bone(bone)] = q / np.linalg.norm(q)
        self.moves: list[Move] = []
        for m in moves:
            self.add(m)
        if duration is not None and (not np.isfinite(duration) or duration < 0):
            raise QuatrigError(f"timeline duration must be a finite number ≥ 0, got {duration}")
        self.duration = None if duration is None else float(duration)
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise QuatrigError(f"fps must be a positive number, got {fps}")
        self.fps = fps
        self.name = name
        self.constraints: list = []
        for c in constraints:
            self.constrain(c)

    def constrain(self, constraint) -> Timeline:
        """Add a post-pass (see ``constraints``; e.g. ``quatrig.ik.Reach``); returns self."""
        if not callable(getattr(constraint, "apply", None)):
            raise QuatrigError(f"expected a constraint with an apply() method, got {type(constraint).__name__}")
        self.constraints.append(constraint)
        return self

    def _bone(self, bone) -> int:
        try:
            return self.skeleton.index(bone)
        except Exception:
            raise QuatrigError(f"no bone {bone!r} in the skeleton (bones: {', '.join(self.skeleton.names)})") from None

    def add(self, move: Move) -> Timeline:
        """Add a :class:`Move` (its bone must be in the skeleton); returns self."""
        if not isinstance(move, Move):
            raise QuatrigError(f"expected a Move, got {type(move).__name__}")
        self._bone(move.bone)
        self.moves.append(move)
        return self

    def move(self, bone, start: float, duration: float, quat=None, *, axis=None, angle=None, euler=None,
             order: str = "XYZ", rotvec=None, degrees: bool = False, relative: bool | str = False,
             easing="smoothstep", repeat: int = 1, alternate: bool = False) -> Timeline:  # fmt: skip
        """Add a move of ``bone``; the target is given as in :func:`rotation`.  Returns self (chainable)."""
        q = rotation(quat, axis=axis, angle=angle, euler=euler, order=order, rotvec=rotvec, degrees=degrees)
        name = self.skeleton.names[self._bone(bone)]
        return self.add(Move(name, start, duration, q, relative, easing, repeat, alternate))

    @property
    def end(self) -> float:
        """Length in seconds: ``duration`` if given, else when the last move ends."""
        if self.duration is not None:
            return self.duration
        return max([m.end for m in self.moves] + [float(getattr(c, "end", 0.0)) for c in self.constraints],
                   default=0.0)  # fmt: skip

    def bone_moves(self) -> dict[int, list[Move]]:
        """Joint index → its moves in start order."""
        out: dict[int, list[Move]] = {}
        for m in sorted(self.moves, key=lambda m: m.start):
            out.setdefault(self._bone(m.bone), []).append(m)
        return out

    def sample(self, times) -> Pose:
        """Exact local pose at ``times``.

        Parameters
        ----------
        times : float or (...) array_like
            Seconds, any shape (no clamping: before every move bones hold their initial orientation,
            after every move their final one).

        Returns
        -------
        Pose
            rotations (..., J, 4), translations (..., J, 3) (the rest offsets); (J, ·) for a scalar time.
        """
        t = np.asarray(times, dtype=np.float64)
        shape = t.shape
        t = t.reshape(-1)
        if not np.all(np.isfinite(t)):
            raise QuatrigError("sample times must be finite")
        rot = np.empty((len(t), len(self.skeleton), 4))
        rot[:] = self.initial
        for j, moves in self.bone_moves().items():
            starts = np.array([m.start for m in moves])
            origin = [self.initial[j]]
            for k in range(1, len(moves)):  # where each move starts from (a loop over moves, not times)
                origin.append(moves[k - 1].evaluate(origin[k - 1], np.array([moves[k].start]))[0])
            which = np.searchsorted(starts, t, side="right") - 1
            for k, m in enumerate(moves):
                sel = which == k
                if np.any(sel):
                    rot[sel, j] = m.evaluate(origin[k], t[sel])
        trans = np.broadcast_to(self.skeleton.offsets, rot.shape[:2] + (3,)).copy()
        for c in self.constraints:  # IK targets and the like, on the whole batch of times
            rot = c.apply(self.skeleton, t, rot, trans)
        j = len(self.skeleton)
        return Pose(rot.reshape(shape + (j, 4)), trans.reshape(shape + (j, 3)))

    def to_clip(self, fps: float | None = None) -> FrameClip:
        """A :class:`FrameClip` of frames at 0, 1/fps, … up to :attr:`end` (sign-continuous)."""

        fps = float(fps or self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise QuatrigError(f"fps must be a positive number, got {fps}")
        if self.end * fps > MAX_FRAMES:
            raise QuatrigError(f"timeline of {self.end:g} s at {fps:g} fps would need {self.end * fps:.3g} frames; "
                               f"at most {MAX_FRAMES:,} are allowed (lower fps or shorten it)")  # fmt: skip
        n = int(np.ceil(self.end * fps - 1e-9)) + 1
        t = np.minimum(np.arange(n) / fps, self.end)  # the last frame lands exactly on end
        pose = self.sample(t)
        meta = {"timeline": self}
        return FrameClip(self.skeleton, pose.rotations, pose.translations, fps=fps, name=self.name,
                         metadata=meta)  # fmt: skip

    @classmethod
    def from_dict(cls, data) -> Timeline:
        """A timeline from plain data, the schema of timeline files (see :func:`timeline_from_dict`)."""
        return timeline_from_dict(data)

    def __repr__(self) -> str:
        extra = f", {len(self.constraints)} constraints" if self.constraints else ""
        return f"Timeline({self.name!r}, {len(self.moves)} moves{extra}, {self.end:g} s, {len(self.skeleton)} joints)"


# ---------------------------------------------------------------------------- the file schema, as plain data
class TimelineSpecError(QuatrigError):
    """A timeline description that cannot be: ``keys`` is the path to the bad entry (e.g. ('move', 3, 'angle'))."""

    def __init__(self, message: str, keys: tuple = ()) -> None:
        self.message = message
        self.keys = tuple(keys)
        where = "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in self.keys).lstrip(".")
        super().__init__(f"{where}: {message}" if where else message)


_TOP_KEYS = {"name", "fps", "duration", "degrees", "skeleton", "initial", "move", "description"}

#: Extensions of the schema from layers above anim (``quatrig.ik`` registers ``reach`` / ``look_at`` moves
#: and a ``[limits]`` table when it is imported; :mod:`quatrig.io.timeline` imports it).
#: MOVE_KINDS: key → (allowed keys, builder(move dict, keys, skeleton, degrees) → constraint);
#: SECTIONS: key → builder(value, keys, skeleton, degrees) → skeleton.
MOVE_KINDS: dict = {}
SECTIONS: dict = {}
_MOVE_KEYS = {"bone", "start", "duration", "relative", "easing", "repeat", "alternate"}
_ROT_KEYS = {"quat", "axis", "angle", "euler", "order", "rotvec", "degrees"}
_BONE_KEYS = {"name", "parent", "direction", "length", "start", "attach"}


def _typename(v) -> str:
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string", list: "a list",
            dict: "a table"}.get(type(v), type(v).__name__)  # fmt: skip


def _number(d: dict, key: str, keys: tuple, default=None, minimum=None, maximum=None, integer=False):
    if key not in d:
        if default is None:
            raise TimelineSpecError(f"missing key {key!r}", keys)
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise TimelineSpecError(f"expected a finite number, found {_typename(v)} {v!r}", keys + (key,))
    if integer and int(v) != v:
        raise TimelineSpecError(f"expected an integer, found {v!r}", keys + (key,))
    if minimum is not None and v < minimum:
        raise TimelineSpecError(f"expected a number ≥ {minimum:g}, found {v!r}", keys + (key,))
    if maximum is not None and v > maximum:
        raise TimelineSpecError(f"expected a number ≤ {maximum:g}, found {v!r}", keys + (key,))
    return int(v) if integer else float(v)


def _vector(d: dict, key: str, n: int, keys: tuple) -> list[float]:
    v = d[key]
    if (
        not isinstance(v, list)
        or len(v) != n
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in v)
    ):
        raise TimelineSpecError(f"expected a list of {n} numbers, found {_typename(v)} {v!r}", keys + (key,))
    return [float(x) for x in v]  # fmt: skip


def _check_keys(d, allowed: set, keys: tuple, what: str) -> None:
    if not isinstance(d, dict):
        raise TimelineSpecError(f"expected {what} (a table of keys), found {_typename(d)}", keys)
    for k in d:
        if k not in allowed:
            raise TimelineSpecError(f"unknown key {k!r} in {what}; expected one of {', '.join(sorted(allowed))}",
                                    keys + (k,))  # fmt: skip


def rotation_from_spec(d: dict, keys: tuple, degrees: bool) -> np.ndarray:
    """A quaternion from a table with one of quat / axis + angle / euler (+ order) / rotvec (file units)."""
    deg = d.get("degrees", degrees)
    if not isinstance(deg, bool):
        raise TimelineSpecError(f"expected true or false, found {_typename(deg)} {deg!r}", keys + ("degrees",))
    given = [k for k in ("quat", "axis", "euler", "rotvec") if k in d]
    if len(given) != 1:
        raise TimelineSpecError(
            "expected exactly one rotation: quat = [w, x, y, z], axis = [x, y, z] with angle, euler = [a, b, c] "
            f"with order, or rotvec = [x, y, z]; found {', '.join(given) if given else 'none'}",
            keys,
        )
    kind = given[0]
    try:
        if kind == "quat":
            q = _vector(d, "quat", 4, keys)
            if not any(q):
                raise TimelineSpecError("expected a non-zero quaternion, found [0, 0, 0, 0]", keys + ("quat",))
            return rotation(q)
        if kind == "axis":
            axis = _vector(d, "axis", 3, keys)
            if not any(axis):
                raise TimelineSpecError("expected a non-zero axis, found [0, 0, 0]", keys + ("axis",))
            return rotation(axis=axis, angle=_number(d, "angle", keys), degrees=deg)
        if kind == "euler":
            order = d.get("order", "XYZ")
            from ..quat import ORDERS

            if not isinstance(order, str) or order not in ORDERS:
                raise TimelineSpecError(f"expected an Euler order such as 'XYZ' or 'zxy', found {order!r}",
                                        keys + ("order",))  # fmt: skip
            return rotation(euler=_vector(d, "euler", 3, keys), order=order, degrees=deg)
        return rotation(rotvec=_vector(d, "rotvec", 3, keys), degrees=deg)
    except TimelineSpecError:
        raise
    except QuatrigError as e:
        raise TimelineSpecError(str(e), keys + (kind,)) from None


def skeleton_from_spec(d, keys: tuple = ("skeleton",)) -> Skeleton:
    """``{figure = "humanoid"}`` or ``{bones = [{name, parent, direction, length}, …]}`` → Skeleton."""
    _check_keys(d, {"figure", "bones"}, keys, "the skeleton")
    if ("figure" in d) == ("bones" in d):
        raise TimelineSpecError('expected either figure = "humanoid" or a list of bones', keys)
    if "figure" in d:
        from .. import figures

        name = d["figure"]
        known = [n for n in getattr(figures, "__all__", []) if n.islower()]
        if not isinstance(name, str) or name not in known or not callable(getattr(figures, name, None)):
            raise TimelineSpecError(f"expected a built-in figure ({', '.join(known)}), found {name!r}",
                                    keys + ("figure",))  # fmt: skip
        return getattr(figures, name)()
    bones = d["bones"]
    if not isinstance(bones, list) or not bones:
        raise TimelineSpecError(f"expected a non-empty list of bones, found {_typename(bones)}", keys + ("bones",))
    clean = []
    seen = set()
    for k, b in enumerate(bones):
        bk = keys + ("bones", k)
        _check_keys(b, _BONE_KEYS, bk, "a bone")
        if not isinstance(b.get("name"), str) or not b.get("name"):
            raise TimelineSpecError(f"expected a bone name (a string), found {b.get('name')!r}", bk + ("name",))
        if b["name"] in seen:
            raise TimelineSpecError(f"duplicate bone name {b['name']!r}", bk + ("name",))
        seen.add(b["name"])
        parent = b.get("parent", None)
        if parent == "":
            parent = None
        if parent is not None and not isinstance(parent, str):
            raise TimelineSpecError(f"expected a parent bone name, found {_typename(parent)}", bk + ("parent",))
        for req in ("direction", "length"):
            if req not in b:
                raise TimelineSpecError(f"missing key {req!r}", bk)
        bone = {"name": b["name"], "parent": parent, "direction": _vector(b, "direction", 3, bk),
                "length": _number(b, "length", bk, minimum=0.0)}  # fmt: skip
        if not any(bone["direction"]):
            raise TimelineSpecError("expected a non-zero direction, found [0, 0, 0]", bk + ("direction",))
        if "start" in b:
            bone["start"] = _vector(b, "start", 3, bk)
        if "attach" in b:
            if b["attach"] not in ("end", "start"):
                raise TimelineSpecError(f"expected 'end' or 'start', found {b['attach']!r}", bk + ("attach",))
            bone["attach"] = b["attach"]
        clean.append(bone)
    names = {b["name"]: k for k, b in enumerate(clean)}
    for k, b in enumerate(clean):
        if b["parent"] is not None and b["parent"] not in names:
            raise TimelineSpecError(f"parent {b['parent']!r} is not a bone; bones: {', '.join(names)}",
                                    keys + ("bones", k, "parent"))  # fmt: skip
    try:
        return Skeleton.from_bones(clean)
    except QuatrigError as e:
        raise TimelineSpecError(str(e), keys + ("bones",)) from None


def timeline_from_dict(data) -> Timeline:
    """Build a :class:`Timeline` from plain data (what a TOML/JSON timeline file holds).

    Schema (angles in degrees unless ``degrees = false``)::

        name = "wave"          fps = 60          duration = 8.0 (optional)
        [skeleton]             figure = "humanoid"   (or bones = [{name, parent, direction, length}, ...])
        [initial]              Bone = {axis = [0, 0, 1], angle = 10}   (any rotation spec)
        [[move]]               bone, start, duration, one rotation spec (quat | axis + angle |
                               euler + order | rotvec), relative = false | true | "local" | "parent",
                               easing = "smoothstep", repeat = 1, alternate = false

    Raises
    ------
    TimelineSpecError
        With ``keys``, the path to the bad entry.
    """
    _check_keys(data, _TOP_KEYS | set(SECTIONS), (), "the timeline")
    degrees = data.get("degrees", True)
    if not isinstance(degrees, bool):
        raise TimelineSpecError(f"expected true or false, found {_typename(degrees)} {degrees!r}", ("degrees",))
    if "skeleton" not in data:
        raise TimelineSpecError('missing [skeleton] (figure = "humanoid" or a list of bones)')
    sk = skeleton_from_spec(data["skeleton"])
    for key, build in SECTIONS.items():
        if key in data:
            sk = build(data[key], (key,), sk, degrees)
    name = data.get("name", "")
    if not isinstance(name, str):
        raise TimelineSpecError(f"expected a string, found {_typename(name)}", ("name",))
    fps = _number(data, "fps", (), default=30.0)
    if fps <= 0 or fps > MAX_FPS:
        raise TimelineSpecError(f"expected a frame rate in (0, {MAX_FPS:g}], found {fps!r}", ("fps",))
    duration = _number(data, "duration", (), minimum=0.0, maximum=MAX_TIME) if "duration" in data else None
    if duration is not None and duration * fps > MAX_FRAMES:
        raise TimelineSpecError(f"expected at most {MAX_FRAMES:,} frames (duration × fps), found {duration:g} s × "
                                f"{fps:g} fps", ("duration",))  # fmt: skip

    def bone_of(v, keys):
        if not isinstance(v, str) or v not in sk.names:
            shown = ", ".join(sk.names[:40]) + (", …" if len(sk) > 40 else "")
            raise TimelineSpecError(f"expected a bone of the skeleton ({shown}), found {v!r}", keys)
        return v

    initial = {}
    init = data.get("initial", {})
    _check_keys(init, set(sk.names), ("initial",), "the initial orientations")
    for bone, spec in init.items():
        _check_keys(spec, _ROT_KEYS, ("initial", bone), "a rotation")
        initial[bone] = rotation_from_spec(spec, ("initial", bone), degrees)
    moves_data = data.get("move", [])
    if not isinstance(moves_data, list):
        raise TimelineSpecError(f"expected a list of moves ([[move]] tables), found {_typename(moves_data)}", ("move",))
    moves, constraints = [], []
    for k, m in enumerate(moves_data):
        mk = ("move", k)
        kind = next((key for key in MOVE_KINDS if isinstance(m, dict) and key in m), None)
        if kind is not None:
            _check_keys(m, MOVE_KINDS[kind][0], mk, f"a {kind} move")
            constraints.append(MOVE_KINDS[kind][1](m, mk, sk, degrees))
            continue
        _check_keys(m, _MOVE_KEYS | _ROT_KEYS, mk, "a move")
        if "bone" not in m:
            raise TimelineSpecError("missing key 'bone'", mk)
        bone = bone_of(m["bone"], mk + ("bone",))
        start = _number(m, "start", mk, minimum=-MAX_TIME, maximum=MAX_TIME)
        dur = _number(m, "duration", mk, minimum=0.0, maximum=MAX_TIME)
        rel = m.get("relative", False)
        if not (isinstance(rel, bool) or (isinstance(rel, str) and rel in ("local", "parent"))):
            raise TimelineSpecError(f"expected true, false, 'local' or 'parent', found {rel!r}", mk + ("relative",))
        easing = m.get("easing", "smoothstep")
        try:
            get_easing(easing if isinstance(easing, str) else None)
        except QuatrigError:
            from .easing import EASINGS

            raise TimelineSpecError(f"expected an easing ({', '.join(EASINGS)}), found {easing!r}",
                                    mk + ("easing",)) from None  # fmt: skip
        repeat = _number(m, "repeat", mk, default=1, minimum=1, maximum=MAX_REPEAT, integer=True)
        end = start + dur * repeat
        if abs(end) > MAX_TIME:
            raise TimelineSpecError(f"expected the move to end within {MAX_TIME:g} s, found start + duration × repeat"
                                    f" = {end:g} s", mk + ("repeat" if repeat > 1 else "duration",))  # fmt: skip
        if duration is None and end * fps > MAX_FRAMES:
            raise TimelineSpecError(f"expected at most {MAX_FRAMES:,} frames up to the move's end × fps, "
                                    f"found {end:g} s × {fps:g} fps",
                                    mk + ("repeat" if repeat > 1 else "duration",))  # fmt: skip
        alternate = m.get("alternate", False)
        if not isinstance(alternate, bool):
            raise TimelineSpecError(f"expected true or false, found {_typename(alternate)}", mk + ("alternate",))
        q = rotation_from_spec({k2: v for k2, v in m.items() if k2 in _ROT_KEYS}, mk, degrees)
        moves.append(Move(bone, start, dur, q, rel, easing, repeat, alternate))
    return Timeline(sk, moves, initial=initial, duration=duration, fps=fps, name=name, constraints=constraints)
