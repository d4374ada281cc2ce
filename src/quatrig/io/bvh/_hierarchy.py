"""The BVH header: HIERARCHY (a forest of joints), then MOTION's frame count and frame time.

An iterative parser (an explicit stack, no recursion: thousands of nested
joints are fine) over whitespace-separated tokens; every error names the line
and column and says what was expected and what was found.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ...errors import FormatError
from ._numbers import NUMBER

__all__ = ["Header", "parse_header", "CHANNEL_NAMES", "Locator"]

#: Canonical channel names; file names are matched case-insensitively.
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_BY_LOWER = {c.lower().encode(): c for c in CHANNEL_NAMES}
_KEYWORDS = {b"HIERARCHY", b"ROOT", b"JOINT", b"End", b"OFFSET", b"CHANNELS", b"{", b"}", b"MOTION"}
_TOKEN = re.compile(rb"\S+")
_INT = re.compile(rb"[+-]?[0-9]+")
#: Frame times outside this range (seconds) are refused as absurd.
FRAME_TIME_RANGE = (1e-6, 3600.0)


class Locator:
    """Line and column (1-based) of byte offsets in a buffer; CRLF, LF and lone CR all end a line."""

    def __init__(self, data: bytes, path: str) -> None:
        self.data = data
        self.path = path

    def where(self, offset: int) -> tuple[int, int]:
        d = self.data
        offset = max(0, min(offset, len(d)))
        line = 1 + d.count(b"\n", 0, offset) + d.count(b"\r", 0, offset) - d.count(b"\r\n", 0, offset)
        if offset > 0 and d[offset - 1 : offset + 1] == b"\r\n":
            line -= 1  # an offset between CR and LF is still on the CR's line
        last = max(d.rfind(b"\n", 0, offset), d.rfind(b"\r", 0, offset))
        return line, offset - last

    def error(self, message: str, offset: int, column: bool = True) -> FormatError:
        line, col = self.where(offset)
        return FormatError(message, path=self.path, line=line, column=col if column else None)

    def token_at(self, offset: int, width: int = 24) -> str:
        """The token starting at ``offset`` (shortened), for messages."""
        m = _TOKEN.match(self.data, offset)
        if m is None:
            return "end of file"
        tok = m.group()
        text = tok[:width].decode("utf-8", "replace") + ("…" if len(tok) > width else "")
        return repr(text)


@dataclass
class Header:
    """What the header says; joints in file order (End Sites included)."""

    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[tuple[float, float, float]] = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    end_sites: list[bool] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)  # byte offset of each joint's keyword
    frames: int = 0
    frame_time: float = 0.0
    frame_time_text: str = ""
    motion_start: int = 0  # byte offset just after the frame time
    has_motion: bool = False
    encoding: str = "utf-8"


def _describe(tok: bytes | None) -> str:
    """A token as an error message shows it: its text (24 characters at most), or what it is if not text."""
    if tok is None:
        return "end of file"
    if tok.startswith((b"\xff\xfe", b"\xfe\xff")):
        return "UTF-16 text (save the file as UTF-8 or ASCII)"
    try:
        text = tok[:24].decode("utf-8")
    except UnicodeDecodeError as e:
        text = tok[: e.start].decode("utf-8") if e.start >= len(tok[:24]) - 3 else None
    if text is None or any(ord(c) < 32 and c not in "\t\r\n" for c in text):
        printable = bytes(b for b in tok[:8] if 32 <= b < 127).decode("ascii")
        return f"binary data (starting {printable!r}…)" if printable else "binary data"
    return repr(text + ("…" if len(tok) > 24 else ""))


class _Tokens:
    def __init__(self, data: bytes, loc: Locator) -> None:
        self.data = data
        self.loc = loc
        self._it = _TOKEN.finditer(data)
        self._peek: re.Match | None = None
        self.end = 0  # end offset of the last token taken

    def peek(self) -> re.Match | None:
        if self._peek is None:
            self._peek = next(self._it, None)
        return self._peek

    def take(self) -> tuple[bytes | None, int]:
        m = self.peek()
        self._peek = None
        if m is None:
            return None, len(self.data)
        self.end = m.end()
        return m.group(), m.start()

    def same_line(self) -> bool:
        """Whether the next token is on the line of the last one taken."""
        m = self.peek()
        if m is None:
            return False
        gap = self.data[self.end : m.start()]
        return b"\n" not in gap and b"\r" not in gap

    def fail(self, expected: str, tok: bytes | None, offset: int) -> FormatError:
        return self.loc.error(f"expected {expected}, found {_describe(tok)}", offset)


def _number(toks: _Tokens, what: str) -> float:
    tok, off = toks.take()
    if tok is None or NUMBER.fullmatch(tok) is None:
        if tok is not None and tok.lower().lstrip(b"+-") in (b"nan", b"inf", b"infinity"):
            raise toks.loc.error(f"{what} must be a finite number, found {_describe(tok)}", off)
        raise toks.fail(what, tok, off)
    v = float(tok)
    if v != v or v in (float("inf"), float("-inf")):
        raise toks.loc.error(f"{what} must be a finite number, found {_describe(tok)} (overflows)", off)
    return v


def _decode(names: list[bytes]) -> tuple[list[str], str]:
    try:
        return [n.decode("utf-8") for n in names], "utf-8"
    except UnicodeDecodeError:
        return [n.decode("latin-1") for n in names], "latin-1"


def parse_header(data: bytes, loc: Locator, strict: bool = True) -> Header:
    """Parse HIERARCHY … MOTION / Frames / Frame Time; iterative.

    Returns
    -------
    Header
        With ``motion_start`` at the first byte after the frame time.
    """
    h = Header()
    toks = _Tokens(data, loc)
    tok, off = toks.take()
    if tok is not None and tok.startswith(b"\xef\xbb\xbf"):  # UTF-8 byte order mark
        tok = tok[3:] or None
        if tok is None:
            tok, off = toks.take()
    if tok != b"HIERARCHY":
        raise toks.fail("'HIERARCHY' at the start of a BVH file", tok, off)
    raw_names: list[bytes] = []
    # stack of open joints: (joint index, offset of its '{', has_offset, has_channels)
    stack: list[list] = []
    while True:
        tok, off = toks.take()
        if tok is None:
            if stack:
                j = stack[-1][0]
                raise loc.error(
                    f"missing brace: expected '}}' closing {_joint_text(h, raw_names, j)} "
                    f"(opened at line {loc.where(stack[-1][1])[0]}), found end of file",
                    off,
                )
            if not raw_names:
                raise toks.fail("'ROOT' after HIERARCHY", tok, off)
            if strict:
                raise toks.fail("'MOTION' after the hierarchy", tok, off)
            break
        if tok in (b"ROOT", b"JOINT") or tok == b"End":
            if tok == b"ROOT" and stack:
                raise loc.error(f"expected 'JOINT' or 'End Site' inside {_joint_text(h, raw_names, stack[-1][0])}, "
                                "found 'ROOT' (a missing '}'?)", off)  # fmt: skip
            if tok != b"ROOT" and not stack:
                what = "'JOINT'" if tok == b"JOINT" else "'End Site'"
                raise loc.error(f"expected 'ROOT' or 'MOTION', found {what} outside any joint (an extra '}}'?)", off)
            if stack and h.end_sites[stack[-1][0]]:
                raise loc.error(f"an End Site has no children; expected 'OFFSET' or '}}', found {_describe(tok)}", off)
            end_site = tok == b"End"
            if end_site:
                t2, o2 = toks.take()
                if t2 != b"Site":
                    raise toks.fail("'Site' after 'End'", t2, o2)
                name = b""
            else:
                parts = []
                while toks.same_line() and toks.peek().group() != b"{":
                    parts.append(toks.take()[0])
                if not parts:
                    t2 = toks.peek().group() if toks.peek() is not None else None
                    raise loc.error(f"expected a joint name after {tok.decode()}, found "
                                    f"{'end of line' if t2 is not None else 'end of file'}", toks.end)  # fmt: skip
                name = b" ".join(parts)
            t3, o3 = toks.take()
            if t3 != b"{":
                what = "End Site" if end_site else f"{tok.decode()} {_describe(name)}"
                raise toks.fail(f"'{{' after {what}", t3, o3)
            j = len(raw_names)
            raw_names.append(name)
            h.parents.append(stack[-1][0] if stack else -1)
            h.offsets.append((0.0, 0.0, 0.0))
            h.channels.append(())
            h.end_sites.append(end_site)
            h.lines.append(off)
            stack.append([j, o3, False, False])
        elif not stack:
            if tok == b"MOTION":
                if not raw_names:
                    raise toks.fail("'ROOT' after HIERARCHY", tok, off)
                break
            raise toks.fail("'ROOT' or 'MOTION'" if raw_names else "'ROOT' after HIERARCHY", tok, off)
        elif tok == b"OFFSET":
            top = stack[-1]
            if top[2]:
                raise loc.error(f"{_joint_text(h, raw_names, top[0])} has a second OFFSET", off)
            what = f"3 numbers after OFFSET of {_joint_text(h, raw_names, top[0])}"
            h.offsets[top[0]] = (_number(toks, what), _number(toks, what), _number(toks, what))
            top[2] = True
        elif tok == b"CHANNELS":
            top = stack[-1]
            j = top[0]
            if top[3]:
                raise loc.error(f"{_joint_text(h, raw_names, j)} has a second CHANNELS", off)
            t2, o2 = toks.take()
            if t2 is None or _INT.fullmatch(t2) is None:
                raise toks.fail("the channel count (0 to 6) after CHANNELS", t2, o2)
            n = int(t2)
            if not 0 <= n <= 6:
                raise loc.error(f"expected a channel count from 0 to 6 after CHANNELS, found {n}", o2)
            if h.end_sites[j] and n:
                raise loc.error(f"an End Site takes no channels; found CHANNELS {n}", o2)
            chans: list[str] = []
            for k in range(n):
                t3, o3 = toks.take()
                name = _CHANNEL_BY_LOWER.get(t3.lower()) if t3 is not None else None
                if name is None:
                    if t3 is None or t3 in _KEYWORDS:
                        raise loc.error(f"wrong channel count: CHANNELS {n} lists {k} channel names, then "
                                        f"{_describe(t3)}", o3)  # fmt: skip
                    raise loc.error(f"bad channel name: expected one of {', '.join(CHANNEL_NAMES)}, "
                                    f"found {_describe(t3)}", o3)  # fmt: skip
                if name in chans:
                    raise loc.error(f"channel {name} listed twice in CHANNELS of {_joint_text(h, raw_names, j)}", o3)
                chans.append(name)
            nxt = toks.peek()
            if nxt is not None and toks.same_line() and _CHANNEL_BY_LOWER.get(nxt.group().lower()):
                raise loc.error(f"wrong channel count: CHANNELS {n} but more channel names follow "
                                f"({_describe(nxt.group())})", nxt.start())  # fmt: skip
            h.channels[j] = tuple(chans)
            top[3] = True
        elif tok == b"}":
            top = stack.pop()
            if not top[2]:
                raise loc.error(f"expected 'OFFSET' in {_joint_text(h, raw_names, top[0])}, found '}}'", off)
        elif tok == b"MOTION":
            raise loc.error(f"missing brace: expected '}}' closing {_joint_text(h, raw_names, stack[-1][0])} "
                            f"(opened at line {loc.where(stack[-1][1])[0]}), found 'MOTION'", off)  # fmt: skip
        else:
            raise loc.error(f"unknown keyword {_describe(tok)} in {_joint_text(h, raw_names, stack[-1][0])}; "
                            "expected OFFSET, CHANNELS, JOINT, End Site or '}'", off)  # fmt: skip
    h.names, h.encoding = _decode(raw_names)
    if tok is None:
        return h
    h.has_motion = True
    _motion_header(toks, h, loc)
    return h


def _joint_text(h: Header, raw: list[bytes], j: int) -> str:
    if h.end_sites[j]:
        p = h.parents[j]
        return f"the End Site of {_describe(raw[p])}" if p >= 0 else "an End Site"
    return f"joint {_describe(raw[j])}"


def _label_value(toks: _Tokens, words: tuple[bytes, ...], label: str) -> tuple[bytes | None, int]:
    """Read 'Frames: N' or 'Frame Time: T' (value glued to the colon allowed)."""
    for k, w in enumerate(words):
        tok, off = toks.take()
        last = k == len(words) - 1
        if last and tok is not None and tok.startswith(w) and len(tok) > len(w):
            return tok[len(w) :], off + len(w)
        if tok != w:
            raise toks.fail(f"'{label}'", tok, off)
    return toks.take()


def _motion_header(toks: _Tokens, h: Header, loc: Locator) -> None:
    tok, off = _label_value(toks, (b"Frames:",), "Frames:")
    if tok is None or _INT.fullmatch(tok) is None:
        raise toks.fail("a whole number of frames after 'Frames:'", tok, off)
    n = int(tok)
    if n < 0:
        raise loc.error(f"expected a frame count of 0 or more after 'Frames:', found {n}", off)
    if n > 1 << 40:
        raise loc.error(f"absurd frame count after 'Frames:': {n} (more than 2**40)", off)
    h.frames = n
    tok, off = _label_value(toks, (b"Frame", b"Time:"), "Frame Time:")
    if tok is None or NUMBER.fullmatch(tok) is None:
        raise toks.fail("a frame time in seconds after 'Frame Time:'", tok, off)
    ft = float(tok)
    lo, hi = FRAME_TIME_RANGE
    if not (lo <= ft <= hi):
        if ft == 0.0 and n <= 1:
            ft = 1.0 / 30.0  # single-pose files often say 0: any rate will do
        else:
            raise loc.error(f"absurd frame time after 'Frame Time:': expected seconds from {lo:g} to {hi:g}, "
                            f"found {tok.decode()}", off)  # fmt: skip
    h.frame_time = ft
    h.frame_time_text = tok.decode()
    h.motion_start = toks.end
