"""The BVH motion block: a stream of decimal numbers, parsed from raw bytes.

Two paths give the same answers: a numba kernel (large blocks) and a plain
Python one (small blocks, or ``QUATRIG_NUMBA=0``).  A number is
``[+-]? (digits [. digits?] | . digits) ([eE] [+-]? digits)?``; tokens are
separated by ASCII whitespace (space, tab, CR, LF, VT, FF), so line breaks
carry no meaning and a frame may wrap over lines.

The numba kernel uses Clinger's fast path — an integer mantissa m ≤ 2**53 and
a decimal exponent |e| ≤ 22 give ``m * 10**e`` (or ``m / 10**-e``) with one
rounding, which is the correctly rounded double — and leaves every other
token (more than 15–16 significant digits, big exponents) as NaN for Python's
``float()``.  So each parsed value equals ``float(token)`` exactly.
"""

from __future__ import annotations

import os
import re
from typing import NamedTuple

import numpy as np

from ..._kernels import numba_enabled

__all__ = ["NumberScan", "scan_numbers", "NUMBER", "max_tokens"]

#: Grammar of one number (bytes), the same on both paths.
NUMBER = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")

#: Blocks at least this long (bytes) use the numba kernel.
NUMBA_MIN_BYTES = int(os.environ.get("QUATRIG_BVH_NUMBA_MIN_BYTES", 1 << 16))

#: Blocks at least this long are scanned in chunks on several threads.
PARALLEL_MIN_BYTES = int(os.environ.get("QUATRIG_BVH_PARALLEL_MIN_BYTES", 1 << 20))
MAX_THREADS = 4
_SPACE = re.compile(rb"[ \t\n\r\x0b\x0c]")
_NONSPACE = re.compile(rb"[^ \t\n\r\x0b\x0c]")

_state: dict = {}


class NumberScan(NamedTuple):
    """What :func:`scan_numbers` found.

    Attributes
    ----------
    values : (n,) float64 ndarray
        The first ``n`` numbers (at most ``limit``).
    bad : int
        Byte offset (into the whole buffer) of the first token that is not a
        number, or -1.  Values before it are in ``values``.
    extra : int
        Byte offset of the first token after ``limit`` numbers, or -1.
    """

    values: np.ndarray
    bad: int
    extra: int


def max_tokens(n_bytes: int) -> int:
    """Most whitespace-separated tokens ``n_bytes`` can hold (one byte each, one separator between)."""
    return (n_bytes + 1) // 2


