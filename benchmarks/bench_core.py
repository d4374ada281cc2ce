"""Core speed: quaternion product, rotate, slerp, to_matrix at N = 1e6 and FK of the 31-joint humanoid.

Side by side with numpy-quaternion, scipy ``Rotation``, pyquaternion, a naive seed-style pure-Python
implementation (``naive_seed.py``), upc-pymotion (numpy and, when torch is installed, torch FK) and a
plain numpy per-joint loop.  Cells are millions of elements per second (quaternions, vectors or
joint-frames), the best of several repeats (in two passes a minute or more apart), with the ratio
quatrig / peer; ``~`` marks a rate measured on fewer elements (pure-Python or per-object peers) and
taken as the rate at N.

Run alone: ``python benchmarks/bench_core.py [--quick] [--no-first-call]``, or through ``benchmarks/run.py``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import naive_seed  # noqa: E402
import quatrig  # noqa: E402
from quatrig import _kernels, quat  # noqa: E402

#: How long one cell may spend on repeats (seconds); each cell runs at least once after a warm-up.
CELL_BUDGET = 0.5


def best_time(fn: Callable[[], object], repeats: int = 7, budget: float = CELL_BUDGET, warmup: bool = True) -> float:
    """Minimum wall time of ``fn()`` over up to ``repeats`` runs within ``budget`` seconds."""
    if warmup:
        t0 = time.perf_counter()
        fn()
        first = time.perf_counter() - t0
        if first > budget:
            return first
    times = []
    start = time.perf_counter()
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if time.perf_counter() - start > budget:
            break
    return min(times)


class Cell:
    """A measured rate in M elements/s (or a reason it is missing)."""

    def __init__(self, rate: float | None = None, scaled: bool = False, note: str = "") -> None:
        self.rate, self.scaled, self.note = rate, scaled, note

    def text(self, ref: float | None) -> str:
        if self.rate is None:
            return self.note or "n/a"
        r = f"{'~' if self.scaled else ''}{_fmt(self.rate)}"
        if ref is not None and self.rate > 0:
            r += f" ({ref / self.rate:.3g}×)"
        return r


def _fmt(rate: float) -> str:
    return f"{rate:.3g}" if rate < 100 else f"{rate:.0f}"


_CELLS: list[tuple] = []  # (cell, fn, n, kw) measured again in the second pass


def measure(fn: Callable[[], object], n: int, scaled: bool = False, **kw) -> Cell:
    """Rate of ``fn`` over ``n`` elements in M/s (a Cell); cells of more than one run are measured
    again in :func:`second_pass` and keep the better rate."""
    try:
        cell = Cell(n / best_time(fn, **kw) / 1e6, scaled)
    except ImportError as exc:
        return Cell(note=f"n/a ({exc.name})")
    if kw.get("repeats", 7) > 1:
        _CELLS.append((cell, fn, n, kw))
    return cell


def measure_quatrig(fn: Callable[[], object], n: int) -> Cell:
    """quatrig's own cells: min of up to 15 runs."""
    return measure(fn, n, repeats=15, budget=2.0)


def second_pass() -> None:
    """Measure every multi-run cell once more, a minute or more after the first pass, and keep the better
    rate: memory-bound timings on a shared machine vary with the neighbours' load from second to second."""
    for cell, fn, n, kw in _CELLS:
        rate = n / best_time(fn, **kw) / 1e6
        cell.rate = max(cell.rate, rate)
    _CELLS.clear()


def random_unit(rng, shape) -> np.ndarray:
    return quat.random(shape, rng)


# ----------------------------------------------------------------------------- peers: elementwise ops


