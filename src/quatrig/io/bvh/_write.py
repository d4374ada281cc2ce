"""Writing any clip as BVH: the file's own channel layout when known, a sensible one otherwise."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import numpy as np

from ...anim import Clip, FrameClip
from ...errors import QuatrigError
from ._channels import euler_filter, pose_angles, unwrap_degrees
from ._hierarchy import CHANNEL_NAMES

__all__ = ["write", "to_text", "channel_layout"]

_ROT = {"X": "Xrotation", "Y": "Yrotation", "Z": "Zrotation"}
_POS = ("Xposition", "Yposition", "Zposition")
_TAIT_BRYAN = {a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if len({a, b, c}) == 3}
#: Rotation order of clips without a BVH layout (the most common in mocap files).
DEFAULT_ORDER = "ZXY"


def _check_order(order: str | None) -> str | None:
    if order is None:
        return None
    o = str(order).upper() if isinstance(order, str) and order.isupper() else order
    if o not in _TAIT_BRYAN:
        raise QuatrigError(f"rotation_order must be three different axes in upper case (intrinsic, as BVH lists "
                           f"its channels), such as 'ZXY' or 'XYZ'; got {order!r}")  # fmt: skip
    return o


def _gltf_source_channels(clip: FrameClip) -> dict | None:
    """``{"channels": [...]}`` per joint from a glTF quatrig wrote from a BVH (``asset.extras.quatrig``'s
    ``source_channels``: ``[joint name, [channel, ...]]`` pairs), or None when it has none or they do not fit
    the skeleton (every joint but an End Site listed once).  End Sites it does not list get none."""
    meta = clip.metadata.get("gltf") if isinstance(clip.metadata, dict) else None
    ours = meta.get("quatrig") if isinstance(meta, dict) else None
    if not isinstance(ours, dict) or ours.get("source") != "bvh":
        return None
    pairs = ours.get("source_channels")
    sk = clip.skeleton
    if not isinstance(pairs, list) or len(pairs) > len(sk):
        return None
    by_name: dict = {}
    for pair in pairs:
        if not (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) and isinstance(pair[1], list)):
            return None
        if pair[0] in by_name:
            return None
        by_name[pair[0]] = pair[1]
    chans = []
    for name, end in zip(sk.names, sk.end_sites, strict=True):
        ch = by_name.get(name, [] if end else None)
        if ch is None:
            return None
        chans.append(ch)
    return {"channels": chans}


def _stored_layout(clip: FrameClip) -> list[tuple[str, ...]] | None:
    meta = clip.metadata.get("bvh") if isinstance(clip.metadata, dict) else None
    if not isinstance(meta, dict):
        meta = _gltf_source_channels(clip)
    if not isinstance(meta, dict):
        return None
    chans = meta.get("channels")
    sk = clip.skeleton
    if not isinstance(chans, (list, tuple)) or len(chans) != len(sk):
        return None
    if tuple(meta.get("names", sk.names)) != sk.names:
        return None
    out = []
    for j, ch in enumerate(chans):
        if not isinstance(ch, (list, tuple)) or any(c not in CHANNEL_NAMES for c in ch) or len(set(ch)) != len(ch):
            return None
        if sk.end_sites[j] and ch:
            return None
        out.append(tuple(ch))
    return out


LAYOUTS = ("blender", "keep")


def _check_layout(layout: str) -> str:
    if layout not in LAYOUTS:
        raise QuatrigError(f"layout must be 'blender' (pad to 3 rotation channels, 3 + 3 with positions) or 'keep' "
                           f"(the stored channels exactly), got {layout!r}")  # fmt: skip
    return layout


def _pad(ch: list[str]) -> list[str]:
    """Blender-safe channels: 1–2 rotation channels completed to 3, position channels (if any) to 3 + 3 rotations."""
    pos = [c for c in ch if c.endswith("position")]
    rot = [c for c in ch if c.endswith("rotation")]
    if pos and len(pos) < 3:
        last = max(k for k, c in enumerate(ch) if c.endswith("position"))
        ch[last + 1 : last + 1] = [c for c in _POS if c not in pos]
    if (pos or rot) and len(rot) < 3:
        missing = [_ROT[a] for a in "XYZ" if _ROT[a] not in rot]
        last = max((k for k, c in enumerate(ch) if c.endswith("rotation")), default=len(ch) - 1)
        ch[last + 1 : last + 1] = missing
    return ch


def channel_layout(
    clip: FrameClip, rotation_order: str | None = None, precision: int = 6, *, layout: str = "blender"
) -> list[tuple[str, ...]]:
    """Per-joint channel names that :func:`write` uses for ``clip`` (frames).

    The clip's ``metadata['bvh']['channels']`` when it matches the skeleton,
    else: roots 6 channels (position XYZ + rotation), other joints 3 rotation
    channels, plus position channels where the translation varies or differs
    from the offset.  ``rotation_order`` replaces every joint's rotation
    channels.  Channels are added where the motion would not fit (position
    components that are not 0, rotations a 1- or 2-channel joint cannot hold),
    so what is written always reproduces the clip.  End Sites (flagged leaves
    that do not move) get no channels.

    With ``layout='blender'`` (the default) every joint is made readable by
    Blender's importer, which fails on 1 or 2 rotation channels: those are
    completed to 3 (missing axes appended, their angles 0), and a joint with
    position channels gets all 3 of them and 3 rotations.  ``layout='keep'``
    writes the stored layout exactly (what other readers, and quatrig, read).

    Parameters
    ----------
    clip : FrameClip
    rotation_order : str, optional
        E.g. 'ZXY': every joint's rotation channels.
    precision : int
        Digits after the point; motion below half a unit of the last digit counts as none.
    layout : {'blender', 'keep'}

    Returns
    -------
    list of J tuples of str
        Channel names per joint in skeleton order, () for End Sites.

    Examples
    --------
    >>> from quatrig.io.bvh import read
    >>> clip = read('HIERARCHY ROOT a { OFFSET 0 0 0 CHANNELS 2 Zrotation Xrotation } '
    ...             'MOTION Frames: 1 Frame Time: 0.1 30 0')
    >>> channel_layout(clip), channel_layout(clip, layout='keep')
    ([('Zrotation', 'Xrotation', 'Yrotation')], [('Zrotation', 'Xrotation')])
    """
    order = _check_order(rotation_order)
    _check_layout(layout)
    sk = clip.skeleton
    tol = 0.5 * 10.0 ** (-precision)
    stored = _stored_layout(clip)
    children = np.zeros(len(sk), dtype=bool)
    children[sk.parents[sk.parents >= 0]] = True
    out = []
    for j in range(len(sk)):
        t = clip.translations[:, j]
        moves = bool(np.any(np.abs(t - sk.offsets[j]) > tol))
        if sk.end_sites[j] and not children[j] and not moves:
            out.append(())
            continue
        if stored is not None and (stored[j] or not sk.end_sites[j]):
            ch = list(stored[j])
        else:
            ch = list(_POS) if (sk.parents[j] < 0 or moves) else []
            ch += [_ROT[a] for a in (order or DEFAULT_ORDER)]
        if order is not None:
            first = next((k for k, c in enumerate(ch) if c.endswith("rotation")), len(ch))
            ch = [c for c in ch if not c.endswith("rotation")]
            ch[first:first] = [_ROT[a] for a in order]
        pos = [c for c in ch if c.endswith("position")]
        if pos:
            missing = [a for a in range(3) if _POS[a] not in pos]
            if any(np.any(np.abs(t[:, a]) > tol) for a in missing):
                ch += [_POS[a] for a in missing]
        elif moves:
            ch = list(_POS) + ch
        rot_axes = "".join(c[0] for c in ch if c.endswith("rotation"))
        if len(rot_axes) < 3 and not _fits(clip.rotations[:, j], rot_axes):
            ch += [_ROT[a] for a in "XYZ" if a not in rot_axes]
        if layout == "blender":
            ch = _pad(ch)
        out.append(tuple(ch))
    return out


def _fits(q: np.ndarray, axes: str) -> bool:
    """Whether rotations q are products of rotations about ``axes`` alone (in that order)."""
    return pose_angles(q, axes)[1]


def _channel_values(rotations, translations, layout: list[tuple[str, ...]], scale: float, hints=None) -> np.ndarray:
    """(F, C) channel values; angles continuous over time (:func:`euler_filter`).

    ``hints[j]`` = (first-frame angles, per-channel [min, max]) of the file the
    clip came from, or (None, None): frame 0 starts nearest the first, and a
    channel the file kept within ±180° is wrapped back into its range.  A
    joint the file kept in ``to_euler``'s ranges (outer ±180°, middle ±90°)
    is written in them (that representation is unique, so the file's values
    come back, its own jumps at gimbal lock included).
    """
    nf = rotations.shape[0]
    cols: list[np.ndarray] = []
    for j, ch in enumerate(layout):
        if not ch:
            continue
        axes = "".join(c[0] for c in ch if c.endswith("rotation"))
        ang = None
        if axes:
            ang = pose_angles(rotations[:, j], axes)[0]
            hint, span = hints[j] if hints is not None else (None, None)
            if len(axes) == 3 and span is not None and _canonical(span):
                ang = _within(ang, span)  # the file's own convention: to_euler's ranges, which are unique
            else:
                ang = euler_filter(ang, axes, hint) if len(axes) == 3 else unwrap_degrees(ang, hint)
                if span is not None and len(axes) < 3:
                    ang = _within(ang, span)  # 1-2 axes: the angles are unique up to 360°
        k = 0
        for c in ch:
            if c.endswith("rotation"):
                cols.append(ang[:, k])
                k += 1
            else:
                cols.append(translations[:, j, "XYZ".index(c[0])] * scale)
    if not cols:
        return np.zeros((nf, 0))
    return np.stack(cols, axis=1)


def _angle_hints(clip: FrameClip, layout: list[tuple[str, ...]]) -> tuple[list, list]:
    """Per joint, the file's first-frame angles and per-channel [min, max] when its rotations are written as read.

    Both are hints only (they never change the rotations written), so stale
    metadata after an edit costs at most a different, equally valid, branch.
    """
    hints: list[np.ndarray | None] = [None] * len(layout)
    ranges: list[np.ndarray | None] = [None] * len(layout)
    stored = _stored_layout(clip)
    meta = clip.metadata.get("bvh") if stored is not None else None  # None: the layout came from glTF extras
    meta = meta if isinstance(meta, dict) else {}
    first, span = meta.get("first_values"), meta.get("value_ranges")
    width = sum(len(ch) for ch in stored) if stored is not None else -1
    if not isinstance(first, (list, tuple)) or len(first) != width:
        return hints, ranges
    span = np.asarray(span, dtype=np.float64) if isinstance(span, (list, tuple)) and len(span) == width else None
    col = 0
    for j, ch in enumerate(stored):
        rot = [col + k for k, c in enumerate(ch) if c.endswith("rotation")]
        now = [c for c in layout[j] if c.endswith("rotation")]
        if rot and now[: len(rot)] == [ch[k - col] for k in rot]:  # as read, or padded (added angles 0)
            extra = len(now) - len(rot)
            h = np.array([first[k] for k in rot] + [0.0] * extra, dtype=np.float64)
            hints[j] = h if np.all(np.isfinite(h)) else None
            if span is not None:
                ranges[j] = np.concatenate([span[rot], np.zeros((extra, 2))])
        col += len(ch)
    return hints, ranges


def _canonical(span: np.ndarray) -> bool:
    """Whether a file kept a joint's Euler angles in ``to_euler``'s ranges (outer ±180°, middle ±90°)."""
    tiny = 1e-9
    return bool(np.all(np.abs(span[[0, 2]]) <= 180.0 + tiny) and np.all(np.abs(span[1]) <= 90.0 + tiny))


def _within(ang: np.ndarray, span: np.ndarray) -> np.ndarray:
    """Angles (F, K) moved by 360° into the file's own range where that range is within [−180°, 180°]."""
    tiny = 1e-9
    for k in range(ang.shape[1]):
        lo, hi = span[k]
        if -180.0 - tiny <= lo and hi <= 180.0 + tiny:
            a = (ang[:, k] + 180.0) % 360.0 - 180.0  # [−180, 180)
            a = np.where((a < lo - tiny) & (a + 360.0 <= hi + tiny), a + 360.0, a)  # a file that writes +180
            ang[:, k] = a
    return ang