def _kernels():
    if "k" in _state:
        return _state["k"]
    import numba

    @numba.njit(cache=True, nogil=True, boundscheck=False)
    def scan_nb(buf, start, stop, out, limit):  # pragma: no cover - compiled
        # exact powers of ten 1e0..1e22 (each is a double without rounding)
        p10 = np.empty(23)
        p10[0] = 1.0
        for k in range(1, 23):
            p10[k] = p10[k - 1] * 10.0
        n = 0
        i = start
        bad = -1
        extra = -1
        nan = np.nan
        while True:
            # skip whitespace: space 32, \t 9, \n 10, \v 11, \f 12, \r 13
            while i < stop:
                c = buf[i]
                if c == 32 or (c >= 9 and c <= 13):
                    i += 1
                else:
                    break
            if i >= stop:
                break
            if n >= limit:
                extra = i
                break
            tok = i
            neg = False
            c = buf[i]
            if c == 45:  # '-'
                neg = True
                i += 1
            elif c == 43:  # '+'
                i += 1
            m = 0
            nd = 0  # significant digits taken into m
            over = False  # more digits than m can hold exactly
            e10 = 0
            ndig = 0  # all mantissa digits seen
            while i < stop:
                c = buf[i]
                if c >= 48 and c <= 57:
                    ndig += 1
                    if m == 0 and c == 48:
                        pass  # leading zero
                    elif nd < 18:
                        m = m * 10 + (c - 48)
                        nd += 1
                    else:
                        over = True
                        e10 += 1
                    i += 1
                else:
                    break
            if i < stop and buf[i] == 46:  # '.'
                i += 1
                while i < stop:
                    c = buf[i]
                    if c >= 48 and c <= 57:
                        ndig += 1
                        if m == 0 and c == 48:
                            e10 -= 1
                        elif nd < 18:
                            m = m * 10 + (c - 48)
                            nd += 1
                            e10 -= 1
                        else:
                            over = True
                        i += 1
                    else:
                        break
            if ndig == 0:
                bad = tok
                break
            if i < stop and (buf[i] == 101 or buf[i] == 69):  # 'e' / 'E'
                i += 1
                eneg = False
                if i < stop and (buf[i] == 45 or buf[i] == 43):
                    eneg = buf[i] == 45
                    i += 1
                ed = 0
                ev = 0
                while i < stop:
                    c = buf[i]
                    if c >= 48 and c <= 57:
                        if ev < 100000:
                            ev = ev * 10 + (c - 48)
                        ed += 1
                        i += 1
                    else:
                        break
                if ed == 0:
                    bad = tok
                    break
                e10 += -ev if eneg else ev
            if i < stop:
                c = buf[i]
                if not (c == 32 or (c >= 9 and c <= 13)):
                    bad = tok
                    break
            if m == 0 and not over:
                v = 0.0
            elif over or m > 9007199254740992 or e10 > 22 or e10 < -22:
                v = nan  # left for Python's float()
            elif e10 >= 0:
                v = float(m) * p10[e10]
            else:
                v = float(m) / p10[-e10]
            out[n] = -v if neg else v
            n += 1
        return n, bad, extra

    @numba.njit(cache=True, nogil=True, boundscheck=False)
    def spans_nb(buf, start, stop, wanted, out_start, out_stop):  # pragma: no cover - compiled
        # byte spans of the tokens whose ordinal numbers are in sorted `wanted`
        n = 0
        k = 0
        i = start
        while i < stop and k < wanted.shape[0]:
            while i < stop:
                c = buf[i]
                if c == 32 or (c >= 9 and c <= 13):
                    i += 1
                else:
                    break
            if i >= stop:
                break
            s = i
            while i < stop:
                c = buf[i]
                if c == 32 or (c >= 9 and c <= 13):
                    break
                i += 1
            if n == wanted[k]:
                out_start[k] = s
                out_stop[k] = i
                k += 1
            n += 1
        return k

    _state["k"] = (scan_nb, spans_nb)
    return _state["k"]


def token_spans(data: bytes, start: int, stop: int, wanted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Byte spans (start, stop) of the tokens number ``wanted`` (sorted ordinals) in ``data[start:stop]``."""
    wanted = np.ascontiguousarray(wanted, dtype=np.int64)
    s = np.zeros(len(wanted), dtype=np.int64)
    e = np.zeros(len(wanted), dtype=np.int64)
    if numba_enabled() and stop - start >= NUMBA_MIN_BYTES:
        buf = np.frombuffer(data, dtype=np.uint8)
        _kernels()[1](buf, start, stop, wanted, s, e)
        return s, e
    want = {int(w): k for k, w in enumerate(wanted)}
    pos = re.compile(rb"\S+")
    for n, m in enumerate(pos.finditer(data, start, stop)):
        k = want.get(n)
        if k is not None:
            s[k], e[k] = m.start(), m.end()
            if k == len(wanted) - 1:
                break
    return s, e


def _threads() -> int:
    if "threads" not in _state:
        try:
            n = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):  # pragma: no cover - not Linux
            n = os.cpu_count() or 1
        _state["threads"] = max(1, min(MAX_THREADS, n))
    return _state["threads"]


def _forget_threads() -> None:
    """In a forked child: the parent's worker threads do not exist there, so start afresh."""
    _state.pop("pool", None)
    _state.pop("threads", None)


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_threads)


def _pool():
    """The worker threads of :func:`_scan_chunked` (made on first use; made again in a forked child)."""
    if "pool" not in _state:
        from concurrent.futures import ThreadPoolExecutor

        _state["pool"] = ThreadPoolExecutor(max_workers=_threads(), thread_name_prefix="quatrig-bvh")
    return _state["pool"]


