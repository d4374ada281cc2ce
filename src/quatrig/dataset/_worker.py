"""The work done for one source file, anywhere: in this process, a pool worker or a Dask worker.

:func:`process` reads a file, hashes its bytes, turns every clip in it into the chosen features (cast to
the store's dtype) and per-clip moments (float64), and returns plain data (dicts, numpy arrays, strings)
that pickles cheaply.  It never raises for a bad file: the error goes into the result, with its
:class:`~quatrig.errors.FormatError` text (``file:line: ...``), so the batch goes on.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..errors import FormatError, QuatrigError

__all__ = ["Task", "process", "process_batch", "compute_batch", "batch_meta", "write_batch", "file_hash",
           "known_hash", "skeleton_key", "init_worker", "WORKER_ENV"]  # fmt: skip

#: Environment of a worker process: one thread each for numba and the BVH number scan (the pool, or the
#: cluster, is the parallelism: threads in every worker would only contend for the same cores).
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "QUATRIG_BVH_THREADS": "1"}

_HASH_BLOCK = 1 << 22


def file_hash(path) -> str:
    """Content hash of a file: SHA-256 of its bytes, hex (``"sha256:…"``, what ``sha256sum`` prints).

    SHA-256 rather than BLAKE2: CPUs with SHA extensions hash it several times faster.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x"; _ = p.write_bytes(b"abc")
    >>> file_hash(p)
    'sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad'
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            block = f.read(_HASH_BLOCK)
            if not block:
                break
            h.update(block)
    return "sha256:" + h.hexdigest()


def known_hash(path) -> tuple | None:
    """(content hash, size, st_mtime_ns) of a file for :attr:`Task.known`: None when the file changed while
    it was hashed (or is unreadable), so that the worker hashes what it reads."""
    try:
        before = os.stat(path)
        h = file_hash(path)
        after = os.stat(path)
    except OSError:
        return None
    if (before.st_size, before.st_mtime_ns) != (after.st_size, after.st_mtime_ns):
        return None
    return h, after.st_size, after.st_mtime_ns


def skeleton_key(skeleton) -> str:
    """Name of a skeleton's group in the store: root name, joint count and a hash of the topology.

    Two skeletons share a group when they have the same joint names, parents and End Sites (bone offsets
    may differ: they are stored per clip).

    >>> from quatrig.figures import humanoid
    >>> skeleton_key(humanoid())
    'Hips_31j_e6cfa01c'
    """
    h = hashlib.blake2b(digest_size=4)
    h.update("\0".join(skeleton.names).encode())
    h.update(np.asarray(skeleton.parents, dtype="<i8").tobytes())
    h.update(np.asarray(skeleton.end_sites, dtype=bool).tobytes())
    root = skeleton.names[skeleton.roots[0]] if len(skeleton) else "empty"
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in root)[:40] or "root"
    return f"{safe}_{len(skeleton)}j_{h.hexdigest()}"


@dataclass(frozen=True)
class Task:
    """What a worker needs for one file (small, picklable)."""

    path: str
    features: tuple[str, ...]
    fps: float | None
    dtype: str
    target: object = None  # a Skeleton to retarget onto, or None
    #: (content hash, size, st_mtime_ns) the building process found for the file, or None: used when the file
    #: still has that size and modification time (:func:`known_hash`), else the worker hashes it itself
    known: tuple | None = None


#: glibc malloc settings of a pool worker (bytes): allocations below the first come from the heap, which is
#: handed back to the system only past the second.  With glibc's defaults a worker maps and faults in most
#: of its arrays afresh (a file's frames, a batch's features: 1-40 MB each): measured on 2,000 files
#: (2.5 GB), 16,000 minor page faults and 84-87 MB/s for the pool, 3,000-4,600 and 98-104 MB/s with these.
WORKER_MALLOC = {"M_MMAP_THRESHOLD": 256 << 20, "M_TRIM_THRESHOLD": 512 << 20}
_MALLOPT = {"M_TRIM_THRESHOLD": -1, "M_MMAP_THRESHOLD": -3}


def user_malloc() -> bool:
    """Whether the environment sets glibc's malloc thresholds (``MALLOC_MMAP_THRESHOLD_`` or
    ``MALLOC_TRIM_THRESHOLD_``): the user's choice, which quatrig leaves alone."""
    return bool(os.environ.get("MALLOC_MMAP_THRESHOLD_") or os.environ.get("MALLOC_TRIM_THRESHOLD_"))