def peer_ops(n: int, n_small: int, rng) -> dict[str, dict[str, Cell]]:
    """Rates for each operation and implementation (quatrig first)."""
    a, b = random_unit(rng, n), random_unit(rng, n)
    v = rng.normal(size=(n, 3))
    t = rng.uniform(size=n)
    res: dict[str, dict[str, Cell]] = {"product": {}, "rotate": {}, "slerp": {}, "to_matrix": {}}
    out4, out3 = np.empty((n, 4)), np.empty((n, 3))

    res["product"]["quatrig"] = measure_quatrig(lambda: quat.mul(a, b), n)
    res["product"]["quatrig out="] = measure_quatrig(lambda: quat.mul(a, b, out=out4), n)
    # the fused validate-and-compute path (one pass over memory) that quat.mul / quat.rotate can route to
    res["product"]["quatrig fused"] = measure_quatrig(lambda: _kernels.try_mul(a, b), n)
    res["rotate"]["quatrig"] = measure_quatrig(lambda: quat.rotate(a, v), n)
    res["rotate"]["quatrig fused"] = measure_quatrig(lambda: _kernels.try_rotate(a, v), n)
    res["rotate"]["quatrig out="] = measure_quatrig(lambda: quat.rotate(a, v, out=out3), n)
    res["slerp"]["quatrig"] = measure_quatrig(lambda: quat.slerp(a, b, t), n)
    res["to_matrix"]["quatrig"] = measure_quatrig(lambda: quat.to_matrix(a), n)

    # numpy-quaternion: quaternion dtype arrays (conversion outside the timing)
    try:
        import quaternion as nq

        qa, qb = nq.as_quat_array(a), nq.as_quat_array(b)
        res["product"]["numpy-quaternion"] = measure(lambda: qa * qb, n)
        # elementwise rotation q (0, v) q* (rotate_vectors is an outer product, not elementwise)
        res["rotate"]["numpy-quaternion"] = measure(
            lambda: nq.as_vector_part(qa * nq.from_vector_part(v) * np.conjugate(qa)), n
        )
        res["slerp"]["numpy-quaternion"] = measure(lambda: np.slerp_vectorized(qa, qb, t), n)
        res["to_matrix"]["numpy-quaternion"] = measure(lambda: nq.as_rotation_matrix(qa), n)
    except ImportError:
        for op in res:
            res[op]["numpy-quaternion"] = Cell(note="n/a (not installed)")

    # scipy Rotation (x, y, z, w); composition allocates per rotation: measured on n_small
    try:
        from scipy.spatial.transform import Rotation, Slerp

        ra, rb = Rotation.from_quat(quat.to_xyzw(a)), Rotation.from_quat(quat.to_xyzw(b))
        m = max(n_small * 5, 10_000)
        ra_s, rb_s = ra[:m], rb[:m]
        res["product"]["scipy"] = measure(lambda: ra_s * rb_s, m, scaled=m < n)
        res["rotate"]["scipy"] = measure(lambda: ra.apply(v), n)
        # N pairwise slerps as one Slerp over N+1 key rotations evaluated once inside each segment
        keys = Rotation.from_quat(quat.to_xyzw(random_unit(rng, m + 1)))
        slerp = Slerp(np.arange(m + 1.0), keys)
        tt = np.arange(m) + t[:m]
        res["slerp"]["scipy"] = measure(lambda: slerp(tt), m, scaled=m < n)
        res["to_matrix"]["scipy"] = measure(lambda: ra.as_matrix(), n)
    except ImportError:
        for op in res:
            res[op]["scipy"] = Cell(note="n/a (not installed)")

    # pyquaternion: one Python object per quaternion
    try:
        from pyquaternion import Quaternion as PQ

        pa = [PQ(*q) for q in a[:n_small]]
        pb = [PQ(*q) for q in b[:n_small]]
        vs = [tuple(x) for x in v[:n_small]]
        ts = t[:n_small].tolist()
        res["product"]["pyquaternion"] = measure(lambda: [x * y for x, y in zip(pa, pb, strict=False)], n_small, True)
        res["rotate"]["pyquaternion"] = measure(
            lambda: [x.rotate(y) for x, y in zip(pa, vs, strict=False)], n_small, True
        )
        res["slerp"]["pyquaternion"] = measure(
            lambda: [PQ.slerp(x, y, s) for x, y, s in zip(pa, pb, ts, strict=False)], n_small, True
        )
        res["to_matrix"]["pyquaternion"] = measure(lambda: [x.rotation_matrix for x in pa], n_small, True)
    except ImportError:
        for op in res:
            res[op]["pyquaternion"] = Cell(note="n/a (not installed)")

    # naive seed-style pure Python
    MQ = naive_seed.myQuaternion
    sa = [MQ(*q) for q in a[:n_small].tolist()]
    sb = [MQ(*q) for q in b[:n_small].tolist()]
    sv = v[:n_small].tolist()
    st = t[:n_small].tolist()
    res["product"]["naive seed"] = measure(
        lambda: [x.quaternionProduct(y) for x, y in zip(sa, sb, strict=False)], n_small, True
    )
    res["rotate"]["naive seed"] = measure(
        lambda: [x.rotateVector(y) for x, y in zip(sa, sv, strict=False)], n_small, True
    )
    res["slerp"]["naive seed"] = measure(
        lambda: [naive_seed.slerp(x, y, s) for x, y, s in zip(sa, sb, st, strict=False)], n_small, True
    )
    res["to_matrix"]["naive seed"] = measure(lambda: [x.toMatrix() for x in sa], n_small, True)

    # upc-pymotion (numpy backend)
    try:
        from pymotion.rotations import quat_np as pm

        tk = t[:, None]
        res["product"]["upc-pymotion"] = measure(lambda: pm.mul(a, b), n)
        res["rotate"]["upc-pymotion"] = measure(lambda: pm.mul_vec(a, v), n)
        res["slerp"]["upc-pymotion"] = measure(lambda: pm.slerp(a, b, tk), n)
        res["to_matrix"]["upc-pymotion"] = measure(lambda: pm.to_matrix(a), n)
    except ImportError:
        for op in res:
            res[op]["upc-pymotion"] = Cell(note="n/a (not installed)")
    return res


