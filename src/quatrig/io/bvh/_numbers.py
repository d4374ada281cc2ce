"""The BVH motion block: a stream of decimal numbers, parsed from raw bytes.

Three paths give the same answers.  A number is
``[+-]? (digits [. digits?] | . digits) ([eE] [+-]? digits)?``; tokens are
separated by ASCII whitespace (space, tab, CR, LF, VT, FF), so line breaks
carry no meaning and a frame may wrap over lines.

- numba kernel (large blocks, once numba is imported; see
  :data:`FIRST_NUMBA_MIN_BYTES`): one pass over the bytes, on a few threads.
  Every digit goes into an integer mantissa m (exact up to 18 significant
  digits) and a decimal exponent e.  Clinger's fast path — m ≤ 2**53 and
  |e| ≤ 22 give ``m * 10**e`` (or ``m / 10**-e``) with one rounding, the
  correctly rounded double — covers the usual ``%.6f`` values; longer
  mantissas (17-digit ``repr`` output) and big exponents take the
  Eisel–Lemire step (m times a 128-bit truncated power of ten; when the
  product cannot decide the rounding, or the value is subnormal or overflows,
  it gives up).  Tokens it gives up on (and those with more than 18
  significant digits) are left as NaN and parsed by Python's ``float()``.
- numpy (a process that has not imported numba, small blocks,
  ``QUATRIG_NUMBA=0``): a block of numeric bytes only is split and converted
  by numpy, which parses each token as Python's ``float()`` does.
- Python (anything irregular — a bad token, more values than wanted): token by
  token against :data:`NUMBER`, which also finds where the error is.

So each parsed value equals ``float(token)`` exactly, on every path.
"""

from __future__ import annotations

import math
import os
import re
from typing import NamedTuple

import numpy as np

from ..._kernels import numba_worth

__all__ = ["NumberScan", "scan_numbers", "NUMBER", "max_tokens"]

#: Grammar of one number (bytes), the same on both paths.
NUMBER = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")

#: Blocks at least this long (bytes) use the numba kernel.
NUMBA_MIN_BYTES = int(os.environ.get("QUATRIG_BVH_NUMBA_MIN_BYTES", 1 << 16))

#: In a process that has not imported numba yet, blocks shorter than this use numpy (no numba import,
#: no compilation: numpy parses ~40 MB/s, importing numba and loading the kernels costs ~0.4 s warm,
#: compiling them ~3 s cold) until the process has parsed this many bytes on numpy.
FIRST_NUMBA_MIN_BYTES = int(os.environ.get("QUATRIG_BVH_FIRST_NUMBA_MIN_BYTES", 24 << 20))

#: Blocks at least this long are scanned in chunks on several threads.
PARALLEL_MIN_BYTES = int(os.environ.get("QUATRIG_BVH_PARALLEL_MIN_BYTES", 1 << 20))
MAX_THREADS = 4
#: Smallest chunk of the threaded scan.
CHUNK_MIN_BYTES = 1 << 18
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


def _powers_of_ten() -> tuple[np.ndarray, np.ndarray]:
    """128-bit mantissas, rounded down, of 10**e for e in [POW10_MIN, POW10_MAX]: (high words, low words).

    For e >= 0 the top 128 bits of 10**e; for e < 0 floor(2**(b + 127) / 10**-e) with b the bit
    length of 10**-e.  Both have their top bit set (exact integer arithmetic, made once).
    """
    hi = np.empty(POW10_MAX - POW10_MIN + 1, dtype=np.uint64)
    lo = np.empty_like(hi)
    mask = (1 << 64) - 1
    for k, e in enumerate(range(POW10_MIN, POW10_MAX + 1)):
        if e >= 0:
            v = 10**e
            b = v.bit_length()
            v = v >> (b - 128) if b > 128 else v << (128 - b)
        else:
            d = 10**-e
            v = (1 << (d.bit_length() + 127)) // d
        hi[k] = v >> 64
        lo[k] = v & mask
    return hi, lo


#: Range of decimal exponents the Eisel-Lemire step covers (beyond it a value is 0 or infinite anyway).
POW10_MIN, POW10_MAX = -348, 347


_nb_mul128 = _nb_eisel_lemire = None  # numba helpers of scan_nb, made by _kernels()


