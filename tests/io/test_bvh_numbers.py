"""The motion-block number scanner: every parsed double equals Python's float() of its token."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quatrig.io.bvh import _numbers

SEPARATORS = [b" ", b"\t", b"\n", b"\r\n", b"  \t", b" \r\n\t", b"\x0b", b"\x0c"]


def _paths():
    """(name, settings) of the three scanner paths: Python, numba serial, numba chunked on threads."""
    return [("python", 1 << 60, 1 << 60), ("numba", 0, 1 << 60), ("chunked", 0, 0)]


def scan(data: bytes, limit: int, path: str):
    saved = _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES
    _, a, b = next(p for p in _paths() if p[0] == path)
    _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES = a, b
    try:
        return _numbers.scan_numbers(data, 0, len(data), limit)
    finally:
        _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES = saved


def formatted(x: float, style: int, digits: int) -> str:
    if style == 0:
        return repr(x)
    if style == 1:
        return f"{x:.{digits}f}"
    if style == 2:
        return f"{x:.{digits}e}"
    if style == 3:
        return f"{x:.{digits}g}"
    if style == 4:  # C-style 3-digit exponent, no leading zero
        s = f"{x:.{digits}e}"
        m, e = s.split("e")
        return f"{m}e{e[0]}{int(e[1:]):03d}"
    s = f"{x:.{digits}f}"
    return s.replace("0.", ".", 1) if s.startswith(("0.", "-0.")) else s


tokens = st.builds(
    formatted,
    st.floats(allow_nan=False, allow_infinity=False, width=64) | st.floats(-1e4, 1e4),
    st.integers(0, 5),
    st.integers(0, 20),
)


@pytest.mark.parametrize("path", ["python", "numba", "chunked"])
@settings(max_examples=150, deadline=None)
@given(st.lists(tokens, min_size=1, max_size=60), st.lists(st.sampled_from(SEPARATORS), min_size=61, max_size=61))
def test_values_equal_python_float(path, toks, seps):
    data = b"".join(seps[k] + t.encode() for k, t in enumerate(toks)) + seps[-1]
    res = scan(data, len(toks), path)
    assert res.bad == -1 and res.extra == -1
    expected = np.array([float(t) for t in toks])
    assert res.values.view(np.int64).tolist() == expected.view(np.int64).tolist()  # bit for bit, -0 included


def test_many_values_bit_exact(rng):
    """200k values in every style through the chunked numba path, including >17 significant digits."""
    x = rng.normal(size=200_000) * 10.0 ** rng.integers(-12, 12, 200_000)
    toks = [formatted(float(v), k % 6, (k * 7) % 19) for k, v in enumerate(x)]
    toks[::997] = ["3.14159265358979323846264338327950288"] * len(toks[::997])
    data = " ".join(toks).encode()
    res = scan(data, len(toks), "chunked")
    expected = np.array([float(t) for t in toks])
    assert np.array_equal(res.values.view(np.int64), expected.view(np.int64))


odd = st.sampled_from([b"x", b"nan", b"inf", b"1e", b"1e+", b".", b"-", b"+", b"1.2.3", b"--1", b"1x", b"0x10",
                       b"1_000", b"\xff", b"e5", b".e5", b"1,5"])  # fmt: skip
good = st.sampled_from([b"1", b"-0", b".5", b"5.", b"+3", b"1e5", b"-9.23872e-007", b"0.016666666666666666", b"1e400",
                        b"12345678901234567890123", b"1e-400", b"0"])  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(st.lists(good | odd, max_size=14), st.lists(st.sampled_from(SEPARATORS), min_size=15, max_size=15),
       st.integers(0, 16))  # fmt: skip
def test_three_paths_agree_on_bad_and_extra(toks, seps, limit):
    data = b"".join(seps[k] + t for k, t in enumerate(toks)) + seps[-1]
    results = [scan(data, limit, p) for p in ("python", "numba", "chunked")]
    for r in results[1:]:
        assert (r.bad, r.extra) == (results[0].bad, results[0].extra)
        assert r.values.tobytes() == results[0].values.tobytes()
    r = results[0]
    if r.bad >= 0:
        assert _numbers.NUMBER.fullmatch(data[r.bad :].split()[0]) is None
    if r.extra >= 0:
        assert len(r.values) == limit


def test_allocation_bounded_by_bytes():
    res = scan(b"1 2 3", 10**15, "numba")
    assert res.values.tolist() == [1.0, 2.0, 3.0]
    assert _numbers.max_tokens(5) == 3
