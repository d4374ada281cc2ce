"""Reading BVH text into a :class:`~quatrig.anim.FrameClip`."""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from ...anim import FrameClip
from ...errors import FormatError, QuatrigError, SkeletonError
from ...skeleton import Skeleton
from ._channels import layout_of, values_to_pose
from ._hierarchy import Header, Locator, parse_header
from ._numbers import scan_numbers, token_spans

__all__ = ["read", "read_header"]

#: With no channels at all, more frames than this are refused (nothing bounds them by bytes).
MAX_EMPTY_FRAMES = 1_000_000


def _is_text(s: str) -> bool:
    """A str is BVH text if it has a line break, or starts with 'HIERARCHY' + whitespace and names no file."""
    if "\n" in s or "\r" in s:
        return True
    if re.match(r"\s*HIERARCHY\s", s) is None:
        return False
    try:
        return not os.path.exists(s)
    except (OSError, ValueError):  # too long a name, NUL in it
        return True


def _source(path_or_text) -> tuple[bytes, str, Path | None]:
    if isinstance(path_or_text, (bytes, bytearray, memoryview)):
        return bytes(path_or_text), "<bytes>", None
    if isinstance(path_or_text, str) and _is_text(path_or_text):
        return path_or_text.encode("utf-8"), "<string>", None
    if isinstance(path_or_text, (str, os.PathLike)):
        p = Path(path_or_text)
        try:
            return p.read_bytes(), str(p), p
        except FileNotFoundError:
            raise QuatrigError(f"{p}: no such file") from None
        except IsADirectoryError:
            raise QuatrigError(f"{p}: is a directory, not a BVH file") from None
    raise QuatrigError(f"expected a path, BVH text or bytes, got {type(path_or_text).__name__}")


def _end_site_names(h: Header) -> list[str]:
    taken = {n for n, e in zip(h.names, h.end_sites, strict=True) if not e}
    names = list(h.names)
    for j, e in enumerate(h.end_sites):
        if not e:
            continue
        p = h.parents[j]
        base = (names[p] if p >= 0 else "Root") + "_End"
        name, k = base, 2
        while name in taken:
            name, k = f"{base}{k}", k + 1
        taken.add(name)
        names[j] = name
    return names


def read_header(path_or_text, *, strict: bool = True) -> Header:
    """Only the header of a BVH file: joints as written, channels, frame count and time.

    The motion block is not parsed, so this is quick on any file (a truncated
    one too).

    Parameters
    ----------
    path_or_text : str, os.PathLike or bytes
        As for :func:`read`.
    strict : bool
        As for :func:`read` (False: a file that ends after the hierarchy is fine).

    Returns
    -------
    Header
        ``names`` (J,) list of str in file order — End Sites are ``''`` here
        (:func:`read` names them ``<parent>_End``); ``parents`` (J,) ints, -1
        for roots; ``offsets`` J (x, y, z) tuples in file units; ``channels``
        J tuples of channel names (() for End Sites); ``end_sites`` (J,) bools;
        ``frames`` as declared; ``frame_time`` (seconds) and ``frame_time_text``.

    Examples
    --------
    >>> h = read_header('HIERARCHY ROOT a { OFFSET 0 0 0 CHANNELS 1 Yrotation End Site { OFFSET 0 1 0 } } '
    ...                 'MOTION Frames: 1000 Frame Time: 0.01 1')
    >>> h.names, h.parents, h.channels, h.frames
    (['a', ''], [-1, 0], [('Yrotation',), ()], 1000)
    """
    data, name, _ = _source(path_or_text)
    return parse_header(data, Locator(data, name), strict)