def _kernels():
    global _nb_mul128, _nb_eisel_lemire
    if "k" in _state:
        return _state["k"]
    import numba

    u64 = np.uint64
    M32 = u64(0xFFFFFFFF)
    S32, S1, S9 = u64(32), u64(1), u64(9)
    MASK9 = u64(0x1FF)
    ALL1 = u64(0xFFFFFFFFFFFFFFFF)
    TWO53 = 9007199254740992

    @numba.njit(nogil=True)
    def mul128(a, b):  # pragma: no cover - compiled
        # 64 x 64 -> 128-bit product (high, low) of uint64 words
        alo, ahi = a & M32, a >> S32
        blo, bhi = b & M32, b >> S32
        p0, p1, p2, p3 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
        mid = (p0 >> S32) + (p1 & M32) + (p2 & M32)
        return p3 + (p1 >> S32) + (p2 >> S32) + (mid >> S32), (mid << S32) | (p0 & M32)

    @numba.njit(nogil=True)
    def eisel_lemire(m, e10, pow_hi, pow_lo):  # pragma: no cover - compiled
        # m * 10**e10 (0 < m < 10**19 exact, |e10| in the table) correctly rounded, or NaN when the
        # 128-bit product cannot decide the rounding or the result is subnormal/infinite (then the
        # caller asks Python's float()).  Eisel & Lemire, "Number parsing at a gigabyte per second" (2021).
        if e10 < POW10_MIN or e10 > POW10_MAX:
            return np.nan
        man = u64(m)
        lz = 0
        if man < u64(1 << 32):
            man <<= S32
            lz += 32
        if man < u64(1 << 48):
            man <<= u64(16)
            lz += 16
        if man < u64(1 << 56):
            man <<= u64(8)
            lz += 8
        if man < u64(1 << 60):
            man <<= u64(4)
            lz += 4
        if man < u64(1 << 62):
            man <<= u64(2)
            lz += 2
        if man < u64(1 << 63):
            man <<= S1
            lz += 1
        exp2 = ((217706 * e10) >> 16) + 64 + 1023 - lz
        k = e10 - POW10_MIN
        x_hi, x_lo = _nb_mul128(man, pow_hi[k])
        if (x_hi & MASK9) == MASK9 and x_lo + man < man:  # the truncated power may matter: 64 more bits
            y_hi, y_lo = _nb_mul128(man, pow_lo[k])
            merged_lo = x_lo + y_hi
            merged_hi = x_hi + S1 if merged_lo < x_lo else x_hi
            if (merged_hi & MASK9) == MASK9 and merged_lo == ALL1 and y_lo + man < man:
                return np.nan
            x_hi, x_lo = merged_hi, merged_lo
        msb = x_hi >> u64(63)
        mant = x_hi >> (msb + S9)
        exp2 -= 1 - np.int64(msb)
        if x_lo == u64(0) and (x_hi & MASK9) == u64(0) and (mant & u64(3)) == S1:
            return np.nan  # exactly half-way: undecided here
        mant = (mant + (mant & S1)) >> S1
        if mant >> u64(53) > u64(0):
            mant >>= S1
            exp2 += 1
        if exp2 <= 0 or exp2 >= 0x7FF:
            return np.nan  # subnormal or overflow: Python decides
        return math.ldexp(float(mant), exp2 - 1075)

    # module globals, not closure variables: a cached kernel's key includes its closure's contents, and
    # a dispatcher pickles differently in every process (the on-disk cache would never be reused)
    _nb_mul128, _nb_eisel_lemire = mul128, eisel_lemire

    @numba.njit(cache=True, nogil=True, boundscheck=False)
    def scan_nb(buf, start, stop, out, limit, pow_hi, pow_lo):  # pragma: no cover - compiled
        # exact powers of ten 1e0..1e22 (each is a double without rounding)
        p10 = np.empty(23)
        p10[0] = 1.0
        for k in range(1, 23):
            p10[k] = p10[k - 1] * 10.0
        n = 0
        i = start
        bad = -1
        extra = -1
        while True:
            # skip whitespace: space 32, \t 9, \n 10, \v 11, \f 12, \r 13
            while i < stop:
                c = buf[i]
                if c == 32 or (c <= 13 and c >= 9):
                    i += 1
                else:
                    break
            if i >= stop:
                break
            if n >= limit:
                extra = i
                break
            tok = i
            c = buf[i]
            neg = c == 45  # '-'
            i += 1 if (neg or c == 43) else 0  # '+': a select, not a branch (signs of angles are random)
            # digits before and after '.', all into m (leading zeros add nothing; m overflows only
            # past 18 significant digits, checked below)
            m = 0
            d0 = i
            while i < stop:
                d = np.int64(buf[i]) - 48
                if d < 0 or d > 9:
                    break
                m = m * 10 + d
                i += 1
            n_int = i - d0
            n_frac = 0
            if i < stop and buf[i] == 46:  # '.'
                i += 1
                f0 = i
                while i < stop:
                    d = np.int64(buf[i]) - 48
                    if d < 0 or d > 9:
                        break
                    m = m * 10 + d
                    i += 1
                n_frac = i - f0
            if n_int + n_frac == 0:
                bad = tok
                break
            e10 = -n_frac
            if i < stop and (buf[i] | 32) == 101:  # 'e' / 'E'
                i += 1
                eneg = False
                if i < stop and (buf[i] == 45 or buf[i] == 43):
                    eneg = buf[i] == 45
                    i += 1
                e0 = i
                ev = 0
                while i < stop:
                    d = np.int64(buf[i]) - 48
                    if d < 0 or d > 9:
                        break
                    if ev < 100000:
                        ev = ev * 10 + d
                    i += 1
                if i == e0:
                    bad = tok
                    break
                e10 += -ev if eneg else ev
            if i < stop:
                c = buf[i]
                if not (c == 32 or (c <= 13 and c >= 9)):
                    bad = tok
                    break
            many = False
            if n_int + n_frac > 18:  # count significant digits: past 18, m is not exact
                sig = 0
                lead = True
                for k in range(d0, d0 + n_int + n_frac + (1 if n_frac else 0)):
                    ch = buf[k]
                    if ch == 46:
                        continue
                    if lead and ch == 48:
                        continue
                    lead = False
                    sig += 1
                many = sig > 18
            if many:
                v = np.nan  # left for Python's float()
            elif m == 0:
                v = 0.0
            elif m <= TWO53 and -22 <= e10 <= 22:
                # Clinger: m and 10**|e10| are exact doubles, so one rounding gives the right answer
                v = float(m) * p10[e10] if e10 >= 0 else float(m) / p10[-e10]
            else:
                v = _nb_eisel_lemire(m, e10, pow_hi, pow_lo)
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
    _state["pow10"] = _powers_of_ten()
    return _state["k"]