# ----------------------------------------------------------------------------- peers: forward kinematics


def numpy_loop_fk(parents, rot, offsets):
    """A plain numpy FK: one vectorized step per joint (parents first), like most Python code does it."""
    f, nj = rot.shape[:2]
    wr = np.empty_like(rot)
    wp = np.empty((f, nj, 3))
    for j, p in enumerate(parents):
        if p < 0:
            wr[:, j] = rot[:, j]
            wp[:, j] = offsets[j]
            continue
        q, r = wr[:, p], rot[:, j]
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        lw, lx, ly, lz = r[:, 0], r[:, 1], r[:, 2], r[:, 3]
        wr[:, j, 0] = w * lw - x * lx - y * ly - z * lz
        wr[:, j, 1] = w * lx + x * lw + y * lz - z * ly
        wr[:, j, 2] = w * ly - x * lz + y * lw + z * lx
        wr[:, j, 3] = w * lz + x * ly - y * lx + z * lw
        u = q[:, 1:]
        c = 2.0 * np.cross(u, offsets[j])
        wp[:, j] = wp[:, p] + offsets[j] + w[:, None] * c + np.cross(u, c)
    return wr, wp


def numpy_quaternion_fk(parents, qrot, offsets):
    """FK with numpy-quaternion arrays, one step per joint."""
    import quaternion as nq

    f, nj = qrot.shape
    wr = np.empty_like(qrot)
    wp = np.empty((f, nj, 3))
    for j, p in enumerate(parents):
        if p < 0:
            wr[:, j] = qrot[:, j]
            wp[:, j] = offsets[j]
            continue
        q = wr[:, p]
        wr[:, j] = q * qrot[:, j]
        wp[:, j] = wp[:, p] + nq.as_vector_part(q * nq.quaternion(0, *offsets[j]) * np.conjugate(q))
    return wr, wp


def scipy_fk(parents, rots, offsets):
    """FK with scipy Rotation objects (one per joint, each holding every frame)."""
    wr: list = [None] * len(parents)
    wp: list = [None] * len(parents)
    for j, p in enumerate(parents):
        if p < 0:
            wr[j] = rots[j]
            wp[j] = np.broadcast_to(offsets[j], (len(rots[j]), 3))
            continue
        wr[j] = wr[p] * rots[j]
        wp[j] = wp[p] + wr[p].apply(offsets[j])
    return wr, wp


