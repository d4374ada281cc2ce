"""The numba kernels against the numpy paths (same answers), dispatch, out=, layouts, fused validation."""

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quatrig import QuatError, _kernels
from quatrig import quat as Q
from quatrig.quat.interp import _slerp_unit

N = 3 * _kernels.NUMBA_THRESHOLD  # large enough for the numba path
TOL = 1e-15


@pytest.fixture
def no_numba(monkeypatch):
    """QUATRIG_NUMBA=0: the numpy path only (a kernel call fails the test)."""
    monkeypatch.setenv("QUATRIG_NUMBA", "0")

    def forbidden(name, *args):
        raise AssertionError(f"numba kernel {name!r} ran with QUATRIG_NUMBA=0")

    monkeypatch.setattr(_kernels, "run", forbidden)


def rand_q(rng, shape, unit=False):
    q = rng.normal(size=tuple(np.atleast_1d(shape)) + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True) if unit else q


def numpy_path(fn, monkeypatch, *args, **kw):
    with monkeypatch.context() as m:
        m.setenv("QUATRIG_NUMBA", "0")
        return fn(*args, **kw)


pytestmark = pytest.mark.skipif(not _kernels.numba_enabled(), reason="numba not installed or disabled")


# ---------------------------------------------------------------- same answers, random data
def test_mul_numba_equals_numpy(rng, monkeypatch, calls):
    a, b = rand_q(rng, N), rand_q(rng, N)
    got = Q.mul(a, b)
    assert "mul" in calls
    want = numpy_path(Q.mul, monkeypatch, a, b)
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL * 16)
    np.testing.assert_allclose(got, _kernels.mul_np(a, b, np.empty_like(a)), rtol=0, atol=TOL * 16)


def test_rotate_numba_equals_numpy_and_scipy(rng, monkeypatch, calls):
    q, v = rand_q(rng, N), rng.normal(size=(N, 3))
    got = Q.rotate(q, v)
    assert "rotate" in calls
    np.testing.assert_allclose(got, numpy_path(Q.rotate, monkeypatch, q, v), rtol=0, atol=1e-14)
    np.testing.assert_allclose(got, Rotation.from_quat(Q.to_xyzw(q)).apply(v), rtol=0, atol=1e-12)


def test_to_matrix_numba_equals_numpy_and_scipy(rng, monkeypatch, calls):
    q = rand_q(rng, N) * rng.uniform(0.1, 10, size=(N, 1))  # not unit: normalized inside
    got = Q.to_matrix(q)
    assert "to_matrix" in calls
    np.testing.assert_allclose(got, numpy_path(Q.to_matrix, monkeypatch, q), rtol=0, atol=TOL * 8)
    np.testing.assert_allclose(got, Rotation.from_quat(Q.to_xyzw(q)).as_matrix(), rtol=0, atol=1e-12)


def test_slerp_numba_equals_numpy(rng, monkeypatch, calls):
    a, b = rand_q(rng, N) * 3, rand_q(rng, N) * 0.5
    b[:100] = -a[:100] * 2 + 1e-9  # near-opposite / same rotation (tiny angle branch after the flip)
    b[100:200] = a[100:200] * 1.5  # identical directions: theta = 0
    t = rng.uniform(-0.5, 1.5, size=N)
    got = Q.slerp(a, b, t)
    assert "slerp" in calls
    np.testing.assert_allclose(got, numpy_path(Q.slerp, monkeypatch, a, b, t), rtol=0, atol=1e-14)