def tune_malloc(settings: dict | None = None) -> bool:
    """Apply :data:`WORKER_MALLOC` to this process with glibc's ``mallopt`` (Linux with glibc only).

    Left alone when the environment already sets ``MALLOC_MMAP_THRESHOLD_`` or ``MALLOC_TRIM_THRESHOLD_``
    (the user's choice).  Only worker processes call it: the process that builds in-process is the user's.
    Returns whether the settings were applied.
    """
    if not sys.platform.startswith("linux"):
        return False
    if user_malloc():
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    wanted = settings or WORKER_MALLOC
    # the mmap threshold first, and the trim threshold only with it: a large trim threshold beside glibc's
    # fixed 128 KiB mmap threshold is the slow state distributed's setting makes (slow_malloc)
    if not mallopt(_MALLOPT["M_MMAP_THRESHOLD"], int(wanted["M_MMAP_THRESHOLD"])):
        return False
    return bool(mallopt(_MALLOPT["M_TRIM_THRESHOLD"], int(wanted["M_TRIM_THRESHOLD"])))


def init_worker() -> None:
    """Pool worker set-up: one thread for numba and the BVH scan (:data:`WORKER_ENV`), glibc's malloc kept
    from handing memory back between files (:func:`tune_malloc`), Ctrl-C left to the parent."""
    import signal

    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    tune_malloc()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _retarget(clip, target):
    import importlib

    try:
        mod = importlib.import_module("quatrig.retarget")
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("quatrig.retarget"):
            raise QuatrigError(
                "skeleton=: retargeting onto one skeleton needs quatrig.retarget, which this installation "
                "lacks; build without skeleton= (clips keep their own skeletons) or update quatrig"
            ) from None
        raise
    fn = getattr(mod, "retarget", mod)
    if not callable(fn):
        fn = getattr(fn, "retarget", None)
    if not callable(fn):
        raise QuatrigError("skeleton=: quatrig.retarget has no retarget(clip, target) function")
    import inspect

    kw: dict = {"mapping": "auto"}
    try:
        if "verbose" in inspect.signature(fn).parameters:
            kw["verbose"] = False  # one line per clip from every worker is noise in a batch
    except (TypeError, ValueError):  # pragma: no cover - a builtin
        pass
    return fn(clip, target, **kw)


def _clips(path: str):
    from ..anim import Clip
    from ..io import load

    obj = load(path)
    items = obj if isinstance(obj, (list, tuple)) else [obj]
    clips = [c for c in items if isinstance(c, Clip)]
    if not clips:
        raise QuatrigError(f"{path}: holds no animation clip (got {type(obj).__name__})")
    return clips, isinstance(obj, (list, tuple))