def token_spans(data: bytes, start: int, stop: int, wanted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Byte spans (start, stop) of the tokens number ``wanted`` (sorted ordinals) in ``data[start:stop]``."""
    wanted = np.ascontiguousarray(wanted, dtype=np.int64)
    s = np.zeros(len(wanted), dtype=np.int64)
    e = np.zeros(len(wanted), dtype=np.int64)
    if _use_numba(stop - start):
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
    """Threads of the chunked scan: the cores this process may use (at most MAX_THREADS), or
    ``QUATRIG_BVH_THREADS`` when set (1: scan on the calling thread only, as a process pool's workers want)."""
    if "threads" not in _state:
        try:
            n = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):  # pragma: no cover - not Linux
            n = os.cpu_count() or 1
        env = os.environ.get("QUATRIG_BVH_THREADS", "").strip()
        if env.isdigit() and int(env) >= 1:
            n = int(env)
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
    scan = _scan_kernel()
    # a few chunks per thread (the pool hands them out): a thread the OS pauses delays one chunk
    k = min(4 * _threads(), max(_threads(), (stop - start) // CHUNK_MIN_BYTES))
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


def _scan_kernel():
    """The numba scanner with its power-of-ten tables bound: ``scan(buf, start, stop, out, limit)``."""
    scan_nb = _kernels()[0]
    hi, lo = _state["pow10"]
    return lambda buf, a, b, out, limit: scan_nb(buf, a, b, out, limit, hi, lo)


#: Bytes a number stream may hold for the numpy path: digits, '.', '+', '-', 'e', 'E' and whitespace.
_NUMERIC_BYTES = np.zeros(256, dtype=bool)
_NUMERIC_BYTES[np.frombuffer(b"0123456789.+-eE \t\n\r\x0b\x0c", dtype=np.uint8)] = True


def _scan_numpy(data: bytes, start: int, stop: int, limit: int) -> NumberScan:
    """numpy's own parsing of the split tokens (correctly rounded, as Python's ``float()``).

    Only for a block of numeric bytes (no underscores, no 'nan'/'inf' spellings: on those bytes
    Python's float grammar is :data:`NUMBER`) whose tokens all parse and fit ``limit``; anything
    else (a bad token, more values than wanted) goes to :func:`_scan_python`, which finds where.
    """
    block = data[start:stop]
    if _NUMERIC_BYTES[np.frombuffer(block, dtype=np.uint8)].all():
        tokens = block.split()  # the same whitespace as NUMBER's separators
        if len(tokens) <= limit:
            try:
                return NumberScan(np.array(tokens, dtype=np.float64).reshape(-1), -1, -1)
            except ValueError:
                pass
    return _scan_python(data, start, stop, limit)


def _use_numba(n_bytes: int) -> bool:
    """The numba scanner for blocks from NUMBA_MIN_BYTES on, once numba is imported, or once this process
    has parsed FIRST_NUMBA_MIN_BYTES with numpy (this block included: a script reading many files pays
    numba's start-up once it has paid as much on numpy)."""
    return numba_worth(n_bytes, NUMBA_MIN_BYTES, FIRST_NUMBA_MIN_BYTES, "bvh-scan")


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
    if not _use_numba(stop - start):
        return _scan_numpy(data, start, stop, limit)
    buf = np.frombuffer(data, dtype=np.uint8)
    if stop - start >= PARALLEL_MIN_BYTES and _threads() > 1:
        out, n, bad, extra = _scan_chunked(buf, start, stop, limit)
    else:
        out = np.empty(min(limit, max_tokens(stop - start)), dtype=np.float64)
        n, bad, extra = _scan_kernel()(buf, start, stop, out, limit)
    values = out[:n]
    slow = np.flatnonzero(np.isnan(values))
    if len(slow):
        s, e = token_spans(data, start, stop, slow)
        values[slow] = [float(data[a:b]) for a, b in zip(s.tolist(), e.tolist(), strict=True)]
    return NumberScan(values, int(bad), int(extra))