def read(path_or_text, *, strict: bool = True, scale: float = 1.0, name: str | None = None) -> FrameClip:
    """Read a BVH file into a clip of local quaternions.

    Joint order is the file's; End Sites become leaf joints ``<parent>_End``
    (made unique) flagged in ``skeleton.end_sites``.  Per joint, R = the
    product of its rotation channels in listed order (``Zrotation Xrotation
    Yrotation`` = Rz·Rx·Ry = ``quat.from_euler(a, 'ZXY', degrees=True)``);
    position channels replace the OFFSET (a missing component is 0).

    Parameters
    ----------
    path_or_text : str, os.PathLike or bytes
        A path, or the BVH text itself (a str with a line break, or one that
        starts with ``HIERARCHY`` and a space and is not the name of a file),
        or its bytes.
    strict : bool
        If False, a truncated motion block loads its complete frames (with a
        warning), values past the declared count are ignored, and a file that
        ends after the hierarchy gives the rest pose.
    scale : float
        Multiplies offsets and position channels (0.01: centimetres → metres).
    name : str, optional
        Clip name (default: the file's stem).

    Returns
    -------
    FrameClip
        ``metadata['bvh']`` holds ``channels`` (a tuple of channel names per
        joint, () for End Sites), ``rotation_orders`` (per joint, e.g. 'ZXY',
        'ZX' or ''), ``names``, ``frame_time`` and ``frame_time_text``,
        ``frames_declared``, ``frames_read``, ``first_values`` (the first frame's
        channel values, so that a rewrite keeps the file's Euler branch and 360°
        winding), ``value_ranges`` (per channel [min, max]: angles a file kept
        within ±180° are written back within it), ``encoding``, ``path``, ``scale``.

    Raises
    ------
    FormatError
        Anything malformed: the message gives file:line:column, what was
        expected and what was found.

    Examples
    --------
    >>> text = '''HIERARCHY
    ... ROOT hip
    ... { OFFSET 0 0 0
    ...   CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    ...   End Site
    ...   { OFFSET 0 10 0 }
    ... }
    ... MOTION
    ... Frames: 2
    ... Frame Time: .5
    ... 0 0 0 0 0 0
    ... 1 0 0 90 0 0
    ... '''
    >>> clip = read(text)
    >>> clip.names, len(clip), clip.fps
    (('hip', 'hip_End'), 2, 2.0)
    >>> clip.world_positions()[:, 1].round(6)
    array([[ 0., 10.,  0.],
           [-9.,  0.,  0.]])
    """
    scale = float(scale)
    if not np.isfinite(scale) or scale == 0:
        raise QuatrigError(f"scale must be a finite, non-zero number, got {scale}")
    data, path, p = _source(path_or_text)
    loc = Locator(data, path)
    h = parse_header(data, loc, strict)
    names = _end_site_names(h)
    offsets = np.array(h.offsets, dtype=np.float64).reshape(-1, 3)
    try:
        sk = Skeleton(names, h.parents, offsets * scale, end_sites=h.end_sites)
    except SkeletonError as exc:
        dup = next((n for k, n in enumerate(names) if n in names[:k]), None)
        if dup is not None:
            k2 = len(names) - 1 - names[::-1].index(dup)
            raise loc.error(f"duplicate joint name {dup!r} (first at line {loc.where(h.lines[names.index(dup)])[0]})",
                            h.lines[k2]) from None  # fmt: skip
        raise FormatError(str(exc), path=path) from None
    lay = layout_of(h.channels)
    c = lay.width
    f_decl = h.frames
    if not h.has_motion or f_decl == 0:
        values = np.zeros((0, c))
        extra = scan_numbers(data, h.motion_start, len(data), 0).extra if h.has_motion else -1
        if extra >= 0:
            msg = f"more values than declared: 'Frames: 0', then found {loc.token_at(extra)}"
            if strict:
                raise loc.error(msg, extra)
            warnings.warn(str(loc.error(msg + " (ignored)", extra)), stacklevel=2)
    else:
        if c == 0:
            if f_decl > MAX_EMPTY_FRAMES:
                raise loc.error(f"absurd frame count: Frames: {f_decl} with no channels at all", h.motion_start)
            values = np.zeros((f_decl, 0))
            scan_extra = scan_numbers(data, h.motion_start, len(data), 0).extra
            if scan_extra >= 0 and strict:
                raise loc.error(f"more values than declared: the joints have no channels, found "
                                f"{loc.token_at(scan_extra)}", scan_extra)  # fmt: skip
        else:
            values = _motion_values(data, loc, h, c, strict)
    n_frames = values.shape[0]
    if n_frames == 0:
        values = np.zeros((1, c))
        rot, trans = values_to_pose(values, lay, offsets)
        trans = np.broadcast_to(offsets, trans.shape).copy()  # no frames: the rest pose
    else:
        lo, hi = values.min(axis=0), values.max(axis=0)  # NaN and ±inf show in them: no separate pass
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            _not_finite(data, loc, h, values)
        rot, trans = values_to_pose(values, lay, offsets)
    if scale != 1.0:
        trans *= scale
    meta = {
        "channels": list(h.channels),
        "rotation_orders": ["".join(ch[0] for ch in chans if ch.endswith("rotation")) for chans in h.channels],
        "names": tuple(names),
        "frame_time": h.frame_time,
        "frame_time_text": h.frame_time_text,
        "frames_declared": f_decl,
        "frames_read": n_frames,
        "first_values": values[0].tolist() if n_frames else None,
        "value_ranges": np.stack([lo, hi], axis=1).tolist() if n_frames else None,
        "encoding": h.encoding,
        "path": path,
        "scale": float(scale),
    }
    fps = 1.0 / h.frame_time if h.frame_time > 0 else 30.0
    clip_name = name if name is not None else (p.stem if p is not None else "")
    if scale != 1.0:  # a scale can overflow a finite value: let the constructor check
        return FrameClip(sk, rot, trans, fps=fps, name=clip_name, metadata={"bvh": meta})
    # the pose kernels give unit, sign-continuous rotations; the values (so the translations) were checked finite
    return FrameClip._trusted(sk, rot, trans, fps=fps, name=clip_name, metadata={"bvh": meta})