def pyquaternion_fk(parents, frames, offsets):
    out = []
    for local in frames:
        wr = [None] * len(parents)
        wp = [None] * len(parents)
        for j, p in enumerate(parents):
            if p < 0:
                wr[j], wp[j] = local[j], offsets[j]
            else:
                wr[j] = wr[p] * local[j]
                wp[j] = wp[p] + wr[p].rotate(offsets[j])
        out.append((wr, wp))
    return out


def peer_fk(frames: int, n_small: int, rng, reuse: dict[str, Cell] | None = None) -> dict[str, Cell]:
    """FK rates; ``reuse``: the previous row, whose few-frame (scaled) peer rates are taken over, not re-measured."""
    sk = quatrig.figures.humanoid()
    nj = len(sk)
    parents = sk.parents
    offsets = np.array(sk.offsets)  # a writable copy (scipy's apply wants one)
    rot = random_unit(rng, (frames, nj))
    n = frames * nj
    res: dict[str, Cell] = {}
    res["quatrig"] = measure_quatrig(lambda: sk.fk(rot), n)
    out = quatrig.WorldPose(np.empty((frames, nj, 4)), np.empty((frames, nj, 3)))
    res["quatrig out="] = measure_quatrig(lambda: sk.fk(rot, out=out), n)

    big = frames > 100_000  # peers allocate GBs of temporaries there: one run each
    kw = {"repeats": 1, "warmup": False} if big else {}
    try:
        import quaternion as nq

        qrot = nq.as_quat_array(rot)
        res["numpy-quaternion"] = measure(lambda: numpy_quaternion_fk(parents, qrot, offsets), n, **kw)
    except ImportError:
        res["numpy-quaternion"] = Cell(note="n/a")
    fs = max(n_small // nj, 10)  # frames for the pure-Python peers
    if reuse is not None:
        for k in ("scipy", "pyquaternion", "naive seed"):
            res[k] = Cell(reuse[k].rate, True, reuse[k].note)
    else:
        try:
            from scipy.spatial.transform import Rotation

            fsc = min(frames, 10_000)
            rots = [Rotation.from_quat(quat.to_xyzw(rot[:fsc, j])) for j in range(nj)]
            res["scipy"] = measure(lambda: scipy_fk(parents, rots, offsets), fsc * nj, scaled=fsc < frames, repeats=3)
        except ImportError:
            res["scipy"] = Cell(note="n/a")
        try:
            from pyquaternion import Quaternion as PQ

            pframes = [[PQ(*q) for q in fr] for fr in rot[:fs].tolist()]
            res["pyquaternion"] = measure(lambda: pyquaternion_fk(parents, pframes, offsets), fs * nj, True, repeats=3)
        except ImportError:
            res["pyquaternion"] = Cell(note="n/a")
        bones = naive_seed.build_bones(parents, offsets)
        sframes = [[naive_seed.myQuaternion(*q) for q in fr] for fr in rot[:fs].tolist()]
        res["naive seed"] = measure(lambda: naive_seed.fk_frames(bones, sframes), fs * nj, True, repeats=3)
    try:
        from pymotion.ops import skeleton_np

        root = np.broadcast_to(offsets[0], (frames, 3))
        res["upc-pymotion"] = measure(lambda: skeleton_np.fk_quat(rot, root, offsets, parents), n, **kw)
    except ImportError:
        res["upc-pymotion"] = Cell(note="n/a (not installed)")
    res["pymotion torch"] = torch_fk_cell(frames)
    res["numpy loop"] = measure(lambda: numpy_loop_fk(parents, rot, offsets), n, **kw)
    if reuse is None:
        check_peer_fk(sk, rot[:50], offsets)
    return res


def check_peer_fk(sk, rot: np.ndarray, offsets: np.ndarray) -> None:
    """Every peer's FK gives quatrig's world positions (so the table compares the same work)."""
    parents = sk.parents
    ref = sk.fk(rot).positions
    found = {"numpy loop": numpy_loop_fk(parents, rot, offsets)[1]}
    bones = naive_seed.build_bones(parents, offsets)
    found["naive seed"] = np.array(
        naive_seed.fk_frames(bones, [[naive_seed.myQuaternion(*q) for q in fr] for fr in rot.tolist()])[1]
    )
    try:
        import quaternion as nq

        found["numpy-quaternion"] = numpy_quaternion_fk(parents, nq.as_quat_array(rot), offsets)[1]
    except ImportError:
        pass
    try:
        from scipy.spatial.transform import Rotation

        rots = [Rotation.from_quat(quat.to_xyzw(rot[:, j])) for j in range(len(sk))]
        found["scipy"] = np.stack(scipy_fk(parents, rots, offsets)[1], axis=1)
    except ImportError:
        pass
    try:
        from pyquaternion import Quaternion as PQ

        res = pyquaternion_fk(parents, [[PQ(*q) for q in fr] for fr in rot.tolist()], offsets)
        found["pyquaternion"] = np.array([[np.asarray(p, dtype=float) for p in wp] for _, wp in res])
    except ImportError:
        pass
    try:
        from pymotion.ops import skeleton_np

        found["upc-pymotion"] = skeleton_np.fk_quat(rot, np.broadcast_to(offsets[0], (len(rot), 3)), offsets, parents)[
            0
        ]
    except ImportError:
        pass
    for name, pos in found.items():  # upc-pymotion normalizes with an epsilon: ~1e-7
        if not np.allclose(pos, ref, atol=1e-6):
            raise AssertionError(f"{name}'s FK differs from quatrig's by {np.abs(pos - ref).max():.3g}")


def torch_fk_rate(frames: int) -> float:
    """upc-pymotion's torch FK (CPU, float64) in M joint-frames/s; runs in its own process (see torch_fk_cell)."""
    import torch
    from pymotion.ops import skeleton_torch

    sk = quatrig.figures.humanoid()
    offsets = np.array(sk.offsets)
    rot = random_unit(np.random.default_rng(1), (frames, len(sk)))
    trot = torch.from_numpy(rot)
    troot = torch.from_numpy(np.ascontiguousarray(np.broadcast_to(offsets[0], (frames, 3))))
    toff, tpar = torch.from_numpy(offsets), torch.from_numpy(np.array(sk.parents))
    kw = {"repeats": 1, "warmup": False} if frames > 100_000 else {}
    with torch.no_grad():
        return frames * len(sk) / best_time(lambda: skeleton_torch.fk_quat(trot, troot, toff, tpar), **kw) / 1e6


def torch_fk_cell(frames: int) -> Cell:
    """torch in a separate process: its OpenMP threads would otherwise compete with numba's."""
    try:
        from importlib.util import find_spec

        if find_spec("torch") is None:
            return Cell(note="n/a (no torch)")
    except ValueError:
        return Cell(note="n/a (no torch)")
    r = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--torch-fk", str(frames)], capture_output=True, text=True
    )
    if r.returncode != 0:
        return Cell(note="n/a (torch failed)")
    return Cell(float(r.stdout.split()[-1]))