def _dfs_order(parents: np.ndarray) -> list[tuple[int, int]]:
    """(joint, depth) in depth-first order, children in index order; iterative."""
    n = len(parents)
    kids: list[list[int]] = [[] for _ in range(n)]
    for j in range(n):
        if parents[j] >= 0:
            kids[parents[j]].append(j)
    out = []
    stack = [(r, 0) for r in reversed([j for j in range(n) if parents[j] < 0])]
    while stack:
        j, d = stack.pop()
        out.append((j, d))
        stack.extend((c, d + 1) for c in reversed(kids[j]))
    return out


#: Deepest indentation (tabs) written; deeper joints are not indented further, so the file stays linear in size.
MAX_INDENT = 32


def _indent(depth: int) -> str:
    return "\t" * min(depth, MAX_INDENT)


def _name(name: str, j: int) -> str:
    name = re.sub(r"\s+", " ", name).strip()
    if not name or name in ("{", "}"):
        return f"joint{j}"
    return name


#: An offset whose shortest exact decimal has at most this many significant digits is written exactly
#: (every decimal of ≤ 15 digits, such as a BVH file's own text, survives the double it was read into).
EXACT_DIGITS = 15
#: Significant digits of offsets that need more than EXACT_DIGITS to be exact (arithmetic noise, such as
#: 91.4895 × 0.01 = 0.9148950000000001), and of a computed frame time.
SANE_DIGITS = 10


