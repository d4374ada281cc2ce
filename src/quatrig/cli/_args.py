"""Argument types and shared checks of the ``quatrig`` subcommands.

Every option value that can be checked without the input file is checked by an argparse ``type=`` function
here: a bad value is a usage error (the usage line and one message, exit 2), never a traceback.  Values that
depend on the file (a frame past the end, a time after the clip, an unknown joint) are checked by the
commands and raise :class:`~quatrig.errors.QuatrigError` (one line, exit 1).
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
import re
from pathlib import Path

from ..errors import QuatrigError

__all__ = [
    "positive_int", "nonnegative_int", "positive_float", "nonnegative_float", "size", "frames", "samples",
    "camera", "color", "animation", "check_output", "check_input", "joint_error", "CAMERA_NAMES",
]  # fmt: skip

#: Named camera views (the same as :data:`quatrig.render.output.CAMERAS`, which is not imported here: it
#: pulls in the renderer).
CAMERA_NAMES = ("front", "back", "left", "right", "side", "top", "three-quarter")


def _number(text: str, kind=float):
    try:
        v = kind(text)
    except (TypeError, ValueError):
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if kind is float and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """An int > 0 (``--dpi``).

    >>> positive_int('110')
    110
    """
    v = _number(text, int)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive whole number, got {text!r}")
    return v


def nonnegative_int(text: str) -> int:
    """An int >= 0 (``--frame``).

    >>> nonnegative_int('0')
    0
    """
    v = _number(text, int)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite float > 0 (``--fps``).

    >>> positive_float('12.5')
    12.5
    """
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def nonnegative_float(text: str) -> float:
    """A finite float >= 0 (``--time``, seconds).

    >>> nonnegative_float('0')
    0.0
    """
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text!r}")
    return v


def size(text: str) -> tuple[int, int]:
    """'WxH' → (W, H), each 16 … 8192 pixels (``--size``, ``--window-size``).

    >>> size('1280x720'), size('640X360')
    ((1280, 720), (640, 360))
    """
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m:
        raise argparse.ArgumentTypeError(f"must look like 1280x720 (width x height in pixels), got {text!r}")
    w, h = int(m[1]), int(m[2])
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"width and height must be 16 to 8192 pixels, got {text!r}")
    return w, h


def frames(text: str) -> slice:
    """'A:B' → slice(A, B): frames A to B-1, either side optional (``--frames``).

    >>> frames('10:20'), frames(':5'), frames('3:')
    (slice(10, 20, None), slice(None, 5, None), slice(3, None, None))
    """
    m = re.fullmatch(r"\s*(\d*)\s*:\s*(\d*)\s*", str(text))
    if not m:
        raise argparse.ArgumentTypeError(f"must look like A:B (frames A to B-1, e.g. 0:120 or 30:), got {text!r}")
    a = int(m[1]) if m[1] else None
    b = int(m[2]) if m[2] else None
    if a is not None and b is not None and b <= a:
        raise argparse.ArgumentTypeError(f"A:B must have B > A (frames A to B-1), got {text!r}")
    return slice(a, b)


def samples(text: str) -> int:
    """0 (off) or a power of two from 2 to 16 (``--samples``).

    >>> samples('0'), samples('4')
    (0, 4)
    """
    v = _number(text, int)
    if v not in (0, 2, 4, 8, 16):
        raise argparse.ArgumentTypeError(f"must be 0 (off), 2, 4, 8 or 16, got {text!r}")
    return v


def camera(text: str) -> str:
    """A camera spec: a view name, 'YAW,PITCH[,DIST]' (degrees; DIST > 0), 'follow' or 'follow,VIEW'.

    >>> camera('Front'), camera('30,10'), camera('follow,side')
    ('front', '30,10', 'follow,side')
    """
    key = str(text).lower().replace(" ", "")
    rest = key
    follow = key == "follow" or key.startswith("follow,")
    if follow:
        rest = key[len("follow,") :] if key.startswith("follow,") else ""
    if (follow and rest == "") or rest in CAMERA_NAMES:
        return key
    parts = rest.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    ok = len(vals) == 2 or (len(vals) == 3 and not follow)
    if ok and all(math.isfinite(v) for v in vals) and (len(vals) == 2 or vals[2] > 0):
        return key
    raise argparse.ArgumentTypeError(
        f"must be one of {', '.join(CAMERA_NAMES)}, YAW,PITCH[,DIST] in degrees (DIST > 0), follow or "
        f"follow,VIEW; got {text!r}"
    )


def color(text: str) -> str:
    """'#rrggbb' or a colour name that :func:`quatrig.render.scene.parse_color` knows (``--color``).

    >>> color('#ff8000')
    '#ff8000'
    """
    from ..errors import RenderError
    from ..render.scene import parse_color

    try:
        parse_color(text)
    except RenderError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def animation(text: str):
    """``--animation`` NAME|INDEX|all: kept as given (a name wins over an index when the file is read).

    >>> animation('Walk'), animation('1'), animation('ALL')
    ('Walk', '1', 'all')
    """
    if str(text).lower() == "all":
        return "all"
    if not str(text):
        raise argparse.ArgumentTypeError("must be an animation name, an index (0 is the first) or 'all'")
    return text


def check_output(path, force: bool) -> Path:
    """The output path after checking it may be written: 'OUT exists; use --force to replace it'."""
    p = Path(os.fspath(path))
    if p.is_dir():
        raise QuatrigError(f"{p} is a folder; give a file name")
    if p.exists() and not force:
        raise QuatrigError(f"{p} exists; use --force to replace it")
    if not p.parent.exists():
        raise QuatrigError(f"{p.parent}: no such folder")
    return p


def check_input(path) -> Path:
    """The input path after checking it is a file we can open (so a missing file is reported first)."""
    p = Path(os.fspath(path))
    if p.is_dir():
        raise QuatrigError(f"{p} is a folder, not a file")
    if not p.exists():
        raise QuatrigError(f"{p}: no such file")
    return p


def joint_error(name: str, names, path=None) -> QuatrigError:
    """'no joint NAME; did you mean X?' (case-insensitive close matches), with a pointer to the full list.

    >>> str(joint_error('lElbw', ['Hips', 'lElbow', 'Spine'], 'a.bvh'))
    "no joint 'lElbw'; did you mean lElbow? (all joints: quatrig info a.bvh)"
    """
    lower = {}
    for n in names:
        lower.setdefault(str(n).lower(), str(n))
    close = difflib.get_close_matches(str(name).lower(), list(lower), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(lower[c] for c in close)}?" if close else ""
    where = f"quatrig info {os.fspath(path)}" if path is not None else "quatrig info FILE"
    return QuatrigError(f"no joint {name!r}{hint} (all joints: {where})")
