"""The numba skinning kernels give the numpy paths' answers (float64 and float32, with normals)."""

from __future__ import annotations

import numpy as np
import pytest

from quatrig import _kernels as core
from quatrig import quat
from quatrig.mesh import SkinnedMesh
from quatrig.mesh import _kernels as k
from quatrig.skeleton import Skeleton

pytestmark = pytest.mark.skipif(not core.numba_enabled(), reason="numba not available")


def _case(rng, v, f, kk, nj=12):
    sk = Skeleton([f"j{i}" for i in range(nj)], [-1, *range(nj - 1)], rng.normal(size=(nj, 3)))
    joints = rng.integers(0, nj, size=(v, kk))
    weights = rng.random((v, kk))
    m = SkinnedMesh.from_bind_pose(rng.normal(size=(v, 3)), rng.normal(size=(v, 3)), [[0, 1, 2]], joints, weights,
                                   sk.fk(quat.normalize(rng.normal(size=(nj, 4)))))  # fmt: skip
    wp = sk.fk(quat.normalize(rng.normal(size=(f, nj, 4))))
    return m, wp


@pytest.mark.parametrize(("v", "f", "kk"), [(20_000, 1, 4), (3000, 9, 8), (500, 40, 1)])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_numba_equals_numpy(rng, v, f, kk, dtype):
    m, wp = _case(rng, v, f, kk)
    x = m.skin_matrices(wp)[..., :3, :]
    q = m.skin_dualquats(wp)
    tol = 1e-12 if dtype == np.float64 else 2e-5
    for name in ("lbs", "dqs"):
        outs = [(np.empty((f, v, 3), dtype), np.empty((f, v, 3), dtype)) for _ in range(2)]
        if name == "lbs":
            k.lbs_np(x, m.positions, m.normals, m.joints, m.weights, *outs[0])
            k.lbs_nb(x, m.positions, m.normals, m.joints, m.weights, *outs[1])
        else:
            k.dqs_np(q, m.positions, m.normals, m.joints, m.weights, m.pivots, *outs[0])
            k.dqs_nb(q, m.positions, m.normals, m.joints, m.weights, m.pivots, *outs[1])
        scale = np.abs(outs[0][0]).max()
        assert np.abs(outs[0][0] - outs[1][0]).max() <= tol * scale, name
        assert np.abs(outs[0][1] - outs[1][1]).max() <= tol * 10, name
        # positions only (no normals) give the same positions
        p = np.empty((f, v, 3), dtype)
        if name == "lbs":
            k.lbs_nb(x, m.positions, None, m.joints, m.weights, p, None)
        else:
            k.dqs_nb(q, m.positions, None, m.joints, m.weights, m.pivots, p, None)
        assert np.array_equal(p, outs[1][0])


def test_deform_uses_the_kernels_for_large_inputs(rng, monkeypatch):
    m, wp = _case(rng, 10_000, 2, 4)
    seen = []
    for name in ("lbs_nb", "dqs_nb", "lbs_np", "dqs_np"):
        real = getattr(k, name)
        monkeypatch.setattr(k, name, lambda *a, _real=real, _n=name: (seen.append(_n), _real(*a))[1])
    m.deform(wp)
    m.deform(wp, "dqs")
    m.deform(wp, "dqs", dtype=np.float32)
    assert seen == ["lbs_nb", "dqs_nb", "dqs_nb"]
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    m.deform(wp)
    assert seen[-1] == "lbs_np"


def test_a_fresh_process_skins_a_short_clip_without_bringing_in_numba():
    """numba's skinning kernels take ~1 s to load and ~15 s to compile the first time: a process that has not
    imported numba deforms on numpy until its skinning work pays for that (FIRST_USE["skin"], counted over
    calls), then on the kernels."""
    import os
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from quatrig import _kernels\n"
        "from quatrig.figures import humanoid\n"
        "from quatrig.mesh import body_mesh\n"
        "sk = humanoid(); body = body_mesh(sk)\n"
        "poses = sk.fk(np.tile(sk.rest_rotations, (40, 1, 1)))\n"
        "a = body.deform(poses, 'dqs', normals=True)\n"  # 40 x 3,796 = 151,840 vertex-frames
        "first = 'numba' in sys.modules\n"
        "n = -(-_kernels.FIRST_USE['skin'] // (40 * body.n_vertices))\n"
        "for _ in range(n):\n"
        "    b = body.deform(poses, 'dqs', normals=True)\n"
        "print(first, 'numba' in sys.modules, float(abs(a[0] - b[0]).max()))\n"
    )
    env = dict(os.environ)
    env.pop("QUATRIG_NUMBA", None)
    res = subprocess.run([sys.executable, "-c", code], check=True, timeout=300, env=env, capture_output=True,
                         text=True)  # fmt: skip
    first, later, diff = res.stdout.split()
    assert (first, later) == ("False", "True")
    assert float(diff) < 1e-12  # numpy and the kernels agree


@pytest.mark.parametrize("kk", [1, 3, 4, 8])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_both_task_shapes_equal_numpy(rng, kk, dtype):
    """Each kernel's two task shapes, called directly whatever the thread count: a frame per task (block ≥ V)
    and (frame, block of vertices) with a partial last block, over several frames; zero weight slots, a
    normal that sums to zero, and (LBS) a vertex with no weight at all. A SkinnedMesh never has one: it puts
    an all-zero row on its first influence, and DQS (a blend normalized by its length) needs a weight."""
    from quatrig.mesh import _skin_nb as nbk

    v, f = 700, 5
    m, wp = _case(rng, v, f, kk)
    x = np.ascontiguousarray(m.skin_matrices(wp)[..., :3, :], dtype)
    q = np.ascontiguousarray(m.skin_dualquats(wp), dtype)
    pos = np.ascontiguousarray(m.positions, dtype)
    nrm = np.array(m.normals, dtype)
    nrm[3] = 0.0  # a zero normal: its blend is zero, and stays zero
    jnt = np.ascontiguousarray(m.joints, np.int64)
    piv = np.ascontiguousarray(m.pivots, np.int64)
    some = np.array(m.weights, dtype)
    some[(rng.random(some.shape) < 0.3) & (np.arange(kk) != piv[:, None])] = 0.0  # the pivot's weight kept
    none = some.copy()
    none[5] = 0.0  # no influence at all: LBS puts the vertex at the origin
    want = (np.empty((f, v, 3), dtype), np.empty((f, v, 3), dtype))
    tol = 1e-12 if dtype == np.float64 else 2e-5
    for name, wgt in (("lbs", none), ("dqs", some)):
        if name == "lbs":
            k.lbs_np(x, pos, nrm, jnt, wgt, *want)
        else:
            k.dqs_np(q, pos, nrm, jnt, wgt, piv, *want)
        for block in (v, 256):
            got = (np.full((f, v, 3), np.nan, dtype), np.full((f, v, 3), np.nan, dtype))
            if name == "lbs":
                nbk.lbs_all(x, pos, nrm, jnt, wgt, *got, True, block, dtype(1))
            else:
                nbk.dqs_all(q, pos, nrm, jnt, wgt, piv, *got, True, block, dtype(1))
            scale = np.abs(want[0]).max()
            assert np.abs(got[0] - want[0]).max() <= tol * scale, (name, block)
            assert np.abs(got[1] - want[1]).max() <= tol * 10, (name, block)
            assert not np.any(got[1][:, 3]), (name, block)  # the zero normal
            if name == "lbs":
                assert not np.any(got[0][:, 5]), block  # the vertex with no weight