def _significant_digits(v: float) -> int:
    """Digits of the shortest decimal that reads back as exactly ``v``."""
    mantissa = np.format_float_scientific(v, unique=True, trim="-").split("e")[0]
    return len(mantissa.lstrip("-").replace(".", ""))


def _fmt_offset(v: float) -> str:
    """A positional decimal for an offset (no exponent, no '-0').

    The shortest decimal that reads back as exactly ``v`` when it has at most 15 significant
    digits (so a BVH file's own offsets come back exactly), else ``v`` rounded to 10 significant
    digits (so 0.9148950000000001 is written 0.914895).

    Examples
    --------
    >>> _fmt_offset(4.5925), _fmt_offset(91.4895 * 0.01), _fmt_offset(-0.000108084 * 0.01), _fmt_offset(-0.0)
    ('4.5925', '0.914895', '-0.00000108084', '0.0')
    >>> _fmt_offset(0.123456789012), _fmt_offset(1 / 3)
    ('0.123456789012', '0.3333333333')
    """
    v = float(v) + 0.0
    if _significant_digits(v) <= EXACT_DIGITS:
        return np.format_float_positional(v, unique=True, trim="0")
    return np.format_float_positional(v, precision=SANE_DIGITS, unique=True, fractional=False, trim="0")


def _fmt_frame_time(seconds: float) -> str:
    """A frame time with at most 10 significant digits, positional (1/30 → '0.03333333333').

    Examples
    --------
    >>> _fmt_frame_time(1 / 30), _fmt_frame_time(1 / 120), _fmt_frame_time(0.01)
    ('0.03333333333', '0.008333333333', '0.01')
    """
    return np.format_float_positional(float(seconds), precision=SANE_DIGITS, unique=True, fractional=False, trim="-")


