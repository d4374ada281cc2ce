"""The scanner is exact on every path: each value is the correctly rounded double, as Python's float().

Random digit strings of any length (17-digit ``repr`` output, 25-digit mantissas), exponent
notation, huge and tiny exponents, subnormals and the values next to the normal/subnormal
boundary, on the numba kernel (Clinger fast path, Eisel-Lemire step, Python fallback), on the numpy
path and on the Python one.  Also: when each path is taken (a fresh process on a few MB stays on
numpy and never imports numba), and that the compiled kernels are reused from numba's disk cache.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quatrig.io.bvh import _channels, _numbers

SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture(autouse=True)
def _numba_imported():
    """Every path here is chosen explicitly; numba is imported so that the kernel may run at all."""
    if os.environ.get("QUATRIG_NUMBA", "1") != "0":
        import numba  # noqa: F401


def scan(data: bytes, limit: int, path: str) -> _numbers.NumberScan:
    """Scan on one path: 'numba' (serial kernel), 'chunked' (kernel on threads), 'numpy', 'python'."""
    if path == "python":
        return _numbers._scan_python(data, 0, len(data), limit)
    if path == "numpy":
        return _numbers._scan_numpy(data, 0, len(data), limit)
    saved = _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES, _numbers.FIRST_NUMBA_MIN_BYTES
    _numbers.NUMBA_MIN_BYTES, _numbers.FIRST_NUMBA_MIN_BYTES = 0, 0
    _numbers.PARALLEL_MIN_BYTES = 0 if path == "chunked" else 1 << 60
    try:
        return _numbers.scan_numbers(data, 0, len(data), limit)
    finally:
        _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES, _numbers.FIRST_NUMBA_MIN_BYTES = saved


def raw_kernel(data: bytes, n: int) -> np.ndarray:
    """The kernel's own values, before Python's float() fills in what it gave up on (NaN)."""
    out = np.empty(n)
    cnt, bad, extra = _numbers._scan_kernel()(np.frombuffer(data, dtype=np.uint8), 0, len(data), out, n)
    assert (cnt, bad, extra) == (n, -1, -1)
    return out


def bits(x) -> list[int]:
    return np.asarray(x, dtype=np.float64).view(np.int64).tolist()


PATHS = ["numba", "chunked", "numpy", "python"]


@st.composite
def digit_strings(draw) -> str:
    """[sign] digits [. digits] [e|E [sign] digits]: up to 25 digits each side, exponents to ±400."""
    sign = draw(st.sampled_from(["", "-", "+"]))
    int_part = draw(st.text("0123456789", min_size=0, max_size=25))
    frac = draw(st.none() | st.text("0123456789", min_size=0, max_size=25))
    if not int_part and not frac:
        int_part = draw(st.text("0123456789", min_size=1, max_size=3))
    body = int_part + ("" if frac is None else "." + frac)
    if draw(st.booleans()):
        body += draw(st.sampled_from("eE")) + draw(st.sampled_from(["", "-", "+"]))
        body += str(draw(st.integers(0, 400))).zfill(draw(st.integers(1, 4)))
    return sign + body


doubles = st.floats(allow_nan=False, allow_infinity=False, width=64)
near_boundary = st.floats(min_value=2.2250738585072014e-308 * 0.5, max_value=2.2250738585072014e-308 * 2)
subnormals = st.floats(min_value=0.0, max_value=2.2250738585072014e-308, allow_subnormal=True)


@st.composite
def printed(draw) -> str:
    """A double printed as repr (17 digits), %.{d}e (exponent notation) or %.{d}g."""
    x = draw(doubles | near_boundary | subnormals | st.floats(-360, 360))
    style = draw(st.sampled_from(["repr", "e", "g", "E"]))
    d = draw(st.integers(0, 20))
    if style == "repr":
        return repr(x)
    return f"{x:.{d}{style}}"


@pytest.mark.parametrize("path", PATHS)
@settings(max_examples=120, deadline=None)
@given(st.lists(digit_strings() | printed(), min_size=1, max_size=80))
def test_every_path_is_correctly_rounded(path, toks):
    data = " ".join(toks).encode()
    res = scan(data, len(toks), path)
    assert res.bad == -1 and res.extra == -1
    assert bits(res.values) == bits([float(t) for t in toks])


HARD = [
    "9007199254740993",  # 2**53 + 1: a tie, rounds to even
    "9007199254740992.5",
    "9007199254740994.9999999",
    "1e23",  # the classic one that a naive m * 10**e gets wrong
    "8.98846567431158e307",
    "1.7976931348623157e308",
    "1.7976931348623159e308",  # overflows to inf
    "2.2250738585072011e-308",  # just below the smallest normal
    "2.2250738585072014e-308",
    "2.2250738585072012e-308",
    "4.9406564584124654e-324",  # the smallest subnormal
    "2.4703282292062327e-324",  # just below half of it: 0
    "2.4703282292062328e-324",  # just above: the smallest subnormal
    "0.000000000000000000000000000000000000001",
    "123456789012345678901234567890",
    "1" + "0" * 400,
    "0." + "0" * 400 + "1",
    "3.14159265358979323846264338327950288",
    "-0",
    "-0.0e-999",
    "1e-400",
    "1e400",
    "7.3177701707893310e+15",
    "1.448997445238699",  # a known Eisel-Lemire hard case
    "4.4501477170144023e-308",
    "179769313486231580793728971405303415079934132710037826936173778980444968292764750946649017977587207096330286416692887910946555547851940402630657488671505820681908902000708383676273854845817711531764475730270069855571366959622842914819860834936475292719074168444365510704342711559699508093042880177904174497791.9999999999999999999999999999999999999999999999999999999999999999999999",
]


@pytest.mark.parametrize("path", PATHS)
def test_hard_cases(path):
    data = "\n".join(HARD).encode()
    res = scan(data, len(HARD), path)
    assert bits(res.values) == bits([float(t) for t in HARD])


def test_kernel_decides_long_mantissas_itself(rng):
    """17-digit repr values of every magnitude: the Eisel-Lemire step answers (nearly) all of them, exactly."""
    x = rng.standard_normal(20_000) * 10.0 ** rng.integers(-300, 300, 20_000)
    toks = [repr(float(v)) for v in x]
    data = " ".join(toks).encode()
    raw = raw_kernel(data, len(toks))
    decided = ~np.isnan(raw)
    assert decided.mean() > 0.99  # Python's float() only for the undecidable few
    expected = np.array([float(t) for t in toks])
    assert bits(raw[decided]) == bits(expected[decided])


def test_kernel_gives_up_past_18_digits_and_on_subnormals():
    toks = ["1234567890123456789", "4.9406564584124654e-324", "1e400", "12345678901234567", "0.5"]
    raw = raw_kernel(" ".join(toks).encode(), len(toks))
    assert np.isnan(raw[:3]).all()  # 19 significant digits; subnormal; overflow
    assert raw[3] == 12345678901234567.0 and raw[4] == 0.5


def test_powers_of_ten_table_is_exact():
    hi, lo = _numbers._powers_of_ten()
    for e in (-348, -300, -23, -1, 0, 1, 22, 23, 100, 347):
        v = (int(hi[e - _numbers.POW10_MIN]) << 64) | int(lo[e - _numbers.POW10_MIN])
        assert v.bit_length() == 128
        if e >= 0:
            p, b = 10**e, (10**e).bit_length()
            assert v == (p >> (b - 128) if b > 128 else p << (128 - b))
        else:
            d = 10**-e
            assert v * d <= 1 << (d.bit_length() + 127) < (v + 1) * d  # rounded down


BAD = [b"x", b"nan", b"inf", b"1e", b"1e+", b".", b"-", b"+", b"1.2.3", b"--1", b"1x", b"0x10", b"1_000", b"\xff",
       b"e5", b".e5", b"1,5", b"1-2", b"1e5e5", b"+-3", b"1e5.5", b"Infinity", b"1.5E"]  # fmt: skip


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("tok", BAD)
def test_bad_tokens_are_rejected_where_they_are(path, tok):
    data = b"1 2.5\t" + tok + b" 4"
    res = scan(data, 10, path)
    assert res.bad == 6, (path, tok)
    assert res.values.tolist() == [1.0, 2.5]


@pytest.mark.parametrize("path", PATHS)
def test_more_values_than_wanted(path):
    res = scan(b" 1 2 3\n 4", 3, path)
    assert res.values.tolist() == [1.0, 2.0, 3.0] and res.extra == 8 and res.bad == -1


def test_numpy_path_never_imports_numba_and_stays_exact(tmp_path):
    """A fresh process reading a ~2 MB file (below FIRST_NUMBA_MIN_BYTES) parses it with numpy."""
    rng = np.random.default_rng(3)
    vals = rng.uniform(-180, 180, (2000, 96))
    vals[::7, 5] = rng.standard_normal(len(vals[::7])) * 1e-310  # subnormals too
    joint = "{} j{}\n{{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
    chain = "".join(joint.format("ROOT" if k == 0 else "JOINT", k) for k in range(32))
    text = "HIERARCHY\n" + chain + "End Site\n{ OFFSET 0 1 0 }\n" + "}\n" * 32
    text += "MOTION\nFrames: 2000\nFrame Time: 0.01\n"
    text += "\n".join(" ".join(repr(float(v)) for v in row) for row in vals) + "\n"
    path = tmp_path / "big.bvh"
    path.write_text(text)
    assert 1 << 20 < path.stat().st_size < _numbers.FIRST_NUMBA_MIN_BYTES
    code = (
        "import sys, numpy as np\n"
        "from quatrig.io import bvh\n"
        f"clip = bvh.read({str(path)!r})\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
        "v = np.array(clip.metadata['bvh']['first_values'])\n"
        "np.save(sys.argv[1], v)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(SRC))
    env.pop("QUATRIG_NUMBA", None)
    out = tmp_path / "first.npy"
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, timeout=120, env=env)
    assert bits(np.load(out)) == bits(vals[0])


def test_numba_path_once_numba_is_imported(monkeypatch, tmp_path):
    calls = []
    real = _numbers._scan_kernel

    def spy():
        calls.append(1)
        return real()

    monkeypatch.setattr(_numbers, "_scan_kernel", spy)
    data = b" ".join(b"%.6f" % v for v in np.linspace(-180, 180, 20_000))
    assert len(data) >= _numbers.NUMBA_MIN_BYTES
    res = _numbers.scan_numbers(data, 0, len(data), 20_000)
    assert calls and bits(res.values) == bits([float(t) for t in data.split()])


_CACHE_CHECK = """
import sys, numpy as np
import numba
from quatrig.io import bvh
from quatrig.io.bvh import _channels, _numbers
from quatrig import _kernels
_numbers.NUMBA_MIN_BYTES = 0
_channels.NUMBA_MIN_JOINT_FRAMES = 0
text = "HIERARCHY ROOT r { OFFSET 0 0 0 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 1 0 } }"
text += " MOTION Frames: 3 Frame Time: 0.1 " + " ".join(["1.5e1 12345678901234567 -3"] * 3)
bvh.read(text)
q = np.tile([1.0, 0, 0, 0], (3, 1))
assert _kernels.gather_slerp(q, np.zeros(_kernels.NUMBA_THRESHOLD, dtype=np.int64),
                             np.zeros(_kernels.NUMBA_THRESHOLD)) is not None
