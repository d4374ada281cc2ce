"""Timeline files (.toml / .json): the seed's per-bone moves as a small text file.

``quatrig.load("wave.toml")`` reads one into a :class:`~quatrig.anim.FrameClip`
(sampled at the file's ``fps``; the :class:`~quatrig.anim.timeline.Timeline`
itself is in ``clip.metadata["timeline"]``, or ask ``as_timeline=True``).  The
schema is documented in :func:`quatrig.anim.timeline.timeline_from_dict` and
``docs/animation.md``; angles in files are degrees unless ``degrees = false``.

Malformed files raise :class:`~quatrig.errors.FormatError` naming the key and
the line (TOML), or the JSON pointer and line (JSON).
"""

from __future__ import annotations

import json
import os
import re

from ..anim.timeline import Timeline, TimelineSpecError, timeline_from_dict
from ..errors import FormatError, QuatrigError

try:  # Python 3.11+
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    try:
        import tomli as _toml
    except ModuleNotFoundError:
        _toml = None

__all__ = ["read", "loads", "toml_key_lines", "json_value_lines"]

_MAX_BYTES = 16 * 1024 * 1024


def read(path, fps: float | None = None, as_timeline: bool = False, format: str | None = None):
    """Read a timeline file.

    Parameters
    ----------
    path : str or os.PathLike
    fps : float, optional
        Frame rate of the clip (default: the file's ``fps``, else 30).
    as_timeline : bool
        Return the :class:`Timeline` instead of a clip.
    format : {'toml', 'json'}, optional
        Default: from the extension.

    Returns
    -------
    FrameClip (or Timeline)

    Raises
    ------
    FormatError
        Syntax errors and bad entries, with the line (and JSON pointer).
    """
    p = os.fspath(path)
    fmt = (format or os.path.splitext(p)[1].lstrip(".")).lower()
    if os.path.getsize(p) > _MAX_BYTES:
        raise FormatError(f"expected a small timeline file (≤ {_MAX_BYTES} bytes), found {os.path.getsize(p)}", p)
    with open(p, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise FormatError(f"expected UTF-8 text, found byte 0x{raw[e.start]:02x}", p, line=line) from None
    tl = loads(text, fmt, path=p)
    return tl if as_timeline else tl.to_clip(fps)


def loads(text: str, format: str = "toml", path: str = "<string>") -> Timeline:
    """Parse timeline text (``format`` 'toml' or 'json') into a :class:`Timeline`."""
    fmt = format.lower()
    if fmt == "toml":
        if _toml is None:  # pragma: no cover - Python 3.10 without tomli
            raise QuatrigError("reading TOML on Python 3.10 needs the 'tomli' package: pip install tomli")
        try:
            data = _toml.loads(text)
        except _toml.TOMLDecodeError as e:
            msg = str(e)
            m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
            line = getattr(e, "lineno", None) or (int(m.group(1)) if m else None)
            col = getattr(e, "colno", None) or (int(m.group(2)) if m else None)
            msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", getattr(e, "msg", msg))
            raise FormatError(f"TOML syntax: {msg}", path, line=line, column=col) from None
        where = toml_key_lines(text)
    elif fmt == "json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise FormatError(f"JSON syntax: {e.msg}", path, line=e.lineno, column=e.colno) from None
        except RecursionError:
            raise FormatError("JSON nested too deeply", path) from None
        where = None
    else:
        raise FormatError(f"expected a .toml or .json timeline, found format {format!r}", path)
    try:
        return timeline_from_dict(data)
    except TimelineSpecError as e:
        keys = e.keys
        name = "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in keys).lstrip(".")
        msg = f"{name}: {e.message}" if name else e.message
        if fmt == "toml":
            raise FormatError(msg, path, line=_lookup(where, keys)) from None
        pointer = "/" + "/".join(str(k).replace("~", "~0").replace("/", "~1") for k in keys) if keys else None
        raise FormatError(msg, path, line=_lookup(json_value_lines(text), keys), pointer=pointer) from None
    except QuatrigError as e:
        raise FormatError(str(e), path) from None


def _lookup(lines: dict, keys: tuple) -> int | None:
    """Line of the longest recorded prefix of ``keys``."""
    for n in range(len(keys), -1, -1):
        if tuple(keys[:n]) in lines:
            return lines[tuple(keys[:n])]
    return None


_KEY = r'(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|\'[^\']*\')'
_HEADER = re.compile(rf"^\s*(\[\[?)\s*({_KEY}(?:\s*\.\s*{_KEY})*)\s*\]\]?")
_ASSIGN = re.compile(rf"^\s*({_KEY}(?:\s*\.\s*{_KEY})*)\s*=")
_INLINE_KEY = re.compile(rf"({_KEY})\s*=")


def _split_key(k: str) -> tuple:
    parts = re.findall(_KEY, k)
    return tuple(p[1:-1] if p[:1] in "\"'" else p for p in parts)


def toml_key_lines(text: str) -> dict[tuple, int]:
    """Map key paths (('move', 3, 'angle'), …) to 1-based lines, for error messages.

    Understands table headers, arrays of tables, dotted keys, inline tables and
    multi-line arrays of inline tables one per line; good enough to point at a line.

    Examples
    --------
    >>> lines = toml_key_lines('a = 1\\n[[move]]\\nbone = "x"\\n[[move]]\\nangle = 3\\n')
    >>> lines[("move", 1, "angle")], lines[("move", 0)]
    (5, 2)
    """
    out: dict[tuple, int] = {}
    counters: dict[tuple, int] = {}
    table: tuple = ()
    array_key: tuple | None = None
    array_index = -1
    depth = 0
    for n, line in enumerate(text.splitlines(), start=1):
        stripped = line.split("#", 1)[0] if '"' not in line and "'" not in line else line
        if array_key is not None:
            if stripped.lstrip().startswith("{"):
                array_index += 1
                out.setdefault(array_key + (array_index,), n)
                for k in _INLINE_KEY.findall(stripped):
                    out.setdefault(array_key + (array_index,) + _split_key(k), n)
            depth += stripped.count("[") - stripped.count("]")
            if depth <= 0:
                array_key = None
            continue
        m = _HEADER.match(stripped)
        if m:
            path = _split_key(m.group(2))
            if m.group(1) == "[[":
                i = counters.get(path, -1) + 1
                counters[path] = i
                table = path + (i,)
            else:
                table = path
            out.setdefault(table, n)
            continue
        m = _ASSIGN.match(stripped)
        if m:
            key = table + _split_key(m.group(1))
            out.setdefault(key, n)
            rest = stripped[m.end() :]
            for k in _INLINE_KEY.findall(rest):
                out.setdefault(key + _split_key(k), n)
            opened = rest.count("[") - rest.count("]")
            if rest.strip().startswith("[") and opened > 0:
                array_key, array_index, depth = key, -1, opened
                if "{" in rest:
                    array_index = rest.count("{") - 1
                    out.setdefault(key + (0,), n)
    return out


_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[{}\[\]:,]|[^\s{}\[\]:,"]+')


def json_value_lines(text: str) -> dict[tuple, int]:
    """Map key paths of a (valid) JSON text to the 1-based line where each value starts (iterative).

    Examples
    --------
    >>> json_value_lines('{"move": [\\n {"bone": 1},\\n {"angle": 2}]}')[("move", 1, "angle")]
    3
    """
    out: dict[tuple, int] = {(): 1}
    stack: list[list] = []  # [kind, path, key_or_index, expecting_key]
    line_starts = [0] + [m.end() for m in re.finditer(r"\n", text)]
    import bisect

    def line_of(pos: int) -> int:
        return bisect.bisect_right(line_starts, pos)

    for m in _TOKEN.finditer(text):
        tok = m.group(0)
        if tok in ":":
            continue
        if tok == ",":
            if stack and stack[-1][0] == "arr":
                stack[-1][2] += 1
            elif stack:
                stack[-1][3] = True
            continue
        if tok in "}]":
            if stack:
                stack.pop()
            continue
        if stack and stack[-1][0] == "obj" and stack[-1][3]:
            try:
                stack[-1][2] = json.loads(tok)
            except ValueError:
                stack[-1][2] = tok
            stack[-1][3] = False
            out.setdefault(stack[-1][1] + (stack[-1][2],), line_of(m.start()))
            continue
        path = (stack[-1][1] + (stack[-1][2],)) if stack else ()
        out[path] = line_of(m.start())
        if tok == "{":
            stack.append(["obj", path, None, True])
        elif tok == "[":
            stack.append(["arr", path, 0, False])
    return out