def _motion_values(data: bytes, loc: Locator, h: Header, c: int, strict: bool) -> np.ndarray:
    want = h.frames * c
    scan = scan_numbers(data, h.motion_start, len(data), min(want, 1 << 62))
    n = len(scan.values)
    if scan.bad >= 0:
        tok = loc.token_at(scan.bad)
        low = tok.lower().strip("'\"+-")
        if low in ("nan", "inf", "infinity"):
            msg = f"expected a finite number in frame {n // c + 1}, found {tok}"
        else:
            msg = f"expected a number (value {n % c + 1} of {c} in frame {n // c + 1}), found {tok}"
        raise loc.error(msg, scan.bad)
    if n < want:
        complete = n // c
        msg = (f"truncated motion: 'Frames: {h.frames}' × {c} channels needs {want} values, found {n} "
               f"({complete} complete frame{'s' if complete != 1 else ''}")  # fmt: skip
        # point just after the last value read (or after the frame time when there is none)
        at = int(token_spans(data, h.motion_start, len(data), np.array([n - 1]))[1][0]) if n else h.motion_start
        if strict:
            raise loc.error(msg + "; strict=False loads them)", at)
        if complete == 0:
            raise loc.error(msg + "; nothing to load)", at)
        warnings.warn(str(loc.error(msg + " loaded)", at)), stacklevel=3)
        return scan.values[: complete * c].reshape(complete, c)
    if scan.extra >= 0:
        msg = (f"more values than declared: 'Frames: {h.frames}' × {c} channels = {want} values, then found "
               f"{loc.token_at(scan.extra)}")  # fmt: skip
        if strict:
            raise loc.error(msg, scan.extra)
        warnings.warn(str(loc.error(msg + " (ignored)", scan.extra)), stacklevel=3)
    return scan.values.reshape(h.frames, c)


def _not_finite(data: bytes, loc: Locator, h: Header, values: np.ndarray) -> None:
    k = int(np.flatnonzero(~np.isfinite(values.ravel()))[0])
    s, _ = token_spans(data, h.motion_start, len(data), np.array([k]))
    c = values.shape[1]
    raise loc.error(f"expected a finite number in frame {k // c + 1}, found {loc.token_at(int(s[0]))} "
                    "(it overflows a double)", int(s[0]))  # fmt: skip