# ----------------------------------------------------------------------------- first-call (compile) cost

_FIRST_CALL = """
import time
t0 = time.perf_counter()
import quatrig
t1 = time.perf_counter()
import numpy as np
sk = quatrig.figures.humanoid()
rot = quatrig.quat.random((1000, len(sk)), np.random.default_rng(0))
t2 = time.perf_counter()
sk.fk(rot)
t3 = time.perf_counter()
q = rot.reshape(-1, 4)
v = np.ones((len(q), 3))
quatrig.quat.mul(q, q); quatrig.quat.rotate(q, v); quatrig.quat.slerp(q, q, 0.5); quatrig.quat.to_matrix(q)
t4 = time.perf_counter()
print(t1 - t0, t3 - t2, t4 - t3)
"""


def first_call_costs() -> list[tuple[str, float, float, float]]:
    """(label, import quatrig s, first fk s, the other four kernels s) in fresh processes."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="quatrig-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold cache (compiles)", "warm cache (loads)"):
            r = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True, check=True)
            a, b, c = (float(x) for x in r.stdout.split())
            rows.append((label, a, b, c))
    return rows


# ----------------------------------------------------------------------------- report


def machine_info() -> str:
    import numba

    model = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    parts = [
        f"{os.cpu_count()} cores ({model})",
        f"Python {platform.python_version()}",
        f"numpy {np.__version__}",
        f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads, layer {_threading_layer()})",
        f"quatrig {quatrig.__version__}",
    ]
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("numpy-quaternion", "scipy", "pyquaternion", "upc-pymotion", "torch"):
        try:
            parts.append(f"{dist} {version(dist)}")
        except PackageNotFoundError:
            pass
    return ", ".join(parts)


def _threading_layer() -> str:
    try:
        import numba

        return numba.threading_layer()
    except Exception:
        return "not started"


PEERS = ["numpy-quaternion", "scipy", "pyquaternion", "naive seed", "upc-pymotion", "pymotion torch", "numpy loop"]


def table(rows: list[tuple[str, str, dict[str, Cell]]]) -> str:
    cols = [c for c in PEERS if any(c in r[2] for r in rows)]
    header = ["operation", "N", "quatrig M/s"] + [f"{c} M/s" for c in cols]
    body = []
    for op, n, cells in rows:
        ref = cells["quatrig"].rate
        body.append([op, n, _fmt(ref) if ref else "n/a"] + [cells[c].text(ref) if c in cells else "" for c in cols])
    widths = [max(len(r[i]) for r in [header] + body) for i in range(len(header))]
    line = "| " + " | ".join(h.ljust(w) for h, w in zip(header, widths, strict=False)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    out = [line, sep]
    for r in body:
        out.append("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)) + " |")
    return "\n".join(out)


def _n_text(n: int) -> str:
    e = int(math.log10(n))
    return f"{n // 10**e}e{e}" if n % 10**e == 0 and n >= 10_000 else f"{n:,}"


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel before timing anything."""
    sk = quatrig.figures.humanoid()
    q = quat.random(20_000, np.random.default_rng(0))
    quat.mul(q, q), quat.rotate(q, q[:, 1:]), quat.slerp(q, q, 0.5), quat.to_matrix(q)
    sk.fk(q[: 600 * len(sk)].reshape(600, len(sk), 4))