def to_text(
    clip: Clip, rotation_order: str | None = None, precision: int = 6, *, scale: float = 1.0, layout: str = "blender"
) -> str:
    """The BVH text :func:`write` would write.

    Parameters
    ----------
    clip : Clip
        Frames (J joints, F frames), or any clip (sampled with ``to_frames()``).
    rotation_order, precision, scale, layout
        As for :func:`write`.

    Returns
    -------
    str
        HIERARCHY and MOTION, F lines of C values (C = the channels of :func:`channel_layout`).

    Examples
    --------
    >>> import numpy as np
    >>> from quatrig import FrameClip, Skeleton
    >>> from quatrig.quat import from_euler
    >>> sk = Skeleton(['hip', 'knee'], [-1, 0], [[0, 1, 0], [0, -0.5, 0]])
    >>> clip = FrameClip(sk, from_euler(np.array([[[0, 0, 0], [0, 45, 0]], [[90, 0, 0], [0, 90, 0]]]), 'ZXY',
    ...                                 degrees=True), fps=30)
    >>> print(to_text(clip, precision=1).split('MOTION')[1].strip())
    Frames: 2
    Frame Time: 0.03333333333
    0.0 1.0 0.0 0.0 0.0 0.0 0.0 45.0 0.0
    0.0 1.0 0.0 90.0 0.0 0.0 0.0 90.0 0.0
    """
    if not isinstance(clip, Clip):
        raise QuatrigError(f"expected a clip to write as BVH, got {type(clip).__name__}")
    precision = int(precision)
    if not 0 <= precision <= 17:
        raise QuatrigError(f"precision must be 0 to 17 digits after the point, got {precision}")
    if not isinstance(clip, FrameClip):
        clip = clip.to_frames()
    sk = clip.skeleton
    layout = channel_layout(clip, rotation_order, precision, layout=_check_layout(layout))
    order = _dfs_order(sk.parents)
    children = np.zeros(len(sk), dtype=bool)
    children[sk.parents[sk.parents >= 0]] = True
    lines = ["HIERARCHY"]
    open_depths: list[int] = []
    file_order: list[int] = []
    for j, d in order:
        while open_depths and open_depths[-1] >= d:
            lines.append(_indent(open_depths.pop()) + "}")
        ind = _indent(d)
        off = " ".join(_fmt_offset(v * scale) for v in sk.offsets[j])
        if not layout[j] and sk.end_sites[j] and not children[j] and d > 0:
            lines += [f"{ind}End Site", f"{ind}{{", f"{ind}\tOFFSET {off}", f"{ind}}}"]
            continue
        lines += [f"{ind}{'ROOT' if d == 0 else 'JOINT'} {_name(sk.names[j], j)}", f"{ind}{{", f"{ind}\tOFFSET {off}"]
        lines.append(f"{ind}\tCHANNELS {len(layout[j])}" + "".join(" " + c for c in layout[j]))
        open_depths.append(d)
        file_order.append(j)
    while open_depths:
        lines.append(_indent(open_depths.pop()) + "}")
    ordered = [layout[j] for j in file_order]
    hints, ranges = _angle_hints(clip, layout)
    values = _channel_values(clip.rotations[:, file_order], clip.translations[:, file_order], ordered, scale,
                             [(hints[j], ranges[j]) for j in file_order])  # fmt: skip
    values = np.round(values, precision) + 0.0  # no "-0.000000"
    meta = clip.metadata.get("bvh") if isinstance(clip.metadata, dict) else None
    ft_text = None
    if isinstance(meta, dict) and isinstance(meta.get("frame_time_text"), str):
        try:
            ft = float(meta["frame_time_text"])
            if ft > 0 and abs(1.0 / ft - clip.fps) <= 1e-9 * clip.fps:
                ft_text = meta["frame_time_text"]
        except ValueError:
            pass
    lines += ["MOTION", f"Frames: {len(clip)}", f"Frame Time: {ft_text or _fmt_frame_time(1.0 / clip.fps)}"]
    head = "\n".join(lines) + "\n"
    if values.shape[1] == 0:
        return head + "\n" * len(clip)
    row = " ".join([f"%.{precision}f"] * values.shape[1])
    body = "\n".join(row % tuple(r) for r in values.tolist())
    return head + body + "\n"