def _moments(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-element mean and sum of squared deviations over frames, float64 (Welford/Chan inputs)."""
    x = x.astype(np.float64)
    mean = x.mean(axis=0)
    d = x - mean
    return mean, np.einsum("f...,f...->...", d, d)


def clip_result(clip, task: Task) -> dict:
    """Features and moments of one clip, as stored (``task.dtype``; contacts bool)."""
    from ..anim import FrameClip
    from ._features import compute

    source_fps = getattr(clip, "fps", None)
    source_frames = len(clip) if isinstance(clip, FrameClip) else len(clip.frame_times)
    if task.target is not None:
        clip = _retarget(clip, task.target)
    if not isinstance(clip, FrameClip):
        clip = clip.to_frames(task.fps)
    elif task.fps is not None and abs(clip.fps - task.fps) > 1e-9 * task.fps:
        clip = clip.resample(task.fps)
    feats, contact_joints = compute(clip, task.features)
    stored, moments = {}, {}
    for name, arr in feats.items():
        a = np.ascontiguousarray(arr, dtype=bool if arr.dtype == bool else task.dtype)
        stored[name] = a
        moments[name] = _moments(a)
    sk = clip.skeleton
    return {
        "name": clip.name,
        "frames": len(clip),
        "fps": float(clip.fps),
        "source_fps": None if source_fps is None else float(source_fps),
        "source_frames": int(source_frames),
        "skeleton": skeleton_key(sk),
        "names": list(sk.names),
        "parents": [int(p) for p in sk.parents],
        "end_sites": [bool(e) for e in sk.end_sites],
        "offsets": np.asarray(sk.offsets, dtype=np.float64),
        "rest_rotations": np.asarray(sk.rest_rotations, dtype=np.float64),
        "contact_joints": list(contact_joints),
        "features": stored,
        "moments": moments,
    }


def _same_kernels_everywhere() -> None:
    """Take the numba kernels in every process that builds (when numba is there).

    A fresh process keeps medium-sized work on numpy until it has done enough of it
    (``quatrig._kernels.numba_worth``), and the numpy paths agree with the kernels only to rounding. The
    stores of one process, a pool and a Dask cluster must be bit-identical, so every worker (and the parent
    building in-process) imports numba before its first file: the same size thresholds then pick the same
    path everywhere.  ``QUATRIG_NUMBA=0`` (numpy everywhere) is respected.
    """
    from .. import _kernels

    _kernels.numba_enabled()


def process(task: Task) -> dict:
    """Read one file and compute its clips' features; errors are returned, not raised.

    Returns
    -------
    dict
        ``path``, ``size``, ``hash``, ``status`` ("ok" or "error"), ``error`` (text, with file:line for a
        FormatError), ``error_type``, ``seconds``, and ``clips`` (a list of :func:`clip_result` dicts, one per
        animation in the file; ``multi`` says the reader returned several).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    _same_kernels_everywhere()
    out: dict = {"path": task.path, "status": "ok", "error": None, "error_type": None, "clips": [], "multi": False}
    try:
        st = os.stat(task.path)
        out["size"] = st.st_size
        known = task.known
        same = known is not None and (known[1], known[2]) == (st.st_size, st.st_mtime_ns)
        out["hash"] = known[0] if same else file_hash(task.path)
        clips, multi = _clips(task.path)
        out["multi"] = multi
        out["clips"] = [clip_result(c, task) for c in clips]
    except Exception as exc:  # a bad file is recorded and the batch goes on (also a reader's bug on it)
        out.update(status="error", clips=[], error=_error_text(exc, task.path), error_type=type(exc).__name__)
        out.setdefault("size", 0)
        out.setdefault("hash", None)
    out["seconds"] = time.perf_counter() - t0
    out["cpu"] = time.process_time() - c0  # the whole worker process (all its threads)
    return out


def process_batch(tasks: list[Task] | tuple[Task, ...]) -> list[dict]:
    """:func:`process` on several files, in order (features in the results)."""
    return [process(t) for t in tasks]


# ---------------------------------------------------------------------- workers that write their own frames
#
# A pool or cluster task is a batch of consecutive files.  compute_batch reads them and keeps their features
# (concatenated per skeleton group and feature, in source order) where the worker can find them again: in a
# staging file (pool: any worker may write it) or in the returned object (Dask: the next task runs where
# that result lives).  Only the small part of the results (rows, moments, bone offsets) goes to the process
# that builds, which places the batch's frames right after the previous batch's (Writer.place).
# write_batch then compresses and writes every chunk lying wholly inside the batch's frames, and returns
# the few frames at both ends that share a chunk with a neighbour; the building process writes those, in
# order, so no chunk ever has two writers.


def compute_batch(tasks: list[Task] | tuple[Task, ...], stage_dir: str | None = None) -> dict:
    """Read a batch of files; their features concatenated per group (in a staging file under ``stage_dir``,
    or in memory when it is None).

    Returns
    -------
    dict
        ``results`` (:func:`process` results, each clip's ``features`` None), ``groups``
        ``{group: {"frames": n, "features": {name: (dtype, tail shape)}}}``, and ``arrays``
        ``{group: {name: (n, ...) ndarray}}`` or ``staged`` (the file and where each array is in it).
    """
    results = process_batch(tasks)
    per_group: dict[str, list[dict]] = {}
    for res in results:
        for clip in res["clips"]:
            per_group.setdefault(clip["skeleton"], []).append(clip)
    groups, arrays = {}, {}
    for key, clips in per_group.items():
        names = list(clips[0]["features"])
        arrays[key] = {n: [c["features"][n] for c in clips] for n in names}
        first = {n: arrays[key][n][0] for n in names}
        groups[key] = {"frames": sum(c["frames"] for c in clips),
                       "features": {n: (a.dtype.str, a.shape[1:]) for n, a in first.items()}}  # fmt: skip
        for c in clips:
            c["features"] = None
    batch: dict = {"results": results, "groups": groups, "slow_malloc": slow_malloc()}
    if stage_dir is None:
        batch["arrays"] = {k: {n: np.concatenate(parts) for n, parts in feats.items()} for k, feats in arrays.items()}
        return batch
    if not groups:
        return batch
    import tempfile

    fd, path = tempfile.mkstemp(prefix="batch-", suffix=".raw", dir=stage_dir)
    where: dict = {}
    with os.fdopen(fd, "wb") as f:
        offset = 0
        for key, feats in arrays.items():
            where[key] = {}
            for name, parts in feats.items():
                where[key][name] = offset
                for a in parts:
                    f.write(memoryview(np.ascontiguousarray(a)).cast("B"))
                    offset += a.nbytes
    batch["staged"] = {"path": path, "offsets": where}
    return batch


def slow_malloc() -> bool:
    """Whether glibc's malloc runs as distributed starts its workers (``MALLOC_TRIM_THRESHOLD_=65536``):
    a trim threshold set without an mmap threshold (every array above 128 KiB is then mapped afresh), or a
    small one (freed heap is handed back and faulted in again).  Reading then costs 2.5-3x the CPU
    (measured: docs/dataset.md, "distributed's malloc setting")."""
    trim = os.environ.get("MALLOC_TRIM_THRESHOLD_", "").strip()
    if not trim:
        return False
    if not os.environ.get("MALLOC_MMAP_THRESHOLD_", "").strip():
        return True
    return not (trim.isdigit() and int(trim) >= 32 << 20)


def batch_meta(batch: dict) -> dict:
    """The batch without its arrays (what the building process needs to place it)."""
    return {k: v for k, v in batch.items() if k != "arrays"}


def _batch_arrays(batch: dict) -> dict:
    if "arrays" in batch:
        return batch["arrays"]
    staged = batch.get("staged")
    if not staged or not batch["groups"]:
        return {}
    # the staging file in one read (a memory map would fault its pages in one by one: ~2x the system time)
    with open(staged["path"], "rb") as f:
        size = os.fstat(f.fileno()).st_size
        buf = np.empty(size, dtype=np.uint8)
        if f.readinto(memoryview(buf)) != size:
            raise OSError(f"{staged['path']}: staging file shorter than its {size} bytes")
    out: dict = {}
    for key, info in batch["groups"].items():
        out[key] = {}
        for name, (dtype, tail) in info["features"].items():
            dt = np.dtype(dtype)
            n = info["frames"] * int(np.prod(tail, dtype=np.int64))
            flat = np.frombuffer(buf, dtype=dt, count=n, offset=staged["offsets"][key][name])
            out[key][name] = flat.reshape(info["frames"], *tail)
    return out


def write_batch(batch: dict, placement: dict, store: str) -> dict:
    """Compress and write the chunks wholly inside the batch's frames; returns the frames left at both ends.

    Parameters
    ----------
    batch : a :func:`compute_batch` result (its arrays, in memory or staged)
    placement : ``{group: {"start": frame, "chunks": {feature: frames per chunk}}}`` (``Writer.place``)
    store : path of the store

    Returns
    -------
    dict
        ``edges`` ``{group: {feature: [(start frame, (n, ...) ndarray), ...]}}``: the frames that share a chunk
        with the batch before or after, for the building process to write; ``cpu``: seconds of CPU this took.
    """
    c0 = time.process_time()
    from ._chunks import write_frames
    from ._store import zarr_module

    zarr = zarr_module()
    try:
        import numcodecs.blosc

        numcodecs.blosc.set_nthreads(1)  # one worker, one core
    except (ImportError, AttributeError):  # pragma: no cover - another numcodecs
        pass
    arrays = _batch_arrays(batch)
    edges: dict = {}
    try:
        with zarr.config.set({"array.write_empty_chunks": True}):
            for key, info in placement.items():
                f0 = int(info["start"])
                edges[key] = {}
                for name, c in info["chunks"].items():
                    data = arrays[key][name]
                    n = len(data)
                    lo, hi = -(-f0 // c) * c, (f0 + n) // c * c
                    if lo < hi:
                        a = zarr.open_array(store, path=f"{key}/{name}", mode="r+", zarr_format=3)
                        write_frames(a, lo, data[lo - f0 : hi - f0])
                        pieces = [(f0, data[: lo - f0]), (hi, data[hi - f0 :])]
                    else:
                        pieces = [(f0, data)]
                    edges[key][name] = [(s, np.array(p)) for s, p in pieces if len(p)]
    finally:
        staged = batch.get("staged")
        if staged:
            del arrays
            try:
                os.unlink(staged["path"])
            except OSError:
                pass
    return {"edges": edges, "cpu": time.process_time() - c0}


def _error_text(exc: BaseException, path: str) -> str:
    # a build records a truncated file as bad: the reader's hint for loading one alone is not for it
    text = str(exc).replace("; strict=False loads them)", ")")
    if isinstance(exc, FormatError) or path in text:
        return text
    return f"{path}: {text}"
