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

from .. import ik  # noqa: F401  (registers the reach / look_at moves and the [limits] table)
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
        except RecursionError:
            raise FormatError("TOML nested too deeply", path) from None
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


_BARE = re.compile(r"[A-Za-z0-9_-]+")


class _TomlScanner:
    """Walks a (syntactically valid) TOML text and records the line where each key path starts.

    Knows strings (basic, literal and their multi-line forms, with escapes), comments, table headers,
    arrays of tables, dotted keys, inline tables and arrays (nested, several per line).
    """

    def __init__(self, text: str) -> None:
        self.s = text
        self.n = len(text)
        self.i = 0
        self.line = 1
        self.out: dict[tuple, int] = {}

    def _adv(self, k: int = 1) -> None:
        self.line += self.s.count("\n", self.i, self.i + k)
        self.i += k

    def _skip(self, newlines: bool) -> None:
        s = self.s
        while self.i < self.n:
            c = s[self.i]
            if c in " \t\r" or (newlines and c == "\n"):
                self._adv()
            elif c == "#":
                j = s.find("\n", self.i)
                self.i = self.n if j < 0 else j
            else:
                return

    def _record(self, path: tuple, line: int) -> None:
        for k in range(1, len(path) + 1):
            self.out.setdefault(path[:k], line)

    def _string(self) -> str:
        s, i = self.s, self.i
        for q in ('"""', "'''"):
            if s.startswith(q, i):
                j = i + 3
                while True:
                    j = s.find(q, j)
                    if j < 0:
                        j = self.n
                        break
                    if q[0] == '"':  # an odd number of backslashes before it escapes the first quote
                        b = j
                        while b > i + 3 and s[b - 1] == "\\":
                            b -= 1
                        if (j - b) % 2:
                            j += 1
                            continue
                    break
                end = j + 3
                while end < self.n and s[end] == q[0] and end - j < 5:  # up to two quotes may close it
                    end += 1
                text = s[i + 3 : end - 3]
                self._adv(end - i)
                return text
        q = s[i]
        j = i + 1
        while j < self.n and s[j] != q and s[j] != "\n":
            j += 2 if (q == '"' and s[j] == "\\") else 1
        text = s[i + 1 : j]
        self._adv(j + 1 - i)
        return text

    def _key(self) -> tuple:
        parts = []
        while True:
            self._skip(False)
            if self.i < self.n and self.s[self.i] in "\"'":
                raw = self._string()
                parts.append(raw.encode().decode("unicode_escape") if "\\" in raw else raw)
            else:
                m = _BARE.match(self.s, self.i)
                if not m:
                    break
                parts.append(m.group(0))
                self._adv(m.end() - self.i)
            self._skip(False)
            if self.i < self.n and self.s[self.i] == ".":
                self._adv()
                continue
            break
        return tuple(parts)

    def _value(self, path: tuple, depth: int) -> None:
        self._skip(False)
        if self.i >= self.n:
            return
        c = self.s[self.i]
        if c in "\"'":
            self._string()
        elif c == "[" and depth < 500:
            self._adv()
            index = 0
            while True:
                self._skip(True)
                if self.i >= self.n or self.s[self.i] == "]":
                    self._adv()
                    return
                if self.s[self.i] == ",":
                    index += 1
                    self._adv()
                    continue
                self._record(path + (index,), self.line)
                self._value(path + (index,), depth + 1)
        elif c == "{" and depth < 500:
            self._adv()
            while True:
                self._skip(False)
                if self.i >= self.n or self.s[self.i] == "}":
                    self._adv()
                    return
                if self.s[self.i] == ",":
                    self._adv()
                    continue
                line = self.line
                key = self._key()
                if not key:  # not valid TOML; stop here
                    self.i = self.n
                    return
                self._record(path + key, line)
                self._skip(False)
                if self.i < self.n and self.s[self.i] == "=":
                    self._adv()
                self._value(path + key, depth + 1)
        else:  # number, boolean, date: up to a delimiter
            j = self.i
            while j < self.n and self.s[j] not in ",]}\n#":
                j += 1
            self._adv(max(j - self.i, 1))

    def scan(self) -> dict[tuple, int]:
        counters: dict[tuple, int] = {}
        table: tuple = ()
        while True:
            self._skip(True)
            if self.i >= self.n:
                return self.out
            line = self.line
            if self.s[self.i] == "[":
                double = self.s.startswith("[[", self.i)
                self._adv(2 if double else 1)
                path = self._key()
                self._skip(False)
                self._adv(2 if double else 1)
                if double:
                    k = counters.get(path, -1) + 1
                    counters[path] = k
                    # a sub-table of an array element ([[move.x]]) counts within that element
                    table = path + (k,)
                else:
                    table = path
                self._record(table, line)
                continue
            key = self._key()
            if not key:  # not valid TOML; stop here
                return self.out
            self._record(table + key, line)
            self._skip(False)
            if self.i < self.n and self.s[self.i] == "=":
                self._adv()
            self._value(table + key, 0)


def toml_key_lines(text: str) -> dict[tuple, int]:
    """Map key paths (('move', 3, 'angle'), …) to 1-based lines, for error messages.

    A small scanner of valid TOML: strings of every kind (so ``[[move]]`` inside a
    ``\"\"\"`` string is text, not a header), comments, table headers, arrays of tables,
    dotted keys, and inline tables and arrays nested to any depth, several on one line.

    Examples
    --------
    >>> lines = toml_key_lines('a = 1\\n[[move]]\\nbone = "x"\\n[[move]]\\nangle = 3\\n')
    >>> lines[("move", 1, "angle")], lines[("move", 0)]
    (5, 2)
    >>> toml_key_lines('m = [\\n {a = 1}, {a = 2},\\n {a = "x"}]\\n')[("m", 2, "a")]
    3
    """
    return _TomlScanner(text).scan()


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