def write(
    clip: Clip,
    path,
    rotation_order: str | None = None,
    precision: int = 6,
    *,
    scale: float = 1.0,
    layout: str = "blender",
) -> Path:
    """Write a clip as a BVH file (replacing ``path``; ``quatrig.save`` checks first).

    A :class:`FrameClip` from :func:`read` keeps its channel layout and frame
    time; any other clip is sampled to frames (``clip.to_frames()``) and gets
    root position + rotation, rotation elsewhere, and position channels where
    a joint's translation varies or differs from its offset.  Rest rotations
    (glTF) need no baking: BVH offsets are in the parent's frame and the local
    rotations already include them.  Angles are continuous over time: per
    frame the Euler solution nearest the previous frame (``(a, b, c)`` or
    ``(a+180, 180−b, c+180)``), unwrapped by 360°, starting from the file's own
    first frame when the clip was read from one.  A joint the file kept in
    ``to_euler``'s ranges (±180°, middle ±90°) is written in them.  So a clip
    read and written back keeps the file's values wherever those are
    continuous or canonical.  The
    file is written to a temporary name and moved into place.

    Parameters
    ----------
    clip : Clip
    path : str or os.PathLike
    rotation_order : str, optional
        E.g. 'ZXY' or 'XYZ' (intrinsic, = the channel order): every joint's
        rotation channels, overriding the stored layout.
    precision : int
        Digits after the decimal point of the motion values.  Offsets are
        written exactly (the shortest decimal that reads back the same double)
        when that takes at most 15 significant digits, as every offset read
        from a BVH file's text does, else rounded to 10 significant digits
        (arithmetic noise such as 0.9148950000000001 after a scale is dropped).
        A frame time not read from a file gets at most 10 significant digits.
    scale : float
        Multiplies offsets and positions (100: metres → centimetres).
    layout : {'blender', 'keep'}
        'blender' (default): joints with 1 or 2 rotation channels get 3 (the
        added angles are 0) and joints with position channels get 3 + 3, so
        Blender's importer (which fails on fewer) reads the file.  'keep': the
        stored channel layout exactly as it was read.

    Returns
    -------
    pathlib.Path
    """
    text = to_text(clip, rotation_order, precision, scale=scale, layout=layout)
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise QuatrigError(f"{path}: cannot write the BVH file, the folder {folder} {what}")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent if str(path.parent) else ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        if path.exists():
            mode = path.stat().st_mode & 0o7777  # replacing a file keeps its mode
        else:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask  # as open() would make it, not mkstemp's 0600
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
