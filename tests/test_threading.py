"""numba's threading layer as a plain ``pip install`` gets it: TBB from the wheel, never GNU OpenMP.

Each check runs in a fresh interpreter (the layer is chosen once per process, at the first parallel
region).  CI machines may also have a system ``libtbb`` (Blender's apt package brings one), which
would hide a failure to load the wheel's: so the tests assert *which file* was loaded, and the
no-TBB fallback is tested with the wheel's library hidden from quatrig.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from quatrig import _kernels

WHEEL_TBB = _kernels._tbb_library()
needs_fork = pytest.mark.skipif(sys.platform == "win32", reason="needs fork")

# every parallel kernel of the package, run once in the parent and again in forked children
_ALL_KERNELS = """
import multiprocessing as mp, os, sys, tempfile
import numba  # imported first: every call from NUMBA_THRESHOLD on then takes the kernels
import numpy as np, quatrig
from quatrig import quat as Q, ik
from quatrig.mesh import body_mesh
rng = np.random.default_rng(0)
sk = quatrig.figures.humanoid()
rot = Q.random((20000, 31), rng)
q, p = Q.random(40000, rng), Q.random(40000, rng)
v = rng.normal(size=(40000, 3))
frames = quatrig.FrameClip(sk, rot[:3000], fps=60)
keys = quatrig.KeyframeClip.from_frames(frames.frames(slice(0, 300)), "cubic")
body = body_mesh(sk)
hand = sk.world_positions()[sk.index("LeftHand")] + rng.normal(scale=0.1, size=(20000, 3))
path = os.path.join(tempfile.mkdtemp(), "big.bvh")
quatrig.save(frames, path)

def work(i):
    wp = sk.fk(rot)
    out = [float(wp.positions.sum()), float(Q.mul(q, p).sum()), float(Q.rotate(q, v).sum()),
           float(Q.slerp(q, p, 0.3).sum()), float(Q.to_matrix(q).sum()),
           float(frames.sample(np.linspace(0, frames.duration, 40000)).rotations.sum()),
           float(keys.sample(np.linspace(0, keys.duration, 40000)).rotations.sum()),
           float(body.deform(sk.fk(rot[:200]), method="lbs").sum()),
           float(body.deform(sk.fk(rot[:200]), method="dqs").sum()),
           float(ik.two_bone(sk, rot, "LeftHand", hand).sum()),
           float(quatrig.retarget(frames, sk, verbose=False).rotations.sum())]
    from quatrig.io.bvh import _numbers
    _numbers.PARALLEL_MIN_BYTES, _numbers.NUMBA_MIN_BYTES = 1 << 16, 1 << 12
    out.append(float(quatrig.load(path).rotations.sum()))
    return out

if __name__ == "__main__":
    parent = work(0)
    with mp.get_context("fork").Pool(2) as pool:
        kids = pool.map_async(work, range(2)).get(timeout=240)
    assert kids == [parent, parent], (kids, parent)
    from quatrig import _kernels
    built = {"mul", "rotate", "fk", "slerp", "to_matrix"} - set(_kernels._state)
    assert not built, f"these kernels did not run on numba: {built}"
    maps = sorted({l.split()[-1] for l in open("/proc/self/maps") if "libtbb" in l}) if sys.platform == "linux" else []
    print(numba.threading_layer(), _kernels._state.get("tbb_path"), maps)
"""


def _run(code: str, **env_changes) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMP_", "NUMBA_THREADING"))}
    env.update(env_changes)
    out = subprocess.run([sys.executable, "-c", code], timeout=300, env=env, capture_output=True, text=True)
    assert out.returncode == 0 and "Terminating" not in out.stderr, out.stderr[-3000:]
    return out


@needs_fork
@pytest.mark.skipif(WHEEL_TBB is None, reason="the tbb wheel is not installed here (no wheel for this platform)")
def test_tbb_is_loaded_from_the_wheel_and_children_fork_after_every_kernel():
    layer, loaded, maps = _run(_ALL_KERNELS).stdout.split(maxsplit=2)
    assert layer == "tbb"
    assert loaded == WHEEL_TBB
    if sys.platform == "linux":  # the process mapped the wheel's library, not a system one
        assert os.path.realpath(WHEEL_TBB) in maps and "/usr/lib" not in maps, maps


@needs_fork
def test_without_tbb_the_layer_is_fork_safe_never_gnu_openmp():
    # hide the wheel from quatrig: what a platform without a tbb wheel gets
    code = "import quatrig._kernels as k; k._tbb_library = lambda: None\n" + _ALL_KERNELS
    layer = _run(code).stdout.split()[0]
    system_tbb = layer == "tbb"  # a system libtbb (e.g. Blender's) may still be found by numba
    assert layer == "workqueue" or system_tbb, layer


@pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64") or sys.platform == "darwin",
    reason="the tbb wheel is a dependency on x86-64 Linux/Windows only",
)
def test_the_tbb_wheel_is_installed_where_it_is_a_dependency():
    assert WHEEL_TBB is not None, "pip install tbb (a quatrig dependency on x86-64)"


def test_users_threading_layer_choice_is_kept_even_omp():
    code = (
        "import numpy as np, numba, quatrig\n"
        f"q = quatrig.quat.random({3 * _kernels.NUMBA_THRESHOLD}, np.random.default_rng(0)); quatrig.quat.mul(q, q)\n"
        "print(numba.threading_layer())\n"
    )
    assert _run(code, NUMBA_THREADING_LAYER="omp").stdout.split()[-1] == "omp"