def fk_memory_bound(frames: int, repeats: int = 7) -> list[tuple[str, float]]:
    """FK against the memory-bandwidth bound of its traffic, measured side by side (interleaved passes).

    The bound: a numba parallel kernel (same threads, same 64-frame chunks) that reads the local
    quaternions and the (broadcast) offsets and writes world rotations and positions as FK does, doing
    no arithmetic.  Into preallocated outputs, and into fresh ones (the page faults of new memory).
    Returns (label, M joint-frames/s).
    """
    import numba

    from quatrig import _kernels

    @numba.njit(parallel=True, nogil=True)
    def copy_bound(rot, trans, out_rot, out_pos):  # pragma: no cover - compiled
        for f in numba.prange(rot.shape[0]):
            for j in range(rot.shape[1]):
                for c in range(4):
                    out_rot[f, j, c] = rot[f, j, c]
                for c in range(3):
                    out_pos[f, j, c] = trans[f, j, c]

    sk = quatrig.figures.humanoid()
    nj = len(sk)
    rot = random_unit(np.random.default_rng(7), (frames, nj))
    trans = np.broadcast_to(sk.offsets, (frames, nj, 3))
    out = quatrig.WorldPose(np.empty((frames, nj, 4)), np.empty((frames, nj, 3)))
    nb_chunk = numba.get_parallel_chunksize()

    def bound(fresh: bool):
        o = (np.empty((frames, nj, 4)), np.empty((frames, nj, 3))) if fresh else out
        numba.set_parallel_chunksize(_kernels.CHUNK["fk"])
        try:
            copy_bound(rot, trans, o[0], o[1])
        finally:
            numba.set_parallel_chunksize(nb_chunk)

    work = {
        "copy bound, preallocated outputs": lambda: bound(False),
        "FK out=": lambda: sk.fk(rot, out=out),
        "copy bound, fresh outputs": lambda: bound(True),
        "FK (fresh outputs)": lambda: sk.fk(rot),
    }
    for fn in work.values():
        fn()
    best = dict.fromkeys(work, np.inf)
    for _ in range(repeats):
        for name, fn in work.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return [(name, frames * nj / sec / 1e6) for name, sec in best.items()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (N = 1e5, FK 10k and 40k frames)")
    ap.add_argument("--no-first-call", action="store_true", help="skip the fresh-process compile-cost measurement")
    ap.add_argument("--torch-fk", type=int, metavar="FRAMES", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.torch_fk:
        print(torch_fk_rate(args.torch_fk))
        return 0
    rng = np.random.default_rng(12345)
    quick = args.quick or os.environ.get("QUATRIG_BENCH_QUICK") == "1"
    n = 100_000 if quick else 1_000_000
    n_small = 5_000 if quick else 20_000
    fk_frames = (10_000, 40_000) if quick else (10_000, 400_000)

    t_start = time.perf_counter()
    warm_up()
    ops = peer_ops(n, n_small, rng)
    rows = []
    for op, cells in ops.items():
        rows.append((op, _n_text(n), cells))
        if "quatrig out=" in cells:
            rows.append((op + " out=", _n_text(n), {"quatrig": cells["quatrig out="]}))
        if "quatrig fused" in cells:
            rows.append((op + " (_kernels.try_*)", _n_text(n), {"quatrig": cells["quatrig fused"]}))
    cells = None
    for frames in fk_frames:
        cells = peer_fk(frames, n_small, rng, reuse=cells)
        label = f"FK 31 joints, {frames // 1000}k frames"
        rows.append((label, f"{frames * 31 / 1e6:.3g}M jf", cells))
        rows.append((label + " out=", f"{frames * 31 / 1e6:.3g}M jf", {"quatrig": cells["quatrig out="]}))

    second_pass()
    bound_rows = fk_memory_bound(fk_frames[-1])

    # the numpy fallback (QUATRIG_NUMBA=0), quatrig only
    old = os.environ.get("QUATRIG_NUMBA")
    os.environ["QUATRIG_NUMBA"] = "0"
    try:
        sk = quatrig.figures.humanoid()
        a, b = random_unit(rng, n), random_unit(rng, n)
        v = rng.normal(size=(n, 3))
        rot = random_unit(rng, (10_000, len(sk)))
        fallback = {
            "product": measure(lambda: quat.mul(a, b), n),
            "rotate": measure(lambda: quat.rotate(a, v), n),
            "slerp": measure(lambda: quat.slerp(a, b, 0.3), n),
            "to_matrix": measure(lambda: quat.to_matrix(a), n),
            "FK 10k": measure(lambda: sk.fk(rot), rot.shape[0] * rot.shape[1]),
        }
    finally:
        if old is None:
            del os.environ["QUATRIG_NUMBA"]
        else:
            os.environ["QUATRIG_NUMBA"] = old

    print("\n## quatrig core: quaternion ops and forward kinematics")
    print(machine_info())
    print("M/s = million quaternions / vectors / joint-frames (jf) per second, best of repeats; (k×) = quatrig / peer;")
    print("~ = rate measured on fewer elements (pure-Python or per-object peers);")
    print("out= rows write into preallocated outputs (no page faults on fresh memory); (_kernels.try_*) rows:")
    print("validation fused into the kernel (one pass over memory), the path quat.mul / quat.rotate can take.\n")
    print(table(rows))
    rate = dict(bound_rows)
    print(f"\nFK at {fk_frames[-1] // 1000}k frames against its memory-bandwidth bound (same run, interleaved, M jf/s;")
    print("bound = read local quaternions + offsets, write world rotations + positions, no arithmetic):")
    for name, r in bound_rows:
        ref = rate["copy bound, preallocated outputs"]
        print(f"  {name:<34} {r:8.1f}  ({100 * r / ref:3.0f} % of the preallocated bound)")
    print("\nnumpy fallback (QUATRIG_NUMBA=0), M/s: " + ", ".join(f"{k} {c.text(None)}" for k, c in fallback.items()))
    if not args.no_first_call:
        print("\nfirst call in a fresh process, seconds:")
        print("  numba cache            import quatrig | first sk.fk (1000 frames) | then mul+rotate+slerp+to_matrix")
        for label, a_, b_, c_ in first_call_costs():
            print(f"  {label:22s} {a_:14.3f} | {b_:25.3f} | {c_:6.3f}")
    print(f"\n(bench_core took {time.perf_counter() - t_start:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