"""


def test_kernels_are_reused_from_the_disk_cache(tmp_path):
    """A second process loads the scanner, pose and slerp kernels from the cache instead of compiling them
    again (a kernel whose closure holds another dispatcher gets a new cache key in every process)."""
    env = dict(os.environ, PYTHONPATH=str(SRC), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("QUATRIG_NUMBA", None)

    def run() -> set[str]:
        subprocess.run([sys.executable, "-c", _CACHE_CHECK], check=True, timeout=600, env=env)
        return {p.name for p in (tmp_path / "cache").rglob("*.nbc")}

    first = run()
    assert any("scan_nb" in n for n in first) and any("pose_nb" in n for n in first)
    assert any("gather_slerp" in n for n in first)
    assert run() == first  # nothing compiled (and saved) again


def test_pose_is_sign_continuous_on_both_paths(monkeypatch, rng):
    """values_to_pose makes consecutive frames of a joint point the same way (as quat.unroll), identically
    on the kernel and the numpy path, so FrameClip has nothing left to unroll."""
    from quatrig.quat import from_euler, unroll

    vals = rng.uniform(-180, 180, (3000, 6))
    lay = _channels.layout_of([("Zrotation", "Xrotation", "Yrotation"), ("Yrotation", "Xrotation", "Zrotation")])
    off = np.zeros((2, 3))
    monkeypatch.setattr(_channels, "NUMBA_MIN_JOINT_FRAMES", 0)
    monkeypatch.setattr(_channels, "FIRST_NUMBA_MIN_JOINT_FRAMES", 0)
    fast, _ = _channels.values_to_pose(vals, lay, off)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    slow, _ = _channels.values_to_pose(vals, lay, off)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=2e-15)
    for r in (fast, slow):
        assert (np.einsum("fji,fji->fj", r[1:], r[:-1]) >= 0).all()
    raw = np.stack([from_euler(vals[:, :3], "ZXY", degrees=True), from_euler(vals[:, 3:], "YXZ", degrees=True)], 1)
    ref = unroll(raw)  # the same rotations, continuous; frame 0 may have the other sign
    sign = np.sign(np.einsum("ji,ji->j", ref[0], fast[0]))
    np.testing.assert_allclose(fast, ref * sign[None, :, None], rtol=0, atol=1e-12)


def test_many_files_switch_to_numba_once_numpy_has_paid_as_much(tmp_path):
    """A process reading many medium files stays on numpy until it has parsed FIRST_NUMBA_MIN_BYTES."""
    rng = np.random.default_rng(5)
    sk_text = "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
    sk_text += " End Site\n { OFFSET 0 1 0 }\n}\nMOTION\nFrames: 6000\nFrame Time: 0.01\n"
    vals = rng.uniform(-180, 180, (6000, 3))
    path = tmp_path / "medium.bvh"
    path.write_text(sk_text + "\n".join(" ".join(f"{v:.6f}" for v in row) for row in vals) + "\n")
    size = path.stat().st_size
    code = (
        "import sys\n"
        "from quatrig.io import bvh\n"
        f"a = bvh.read({str(path)!r}); first = 'numba' in sys.modules\n"
        f"b = bvh.read({str(path)!r}); second = 'numba' in sys.modules\n"
        "assert (a.rotations == b.rotations).all() or abs(a.rotations - b.rotations).max() < 2e-15\n"
        "print(first, second)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(SRC), QUATRIG_BVH_FIRST_NUMBA_MIN_BYTES=str(int(size * 1.5)))
    env.pop("QUATRIG_NUMBA", None)
    res = subprocess.run([sys.executable, "-c", code], check=True, timeout=300, env=env, capture_output=True, text=True)
    assert res.stdout.split() == ["False", "True"]  # and the numpy and numba reads agreed
