"""The blocked slerp kernels (slerp, gather_slerp, bezier_slerp) equal the numpy paths, sampling included."""

from __future__ import annotations

import numpy as np
import pytest

from quatrig import _kernels
from quatrig import quat as Q
from quatrig.anim import FrameClip, KeyframeClip, Track
from quatrig.anim import interpolants as I
from quatrig.figures import humanoid

N = 3 * _kernels.NUMBA_THRESHOLD + 5  # not a multiple of the block: the last block is partial


@pytest.fixture(autouse=True)
def _numba_imported():
    import numba  # noqa: F401 - so that the sampling kernels may run (see _kernels.FIRST_USE)


def unit(rng, n):
    return Q.normalize(rng.normal(size=(n, 4)))


def test_slerp_kernel_equals_numpy_on_hard_inputs(rng, calls):
    a = unit(rng, N)
    b = np.concatenate([
        unit(rng, N // 5),
        Q.normalize(a[N // 5 : 2 * (N // 5)] + rng.normal(scale=1e-9, size=(N // 5, 4))),  # nearly equal
        Q.normalize(-a[2 * (N // 5) : 3 * (N // 5)] + rng.normal(scale=1e-4, size=(N // 5, 4))),  # nearly opposite
        a[3 * (N // 5) : 4 * (N // 5)].copy(),  # equal
        -a[4 * (N // 5) :],  # the same rotation, other sign
    ])  # fmt: skip
    t = rng.uniform(-0.5, 1.5, N)
    got = Q.slerp(a, b, t)
    assert "slerp" in calls
    np.testing.assert_allclose(got, _kernels.slerp_np(a, b, t), rtol=0, atol=2e-15)
    np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, rtol=0, atol=4e-16)


def test_slerp_kernel_far_extrapolation_uses_libm(rng):
    a, b = unit(rng, N), unit(rng, N)
    t = rng.uniform(-1e7, 1e7, N)  # |tθ| past the polynomial's range
    got = Q.slerp(a, b, t)
    ref = _kernels.slerp_np(a, b, t)
    # both are sin(tθ) of a huge argument: equal to the rounding of θ times |t|
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-7)
    assert np.allclose(np.linalg.norm(got, axis=-1), 1.0)


def test_slerp_kernel_endpoints_are_exact_enough(rng):
    a, b = unit(rng, N), unit(rng, N)
    b *= np.where(np.sum(a * b, axis=-1) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(Q.slerp(a, b, np.zeros(N)), a, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Q.slerp(a, b, np.ones(N)), b, rtol=0, atol=2e-15)


def test_slerp_kernel_flags_bad_input(rng):
    a, b = unit(rng, N), unit(rng, N)
    a[N - 3, 2] = np.nan
    assert _kernels.try_slerp(a, b, 0.5, normalize=True) is None
    a[N - 3, 2] = 0.0
    a[7] = 0.0
    assert _kernels.try_slerp(a, b, 0.5, normalize=True) is None


def test_gather_slerp_equals_gathered_numpy(rng, monkeypatch):
    keys = unit(rng, 500)
    i0 = rng.integers(0, 499, N)
    u = rng.uniform(0, 1, N)
    out = np.zeros((N, 3, 4))[:, 1]  # a strided column, as FrameClip writes
    assert _kernels.gather_slerp(keys[::1], i0, u, out=out) is out
    ref = _numpy_slerp(monkeypatch, keys[i0], keys[i0 + 1], u)
    np.testing.assert_allclose(out, ref, rtol=0, atol=2e-15)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    assert _kernels.gather_slerp(keys, i0, u) is None


def _numpy_slerp(monkeypatch, a, b, t):
    with monkeypatch.context() as m:
        m.setenv("QUATRIG_NUMBA", "0")
        return I._slerp_unit(a, b, t)


@pytest.mark.parametrize("kind", ["linear", "cubic"])
def test_track_sampling_kernels_equal_numpy(rng, monkeypatch, calls, kind):
    times = np.cumsum(rng.uniform(0.01, 0.05, 300))
    keys = Q.unroll(Q.normalize(np.cumsum(rng.normal(scale=0.2, size=(300, 4)), axis=0) + [3, 0, 0, 0]))
    t = rng.uniform(times[0] - 1, times[-1] + 1, N)  # unsorted, and outside the keys
    tr = Track(times, keys, kind)
    got = tr.sample(t)
    assert ("gather_slerp" if kind == "linear" else "bezier_slerp") in calls
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    np.testing.assert_allclose(got, tr.sample(t), rtol=0, atol=4e-15)


def test_clip_sampling_kernels_equal_numpy(rng, monkeypatch, calls):
    sk = humanoid()
    nj = len(sk)
    rot = Q.unroll(Q.normalize(np.cumsum(rng.normal(scale=0.1, size=(200, nj, 4)), axis=0) + [4, 0, 0, 0]))
    dense = FrameClip(sk, rot, fps=30)
    times = np.arange(200) / 30 + rng.uniform(0, 1e-3, 200)
    keyed = KeyframeClip(sk, {j: Track(times, rot[:, j], "cubic") for j in range(nj)})
    t = rng.uniform(0, dense.end, 10_000)
    got = dense.sample(t).rotations, keyed.sample(t).rotations
    assert {"gather_slerp", "bezier_slerp"} <= set(calls)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    np.testing.assert_allclose(got[0], dense.sample(t).rotations, rtol=0, atol=4e-15)
    np.testing.assert_allclose(got[1], keyed.sample(t).rotations, rtol=0, atol=4e-15)


def test_sampling_stays_on_numpy_without_numba():
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys, numpy as np\n"
        "from quatrig.figures import humanoid\n"
        "from quatrig.anim import FrameClip\n"
        "sk = humanoid(); c = FrameClip(sk, np.tile(sk.rest_rotations, (300, 1, 1)), fps=30)\n"
        "c.sample(np.linspace(0, c.end, 10000)); assert 'numba' not in sys.modules\n"
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2] / "src"))
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120, env=env)