def test_slerp_unit_numba_equals_numpy(rng, monkeypatch, calls):
    a, b = rand_q(rng, (N // 8, 8), unit=True), rand_q(rng, (N // 8, 8), unit=True)
    t = rng.uniform(size=(N // 8, 1))  # broadcasts over the second axis (as FrameClip sampling does)
    got = _slerp_unit(a, b, t)
    assert "slerp" in calls
    assert got.shape == a.shape
    np.testing.assert_allclose(got, _kernels.slerp_np(a, b, t), rtol=0, atol=1e-14)


def test_slerp_endpoints_and_constant_speed_on_numba_path(rng):
    a, b = rand_q(rng, N, unit=True), rand_q(rng, N, unit=True)
    assert np.allclose(Q.slerp(a, b, 0.0), a, atol=1e-12)
    end = Q.slerp(a, b, 1.0)
    assert np.allclose(np.abs(np.sum(end * b, axis=-1)), 1, atol=1e-12)
    full = Q.angle(a, b)
    np.testing.assert_allclose(Q.angle(a, Q.slerp(a, b, 0.25)), 0.25 * full, atol=1e-9)


# ---------------------------------------------------------------- broadcasting and layouts
@pytest.mark.parametrize(
    "sa, sb",
    [((N,), ()), ((), (N,)), ((N // 64, 1), (1, 64)), ((2, N // 2), (N // 2,)), ((N // 4, 4), (N // 4, 1))],
)
def test_mul_broadcasting(rng, monkeypatch, calls, sa, sb):
    a, b = rand_q(rng, sa) if sa else rand_q(rng, 1)[0], rand_q(rng, sb) if sb else rand_q(rng, 1)[0]
    got = Q.mul(a, b)
    assert calls == ["mul"]
    want = numpy_path(Q.mul, monkeypatch, a, b)
    assert got.shape == want.shape == np.broadcast_shapes(a.shape, b.shape)
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL * 16)


def test_rotate_broadcasting(rng, monkeypatch, calls):
    q = rand_q(rng, 1)[0]
    v = rng.normal(size=(N, 3))
    got = Q.rotate(q, v)
    assert calls == ["rotate"]
    np.testing.assert_allclose(got, numpy_path(Q.rotate, monkeypatch, q, v), rtol=0, atol=1e-14)
    qs = rand_q(rng, (N // 16, 1))
    vs = rng.normal(size=(16, 3))
    got = Q.rotate(qs, vs)
    assert got.shape == (N // 16, 16, 3)
    np.testing.assert_allclose(got, numpy_path(Q.rotate, monkeypatch, qs, vs), rtol=0, atol=1e-14)


def test_slerp_broadcasting_scalar_and_array_t(rng, monkeypatch):
    a = rand_q(rng, 1)[0]
    b = rand_q(rng, N)
    for t in (0.3, np.float32(0.7), 1, rng.uniform(size=N), rng.uniform(size=(N, 1))[:, 0]):
        got = Q.slerp(a, b, t)
        np.testing.assert_allclose(got, numpy_path(Q.slerp, monkeypatch, a, b, t), rtol=0, atol=1e-14)
    # one pair, many fractions: the output takes t's shape
    t = np.linspace(0, 1, N)
    got = Q.slerp(a, b[0], t)
    assert got.shape == (N, 4)
    np.testing.assert_allclose(got, numpy_path(Q.slerp, monkeypatch, a, b[0], t), rtol=0, atol=1e-14)


def layouts(x):
    """The same values in other memory layouts: strided, reversed, Fortran order, transposed view."""
    big = np.empty((x.shape[0] * 2,) + x.shape[1:])
    big[::2] = x
    yield "strided", big[::2]
    rev = np.ascontiguousarray(x[::-1])
    yield "reversed", rev[::-1]
    yield "fortran", np.asfortranarray(x)
    yield "transposed", np.ascontiguousarray(x.T).T


@pytest.mark.parametrize("layout", ["strided", "reversed", "fortran", "transposed"])
def test_non_contiguous_inputs(rng, calls, layout):
    a, b = rand_q(rng, N), rand_q(rng, N)
    v, t = rng.normal(size=(N, 3)), rng.uniform(size=N)
    la, lb, lv = (dict(layouts(x))[layout] for x in (a, b, v))
    assert not la.flags.c_contiguous
    assert np.array_equal(Q.mul(la, lb), Q.mul(a, b))
    assert np.array_equal(Q.rotate(la, lv), Q.rotate(a, v))
    assert np.array_equal(Q.to_matrix(la), Q.to_matrix(a))
    assert np.array_equal(Q.slerp(la, lb, t), Q.slerp(a, b, t))
    assert sorted(set(calls)) == ["mul", "rotate", "slerp", "to_matrix"]


def test_float32_inputs_match_float64_of_same_values(rng):
    a, b = rand_q(rng, N).astype(np.float32), rand_q(rng, N).astype(np.float32)
    v = rng.normal(size=(N, 3)).astype(np.float32)
    a64, b64, v64 = a.astype(np.float64), b.astype(np.float64), v.astype(np.float64)
    for got, want in [
        (Q.mul(a, b), Q.mul(a64, b64)),
        (Q.rotate(a, v), Q.rotate(a64, v64)),
        (Q.to_matrix(a), Q.to_matrix(a64)),
        (Q.slerp(a, b, np.float32(0.25)), Q.slerp(a64, b64, 0.25)),
    ]:
        assert got.dtype == np.float64
        assert np.array_equal(got, want)


# ---------------------------------------------------------------- out=
def test_mul_and_rotate_write_into_out(rng, monkeypatch, calls):
    a, b, v = rand_q(rng, N), rand_q(rng, N), rng.normal(size=(N, 3))
    out = np.full((N, 4), np.nan)
    assert Q.mul(a, b, out=out) is out
    np.testing.assert_allclose(out, numpy_path(Q.mul, monkeypatch, a, b), rtol=0, atol=TOL * 16)
    out3 = np.full((N, 3), np.nan)
    assert Q.rotate(a, v, out=out3) is out3
    np.testing.assert_allclose(out3, numpy_path(Q.rotate, monkeypatch, a, v), rtol=0, atol=1e-14)
    assert calls == ["mul", "rotate"]


@pytest.mark.parametrize("kind", ["strided", "fortran", "float32"])
def test_out_of_another_layout_or_dtype(rng, kind):
    a, b = rand_q(rng, N), rand_q(rng, N)
    want = Q.mul(a, b)
    if kind == "strided":
        out = np.zeros((N, 8))[:, ::2]
    elif kind == "fortran":
        out = np.zeros((N, 4), order="F")
    else:
        out = np.zeros((N, 4), dtype=np.float32)
    assert Q.mul(a, b, out=out) is out
    np.testing.assert_allclose(out, want.astype(out.dtype), rtol=0, atol=1e-6 if kind == "float32" else 0)
    v = rng.normal(size=(N, 3))
    out3 = np.zeros((N, 6))[:, ::2] if kind == "strided" else np.zeros((N, 3), dtype=out.dtype, order="F")
    Q.rotate(a, v, out=out3)
    np.testing.assert_allclose(out3, Q.rotate(a, v).astype(out3.dtype), rtol=0, atol=1e-6 if kind == "float32" else 0)


def test_kernel_dispatch_out_with_broadcast_inputs(rng, calls):
    a, b = rand_q(rng, (N // 4, 4)), rand_q(rng, 4)
    out = np.empty((N // 4, 4, 4))
    assert _kernels.mul(a, b, out) is out
    assert calls == ["mul"]
    np.testing.assert_allclose(out, _kernels.mul_np(a, b, np.empty_like(out)), rtol=0, atol=TOL * 16)


# ---------------------------------------------------------------- dispatch threshold and the forced numpy path
@pytest.mark.parametrize("n, expect", [(_kernels.NUMBA_THRESHOLD - 1, False), (_kernels.NUMBA_THRESHOLD, True)])
def test_dispatch_threshold(rng, calls, n, expect):
    a, b, v = rand_q(rng, n), rand_q(rng, n), rng.normal(size=(n, 3))
    Q.mul(a, b), Q.rotate(a, v), Q.to_matrix(a), Q.slerp(a, b, 0.5)
    assert (sorted(set(calls)) == ["mul", "rotate", "slerp", "to_matrix"]) is expect
    assert bool(calls) is expect


def test_threshold_counts_broadcast_elements(rng, calls):
    # 2 x 8192 quaternions out of two small inputs: the output size decides
    a, b = rand_q(rng, (2, 1)), rand_q(rng, _kernels.NUMBA_THRESHOLD)
    assert Q.mul(a, b).shape == (2, _kernels.NUMBA_THRESHOLD, 4)
    assert calls == ["mul"]


def test_forced_numpy_path(rng, no_numba):
    a, b, v = rand_q(rng, N), rand_q(rng, N, unit=True), rng.normal(size=(N, 3))
    assert not _kernels.numba_enabled()
    m = Q.mul(a, b)
    assert np.allclose(Q.mul(m, Q.conj(b)), a)
    assert Q.rotate(a, v).shape == (N, 3)
    assert Q.to_matrix(a).shape == (N, 3, 3)
    assert Q.slerp(a, b, 0.5).shape == (N, 4)
    assert _kernels.try_mul(a, b) is None and _kernels.try_to_matrix(a) is None


# ---------------------------------------------------------------- fused validation: same errors as small input
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", [0, N - 1])
def test_non_finite_large_input_raises_like_small(rng, bad, where):
    a, b = rand_q(rng, N), rand_q(rng, N)
    a[where, 2] = bad
    t = rng.uniform(size=N)
    for fn, args in [
        (Q.mul, (a, b)),
        (Q.rotate, (a, b[:, 1:])),
        (Q.to_matrix, (a,)),
        (Q.slerp, (a, b, t)),
        (Q.slerp, (b, a, t)),
    ]:
        small = tuple(x[where : where + 1] if x.ndim else x for x in args)
        with pytest.raises(QuatError) as big_err:
            fn(*args)
        with pytest.raises(QuatError) as small_err:
            fn(*small)
        assert str(big_err.value) == str(small_err.value)
    t[where] = bad
    with pytest.raises(QuatError, match="t contains NaN"):
        Q.slerp(b, b, t)


def test_zero_quaternion_in_large_input_raises(rng):
    a, b = rand_q(rng, N), rand_q(rng, N)
    a[N // 2] = 0
    for fn, args in [(Q.rotate, (a, b[:, 1:])), (Q.to_matrix, (a,)), (Q.slerp, (a, b, 0.5)), (Q.slerp, (b, a, 0.5))]:
        with pytest.raises(QuatError, match="zero quaternion"):
            fn(*args)


def test_huge_finite_values_are_not_mistaken_for_invalid(rng, monkeypatch, calls):
    # finite input whose results overflow: no error, and the same inf/nan as the numpy path
    a = rand_q(rng, N) * 1e300
    with np.errstate(over="ignore", invalid="ignore"):
        got_mul, got_m = Q.mul(a, a), Q.to_matrix(a)
        want_mul, want_m = numpy_path(Q.mul, monkeypatch, a, a), numpy_path(Q.to_matrix, monkeypatch, a)
    assert calls == ["mul", "to_matrix"]
    assert not np.all(np.isfinite(got_mul))
    np.testing.assert_array_equal(got_mul, want_mul)
    np.testing.assert_array_equal(got_m, want_m)


def test_try_functions(rng):
    a, b, v = rand_q(rng, N), rand_q(rng, N), rng.normal(size=(N, 3))
    np.testing.assert_allclose(_kernels.try_mul(a, b), _kernels.mul_np(a, b, np.empty_like(a)), atol=TOL * 16)
    np.testing.assert_allclose(_kernels.try_rotate(a, v), _kernels.rotate_np(a, v, np.empty_like(v)), atol=1e-14)
    out = np.empty((N, 4))
    assert _kernels.try_mul(a, b, out) is out
    a[3, 1] = np.nan
    assert _kernels.try_mul(a, b) is None
    assert _kernels.try_rotate(a, v) is None
    assert _kernels.try_mul([1, 0, 0, 0], b) is None  # not an array: the caller validates
    assert _kernels.try_mul(a[:10], b[:10]) is None  # small
    assert _kernels.try_mul(a[:, :3], b[:, :3]) is None  # wrong shape
    assert _kernels.try_rotate(b, v, np.empty((N, 4))) is None  # out of the wrong shape
    b[5] = 0
    assert _kernels.try_rotate(b, v) is None and _kernels.try_to_matrix(b) is None
    assert _kernels.try_slerp(b, a, 0.5, normalize=True) is None


# ---------------------------------------------------------------- numba is imported lazily
def _run(code: str) -> None:
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_import_quatrig_does_not_import_numba():
    _run("import quatrig, sys; assert 'numba' not in sys.modules")


def test_small_calls_do_not_import_numba_large_ones_do():
    _run(
        "import sys, numpy as np, quatrig\n"
        "q = quatrig.quat.random(100, np.random.default_rng(0))\n"
        "quatrig.quat.mul(q, q); quatrig.quat.rotate(q, q[:, 1:]); quatrig.quat.slerp(q, q, 0.5)\n"
        "quatrig.quat.to_matrix(q); quatrig.figures.humanoid().fk(None)\n"
        "assert 'numba' not in sys.modules\n"
        f"q = quatrig.quat.random({N}, np.random.default_rng(0)); quatrig.quat.mul(q, q)\n"
        "assert 'numba' in sys.modules\n"
    )


def test_users_threading_layer_choice_is_kept():
    code = (
        "import numpy as np, numba, quatrig\n"
        f"q = quatrig.quat.random({N}, np.random.default_rng(0)); quatrig.quat.to_matrix(q)\n"
        "assert numba.threading_layer() == 'workqueue', numba.threading_layer()\n"
    )
    env = dict(os.environ, NUMBA_THREADING_LAYER="workqueue")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120, env=env)


def test_passive_openmp_waiting_unless_user_set_it():
    code = (
        "import os, numpy as np, quatrig\n"
        f"q = quatrig.quat.random({N}, np.random.default_rng(0)); quatrig.quat.to_matrix(q)\n"
        "print(os.environ.get('OMP_WAIT_POLICY'))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMP_", "NUMBA_THREADING"))}
    out = subprocess.run([sys.executable, "-c", code], check=True, timeout=120, env=env, capture_output=True, text=True)
    assert out.stdout.split()[-1] == "PASSIVE"
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    out = subprocess.run([sys.executable, "-c", code], check=True, timeout=120, env=env, capture_output=True, text=True)
    assert out.stdout.split()[-1] == "ACTIVE"


def test_default_threading_layer_is_fork_safe():
    """A forked child (multiprocessing, DataLoader workers) can run the parallel kernels after the parent did."""
    code = (
        "import multiprocessing as mp, numpy as np, numba, quatrig\n"
        "sk = quatrig.figures.humanoid()\n"
        "rot = quatrig.quat.random((20000, 31), np.random.default_rng(0))\n"
        "def work(i):\n"
        "    return float(sk.fk(rot).positions.sum())\n"
        "if __name__ == '__main__':\n"
        "    parent = work(0)\n"
        "    with mp.get_context('fork').Pool(2) as pool:\n"
        "        kids = pool.map_async(work, range(2)).get(timeout=60)\n"
        "    assert kids == [parent, parent], (kids, parent)\n"
        "    print(numba.threading_layer())\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMP_", "NUMBA_THREADING"))}
    out = subprocess.run([sys.executable, "-c", code], timeout=120, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Terminating" not in out.stderr