def _scan_chunked(buf: np.ndarray, start: int, stop: int, limit: int):
    """The kernel on a few chunks at once (threads; the kernel releases the GIL), then joined in order.

    Chunks end at whitespace, so no token is split.  Each chunk's buffer is
    sized by its bytes (untouched pages cost nothing); the result is the same
    as one serial scan: values up to ``limit``, the first bad token, the first
    token past ``limit``.
    """
    scan = _kernels()[0]
    k = _threads()
    cuts = [start]
    for i in range(1, k):
        c = max(cuts[-1], start + (stop - start) * i // k)
        m = _SPACE.search(buf.data, c, stop) if c < stop else None
        cuts.append(m.start() if m else stop)
    cuts.append(stop)
    # chunk 0 writes straight into the result (sized for the whole block, pages touched only when written)
    out = np.empty(min(limit, max_tokens(stop - start)), dtype=np.float64)
    outs = [out] + [
        np.empty(min(limit, max_tokens(b - a)), dtype=np.float64) for a, b in zip(cuts[1:], cuts[2:], strict=False)
    ]
    futs = [
        _pool().submit(scan, buf, a, b, o, min(len(o), limit)) for a, b, o in zip(cuts, cuts[1:], outs, strict=False)
    ]
    res = [f.result() for f in futs]
    n = 0
    for i, ((cnt, bad, extra), o) in enumerate(zip(res, outs, strict=True)):
        if n + cnt > limit or (n + cnt == limit and extra >= 0):
            take = limit - n
            if i:
                out[n:limit] = o[:take]
            s, _ = token_spans_nb(buf, cuts[i], cuts[i + 1], np.array([take]))
            return out, limit, -1, int(s[0])
        if i:
            out[n : n + cnt] = o[:cnt]
        n += cnt
        if n == limit:  # the next token, whatever it is, is the extra one
            if bad >= 0:
                return out, n, -1, bad
            m = _NONSPACE.search(buf.data, cuts[i + 1], stop)
            return out, n, -1, m.start() if m else -1
        if bad >= 0:
            return out, n, bad, -1
    return out, n, -1, -1


def token_spans_nb(buf: np.ndarray, start: int, stop: int, wanted: np.ndarray):
    s = np.zeros(len(wanted), dtype=np.int64)
    e = np.zeros(len(wanted), dtype=np.int64)
    _kernels()[1](buf, start, stop, np.ascontiguousarray(wanted, dtype=np.int64), s, e)
    return s, e


def _scan_python(data: bytes, start: int, stop: int, limit: int) -> NumberScan:
    values: list[float] = []
    bad = extra = -1
    full = NUMBER.fullmatch
    for m in re.finditer(rb"\S+", data[start:stop]):
        if len(values) >= limit:
            extra = start + m.start()
            break
        tok = m.group()
        if full(tok) is None:
            bad = start + m.start()
            break
        values.append(float(tok))
    return NumberScan(np.array(values, dtype=np.float64), bad, extra)


def scan_numbers(data: bytes, start: int, stop: int, limit: int) -> NumberScan:
    """Parse up to ``limit`` numbers from ``data[start:stop]``.

    Allocates at most ``min(limit, max_tokens(stop - start))`` values, whatever
    ``limit`` claims.  Each value equals Python's ``float()`` of its token.

    Parameters
    ----------
    data : bytes
    start, stop : int
        Byte range of the number stream.
    limit : int
        How many numbers are wanted; one token more is looked for (``extra``).

    Returns
    -------
    NumberScan

    Examples
    --------
    >>> scan_numbers(b"1 -2.5e1\\t.5\\r\\n-0", 0, 16, 10).values.tolist()
    [1.0, -25.0, 0.5, -0.0]
    >>> scan_numbers(b"1 2 x", 0, 5, 10).bad, scan_numbers(b"1 2 3", 0, 5, 2).extra
    (4, 4)
    """
    limit = max(0, int(limit))
    if not numba_enabled() or stop - start < NUMBA_MIN_BYTES:
        return _scan_python(data, start, stop, limit)
    buf = np.frombuffer(data, dtype=np.uint8)
    if stop - start >= PARALLEL_MIN_BYTES and _threads() > 1:
        out, n, bad, extra = _scan_chunked(buf, start, stop, limit)
    else:
        out = np.empty(min(limit, max_tokens(stop - start)), dtype=np.float64)
        n, bad, extra = _kernels()[0](buf, start, stop, out, limit)
    values = out[:n]
    slow = np.flatnonzero(np.isnan(values))
    if len(slow):
        s, e = token_spans(data, start, stop, slow)
        values[slow] = [float(data[a:b]) for a, b in zip(s.tolist(), e.tolist(), strict=True)]
    return NumberScan(values, int(bad), int(extra))
