"""``quatrig.dataset.build``: many motion files into one Zarr store, on all cores or on a Dask cluster.

Who writes: workers (pool processes or Dask workers) only read files and compute features; they send
the arrays back, and this process — the only writer — appends them to the store in source order and
commits the manifest.  One writer needs no locks or coordination on the store, gives the same store
whatever the scheduler (bit-identical arrays), and makes the commit protocol simple (see
``_store``).  Its cost is that every array travels through this process: on a real cluster the limit
becomes this machine's network and the store's write bandwidth, not the workers.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from .._progress import Progress
from ..errors import FormatError, QuatrigError
from . import _sources
from ._features import check_features
from ._store import Writer
from ._worker import (
    WORKER_ENV,
    WORKER_MALLOC,
    Task,
    batch_meta,
    compute_batch,
    file_hash,
    init_worker,
    known_hash,
    process,
    skeleton_key,
    user_malloc,
    write_batch,
)

__all__ = ["build", "local_cluster", "BuildReport", "FLUSH_SECONDS", "FLUSH_BYTES", "BATCH_BYTES", "BATCH_FILES",
           "plan_batches", "default_workers"]  # fmt: skip

#: A commit (arrays, then the manifest) at least this often while results arrive, and whenever
#: this many bytes of features wait in memory.
FLUSH_SECONDS = 2.0
FLUSH_BYTES = 256 << 20
#: A task of the pool or of a cluster reads consecutive files until it has about this many bytes (less in a
#: small build, so that every worker gets several tasks), and at most this many files.
BATCH_BYTES = 32 << 20
BATCH_FILES = 256


def plan_batches(sizes: list[int], workers: int) -> list[range]:
    """Consecutive runs of files (indices into ``sizes``, bytes per file) that make one task each.

    A run closes once it holds ``min(BATCH_BYTES, total / (3 · workers))`` bytes or ``BATCH_FILES`` files.
    Which files share a task changes nothing in the store (results are written in source order).

    >>> [list(r) for r in plan_batches([5, 5, 5, 5, 30, 1], 1)]
    [[0, 1, 2, 3], [4], [5]]
    """
    target = max(1, min(BATCH_BYTES, sum(sizes) // (3 * max(1, workers))))
    out, start, acc = [], 0, 0
    for i, size in enumerate(sizes):
        acc += size
        if acc >= target or i + 1 - start >= BATCH_FILES:
            out.append(range(start, i + 1))
            start, acc = i + 1, 0
    if start < len(sizes):
        out.append(range(start, len(sizes)))
    return out


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def _megabytes(x: float) -> str:
    """MB (or MB/s) for a person: one decimal, or two significant digits below 1 (0.0034, not 0.0).

    >>> _megabytes(2477.25), _megabytes(0.00342), _megabytes(0.0)
    ('2477.2', '0.0034', '0')
    """
    if x <= 0:
        return "0"
    return f"{x:.1f}" if x >= 1 else f"{x:.2g}"


@dataclass
class BuildReport:
    """What a build did: counts of files, bytes read, seconds, where it ran."""

    path: Path
    sources: int
    processed: int
    skipped: int
    ok: int
    errors: int
    pending: int
    bytes: int
    seconds: float
    scheduler: str
    failed: list[str] = field(default_factory=list)
    #: CPU seconds spent in the worker processes (reading, features; all their threads) and in this one
    #: (planning, receiving, compressing, writing, committing; with workers=1 the work of both is here).
    worker_cpu: float = 0.0
    main_cpu: float = 0.0
    #: Tasks run (batches of files on a pool or cluster; files in one process).
    tasks: int = 0
    #: Bytes of feature arrays (before compression) the workers wrote into the store, and this process.
    bytes_by_workers: int = 0
    bytes_here: int = 0

    @property
    def mb_per_s(self) -> float:
        return self.bytes / 1e6 / self.seconds if self.seconds > 0 else 0.0

    def __str__(self) -> str:
        lines = [f"{self.path}: {self.ok} clip{'s' if self.ok != 1 else ''} ok, {self.errors} failed, "
                 f"{self.pending} pending; this run read {self.processed} file{'s' if self.processed != 1 else ''} "
                 f"({_megabytes(self.bytes / 1e6)} MB) in {self.seconds:.1f} s "
                 f"({_megabytes(self.mb_per_s)} MB/s, {self.scheduler}), skipped {self.skipped} unchanged"]  # fmt: skip
        lines += [f"  failed: {e}" for e in self.failed[:20]]
        if len(self.failed) > 20:
            lines.append(f"  … and {len(self.failed) - 20} more (see the manifest)")
        return "\n".join(lines)


class _Bar(Progress):
    """Files done, MB/s and ETA (by bytes)."""

    def __init__(self, total_files: int, total_bytes: int, desc: str, enabled) -> None:
        super().__init__(total_files, desc, enabled, unit="files")
        self.total_bytes = max(1, total_bytes)
        self.bytes = 0

    def advance(self, nbytes: int) -> None:
        self.bytes += nbytes
        self.update(1)

    def _draw(self, now: float) -> None:
        el = max(now - self._t0, 1e-9)
        mbs = self.bytes / 1e6 / el
        frac = self.bytes / self.total_bytes
        fill = int(round(min(1.0, self.n / self.total if self.total else 1.0) * 24))
        eta = (self.total_bytes - self.bytes) / (self.bytes / el) if self.bytes else 0.0
        sys.stderr.write(f"\r{self.desc} [{'#' * fill}{'.' * (24 - fill)}] {self.n}/{self.total} files "
                         f"{mbs:.1f} MB/s {frac:4.0%} of the bytes, eta {eta:.0f}s ")  # fmt: skip
        sys.stderr.flush()


class _WorkerDied(Exception):
    pass


class _Stop:
    """Ctrl-C / SIGTERM during a build: the first asks for a clean stop, a second Ctrl-C interrupts at once."""

    def __init__(self) -> None:
        self.requested = False
        self._old: dict = {}

    def __call__(self) -> bool:
        return self.requested

    def _handler(self, signum, frame) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> _Stop:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def _pool_context():
    """forkserver where there is one (immune to "fork() called from a process already using GNU OpenMP":
    children start from a clean server process, not from this one), else spawn."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["quatrig.dataset._preload"])
        return ctx
    return mp.get_context("spawn")


def _serial(tasks: list[Task], stop: Callable[[], bool]) -> Iterator[list[dict]]:
    for t in tasks:
        if stop():
            return
        yield [process(t)]


def _lost(task: Task, exc: BaseException) -> dict:
    """The error result of a task whose worker gave no result (e.g. Dask's KilledWorker, raised after this
    file killed workers again and again)."""
    return {"path": task.path, "status": "error", "size": 0, "hash": None, "clips": [], "seconds": 0.0,
            "multi": False, "error": f"{task.path}: no result from the cluster ({type(exc).__name__}: {exc})",
            "error_type": type(exc).__name__}  # fmt: skip


class _StartupHashes(threading.Thread):
    """Content hashes of the files, found in this process while the pool starts.

    A pool's workers spend their first ~2 s importing numba, loading kernels and importing zarr (the
    forkserver does it once, on one core), while this process waits on them: this thread hashes the files
    of the later batches meanwhile (hashlib and file reads release the GIL), and those batches' tasks carry
    the hashes (:attr:`Task.known`), so their workers do not hash them again.  It stops at :meth:`stop`
    (the first result: the workers have every core from then on) or when every file is hashed.
    """

    def __init__(self, paths: list[str]) -> None:
        super().__init__(name="quatrig-startup-hashes", daemon=True)
        self.paths = paths
        self.found: dict[str, tuple] = {}
        self._stop_event = threading.Event()

    def run(self) -> None:
        for p in self.paths:
            if self._stop_event.is_set():
                return
            known = known_hash(p)
            if known is not None:
                self.found[p] = known

    def stop(self) -> None:
        self._stop_event.set()

    def close(self) -> None:
        """Stop, and let the file being hashed finish (nothing reads the sources after the build returns)."""
        self.stop()
        if self.is_alive():
            self.join(timeout=10.0)


class _PoolRunner:
    """The two tasks of a batch on a process pool: compute (features into a staging file), then write."""

    def __init__(self, executor, stage_dir: str, store: str, hashes: _StartupHashes | None = None) -> None:
        self.executor, self.stage_dir, self.store = executor, stage_dir, store
        self.hashes = hashes
        from concurrent.futures.process import BrokenProcessPool

        self.broken: tuple = (BrokenProcessPool,)

    def compute(self, unit):
        found = self.hashes.found if self.hashes is not None else None
        if found:
            unit = tuple(replace(t, known=found[t.path]) if t.path in found else t for t in unit)
        return self.executor.submit(compute_batch, unit, self.stage_dir)

    def probe(self, handle):
        return handle

    def write(self, handle, meta: dict, placement: dict):
        staged = {"groups": meta["groups"], "staged": meta.get("staged")}  # what write_batch reads, not the rows
        return self.executor.submit(write_batch, staged, placement, self.store)

    def check(self, meta: dict) -> None:
        pass

    def wait(self, futures: list, timeout: float) -> None:
        import concurrent.futures as cf

        if not cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED).done:
            gone = _dead_worker(self.executor)
            if gone is not None:
                raise _WorkerDied(gone)

    def release(self, handle) -> None:
        handle.cancel()


def _dead_worker(executor) -> str | None:
    """How a pool worker that is gone ended ("exit code -9, signal 9"), or None while every worker runs.

    The executor finds a dead worker itself, except when it was killed while sending a result: the executor's
    reader then waits for the rest of that message for ever (CPython's ProcessPoolExecutor), and no future
    ever completes.  Its workers end only at shutdown here (no ``max_tasks_per_child``).
    """
    for proc in list((getattr(executor, "_processes", None) or {}).values()):
        code = proc.exitcode
        if code is not None:
            return f"exit code {code}" + (f", signal {-code}" if code < 0 else "")
    return None


def _stop_pool(executor, died: bool) -> None:
    """Shut the pool down.  After a worker died: end the others, and give a reader left waiting on a half-sent
    result (see :func:`_dead_worker`) the rest of its message, zeros that do not unpickle, so that the
    executor's own thread ends as on any broken pool (the pipe never closes: this process holds its writing
    end too); else shutting down, and this interpreter's exit, would wait on that thread for ever."""
    if died:
        for proc in list((getattr(executor, "_processes", None) or {}).values()):
            if proc.exitcode is None:
                proc.kill()
        thread = getattr(executor, "_executor_manager_thread", None)
        writer = getattr(getattr(executor, "_result_queue", None), "_writer", None)
        if thread is not None and writer is not None:
            try:
                fd = writer.fileno()
                os.set_blocking(fd, False)
                zeros, deadline = bytes(1 << 16), time.monotonic() + 30.0
                while thread.is_alive() and time.monotonic() < deadline:
                    try:
                        os.write(fd, zeros)
                    except BlockingIOError:  # the pipe is full: the reader took what it wanted and is ending
                        thread.join(0.05)
            except OSError:  # pragma: no cover - the executor closed its pipe already
                pass
    executor.shutdown(wait=True, cancel_futures=True)


class _DaskRunner:
    """The same on Dask: the features stay in the memory of the worker that computed them (the write task
    runs there: Dask moves tasks to their data), only the batch's small part comes to this process."""

    def __init__(self, client, store: str) -> None:
        self.client, self.store = client, store
        self.broken = ()
        self.warned = False

    def compute(self, unit):
        fut = self.client.submit(compute_batch, unit, None, pure=False)
        return fut, self.client.submit(batch_meta, fut, pure=False)

    def check(self, meta: dict) -> None:
        if meta.get("slow_malloc") and not self.warned:
            import warnings

            self.warned = True
            warnings.warn(
                "the Dask workers run with MALLOC_TRIM_THRESHOLD_ and no MALLOC_MMAP_THRESHOLD_ (distributed's "
                "default): reading costs them 2.5-3x the CPU time; start them without it, or with both "
                "MALLOC_TRIM_THRESHOLD_=268435456 and MALLOC_MMAP_THRESHOLD_=33554432 (docs/dataset.md, "
                '"distributed\'s malloc setting"; quatrig.dataset.local_cluster does it)',
                stacklevel=4,
            )

    def probe(self, handle):
        return handle[1]

    def write(self, handle, meta: dict, placement: dict):
        return self.client.submit(write_batch, handle[0], placement, self.store, pure=False)

    def wait(self, futures: list, timeout: float) -> None:
        from distributed import wait

        try:
            wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass

    def release(self, handle) -> None:
        for f in handle if isinstance(handle, tuple) else (handle,):
            f.release()


def _placed(runner, writer: Writer, units: list[tuple[Task, ...]], window: int,
            stop: Callable[[], bool]) -> Iterator[list[dict]]:  # fmt: skip
    """Results of batches written by the workers themselves, in source order.

    Per batch: a compute task (read, features; the arrays stay with the worker); once its small part is here
    and every batch before it is placed, ``writer.place`` gives it the frames that follow, and a write task
    compresses and writes its inner chunks; the frames it shares with neighbours' chunks come back and are
    written here, in order.  At most ``window`` batches are computing.
    """
    computing: deque = deque()  # (unit, handle)
    writing: deque = deque()  # (unit, handle, write future or None, meta)
    it = iter(units)

    def push() -> None:
        u = next(it, None)
        if u is not None:
            try:
                computing.append((u, runner.compute(u)))
            except runner.broken as exc:
                raise _WorkerDied(str(exc) or type(exc).__name__) from None

    for _ in range(window):
        push()
    try:
        while computing or writing:
            if stop():
                return
            moved = False
            if writing and (writing[0][2] is None or writing[0][2].done()):
                unit, handle, wfut, meta = writing.popleft()
                if wfut is not None:
                    try:
                        written = wfut.result()
                    except runner.broken as exc:
                        raise _WorkerDied(str(exc) or type(exc).__name__) from None
                    except Exception as exc:
                        raise QuatrigError(f"writing the features of {len(unit)} files ({unit[0].path} … "
                                           f"{unit[-1].path}) into the store failed "
                                           f"({type(exc).__name__}: {exc})") from None  # fmt: skip
                    writer.write_edges(written["edges"])
                    writer.worker_cpu += written["cpu"]
                    runner.release(wfut)
                if handle is not None:
                    runner.release(handle)
                yield meta["results"]
                moved = True
            if computing and runner.probe(computing[0][1]).done():
                unit, handle = computing.popleft()
                try:
                    meta = runner.probe(handle).result()
                except runner.broken as exc:
                    raise _WorkerDied(str(exc) or type(exc).__name__) from None
                except Exception as exc:  # e.g. KilledWorker: this batch killed workers again and again
                    meta = {"results": [_lost(t, exc) for t in unit], "groups": {}}
                runner.check(meta)
                if meta["groups"]:
                    placement = writer.place(meta)
                    try:
                        wfut = runner.write(handle, meta, placement)
                    except runner.broken as exc:
                        raise _WorkerDied(str(exc) or type(exc).__name__) from None
                else:
                    wfut = None
                writing.append((unit, handle, wfut, meta))
                push()
                moved = True
            if not moved:
                pending = [runner.probe(computing[0][1])] if computing else []
                if writing and writing[0][2] is not None:
                    pending.append(writing[0][2])
                runner.wait(pending, 0.2)
    finally:
        for _, handle in computing:
            runner.release(handle)
        for _, handle, wfut, _ in writing:
            for h in (wfut, handle):
                if h is not None:
                    runner.release(h)


def local_cluster(workers: int | None = None, **kwargs):
    """A Dask ``LocalCluster`` set up for builds: ``workers`` processes (default: every core) of one thread,
    :data:`~quatrig.dataset._worker.WORKER_ENV`, the pool workers' malloc settings
    (:data:`~quatrig.dataset._worker.WORKER_MALLOC`), no worker profiler, no dashboard.

    distributed starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (to hand freed memory back to the
    OS quickly); that also turns off glibc's adaptive mmap threshold, so every array of more than 128 KiB is
    a fresh ``mmap`` whose pages fault in one by one: reading and FK cost 2.5-3x the CPU time they cost
    elsewhere (measured here: 21-27 ms of CPU per MB of BVH instead of 7-9).  This cluster's workers run
    without it, with the pool's settings instead (unless the environment sets glibc's own).  Extra ``kwargs``
    go to ``LocalCluster``.
    """
    import logging

    import dask
    import distributed

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    if not (user_malloc() or environ.get("MALLOC_MMAP_THRESHOLD_")):  # the user's, in environment or config, win
        # the pool workers' malloc settings (tune_malloc), as environment: glibc reads them at start-up
        environ.update(MALLOC_MMAP_THRESHOLD_=str(WORKER_MALLOC["M_MMAP_THRESHOLD"]),
                       MALLOC_TRIM_THRESHOLD_=str(WORKER_MALLOC["M_TRIM_THRESHOLD"]))  # fmt: skip
    opts = dict(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR, env=dict(WORKER_ENV))  # fmt: skip
    opts.update(kwargs)
    # no statistical profiler in the workers either (it only feeds the dashboard, which is off): ~8 % of
    # their CPU time here
    settings = {"distributed.nanny.pre-spawn-environ": environ, "distributed.worker.profile.enabled": False}
    with dask.config.set(settings):
        return distributed.LocalCluster(**opts)


def _dask(scheduler, workers: int | None):
    """(client, things to close, number of worker threads) for ``scheduler``."""
    try:
        import distributed
    except ModuleNotFoundError:
        raise QuatrigError("scheduler=: running on Dask needs distributed: pip install 'quatrig[dask]'") from None
    closers = []
    if isinstance(scheduler, distributed.Client):
        client = scheduler
    elif scheduler == "local":
        cluster = local_cluster(workers)
        client = distributed.Client(cluster)
        closers = [client, cluster]
    elif isinstance(scheduler, str) and "://" in scheduler:
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise QuatrigError(f"scheduler={scheduler!r}: cannot reach the Dask scheduler ({exc})") from None
        closers = [client]
    else:
        raise QuatrigError(f"scheduler: expected None, 'local', an address like 'tcp://host:8786' or a "
                           f"distributed.Client, got {scheduler!r}")  # fmt: skip
    nthreads = sum(client.nthreads().values()) or 1
    return client, closers, nthreads


def _units(tasks: list[Task], todo: list[tuple[str, int]], workers: int) -> list[tuple[Task, ...]]:
    return [tuple(tasks[i] for i in r) for r in plan_batches([s for _, s in todo], workers)]


def _target(skeleton):
    if skeleton is None:
        return None, None
    from ..anim import Clip
    from ..skeleton import Skeleton

    if isinstance(skeleton, (str, os.PathLike)):
        from ..io import load

        skeleton = load(skeleton)
        if isinstance(skeleton, list):
            skeleton = skeleton[0]
    if isinstance(skeleton, Clip):
        skeleton = skeleton.skeleton
    if not isinstance(skeleton, Skeleton):
        raise QuatrigError(f"skeleton: expected a Skeleton, a clip or a file, got {type(skeleton).__name__}")
    import importlib.util

    if importlib.util.find_spec("quatrig.retarget") is None:
        raise QuatrigError("skeleton=: retargeting onto one skeleton needs quatrig.retarget, which this "
                           "installation lacks; build without skeleton= (clips keep their own skeletons)")  # fmt: skip
    import hashlib

    import numpy as np

    h = hashlib.blake2b(np.asarray(skeleton.offsets, dtype="<f8").tobytes(), digest_size=4).hexdigest()
    return skeleton, f"{skeleton_key(skeleton)}:{h}"


def _check_int(name: str, v) -> int | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int,)) and not (hasattr(v, "__index__")):
        raise QuatrigError(f"{name}: expected a whole number of frames, got {v!r}")
    v = int(v)
    if v < 1:
        raise QuatrigError(f"{name}: expected ≥ 1 frame, got {v}")
    return v


def build(
    sources,
    out,
    features=None,
    *,
    fps: float | None = None,
    window: int | None = None,
    stride: int | None = None,
    skeleton=None,
    scheduler=None,
    workers: int | None = None,
    strict: bool = False,
    dtype: str = "float32",
    overwrite: bool = False,
    progress: bool | None = None,
) -> BuildReport:
    """Turn motion files into one Zarr dataset store: chosen features per clip, a manifest, mean/std.

    Parameters
    ----------
    sources : path, glob or a sequence of them
        Files (anything :func:`quatrig.load` reads), folders (their ``.bvh``/``.glb``/``.gltf``, recursively)
        and glob patterns.
    out : path
        The store (a folder, ``OUT.zarr``).  An existing store is continued: files already in it with the
        same content hash are skipped, changed ones redone, new ones added.
    features : str or sequence of str, optional
        Names from :data:`quatrig.dataset.FEATURES` (``"all"``: every one); default
        ``("local_rotations", "world_positions")``.
    fps : float, optional
        Resample every clip to this rate (slerp); default: each file's own rate.
    window, stride : int, optional
        Default window length and stride (frames) of :func:`quatrig.dataset.open` (stored data is whole clips).
    skeleton : Skeleton, clip or path, optional
        Retarget every clip onto this skeleton (``quatrig.retarget(clip, skeleton, mapping="auto")``).
    scheduler : None, "local", "tcp://host:port" or a distributed.Client
        None: a process pool on this machine (``workers`` processes; 1 runs in this process).  "local": a
        Dask LocalCluster of ``workers`` processes.  An address or a client: that Dask cluster.
    workers : int, optional
        Default: every core.
    strict : bool
        Stop at the first bad file (raise); default: record it in the manifest and go on.
    dtype : {"float32", "float64"}
        Stored float type (contacts are bool).  float64 stores exactly what ``quatrig.load(f).fk()`` gives.
    overwrite : bool
        Delete an existing store at ``out`` (only a quatrig dataset) and build from scratch.
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal).

    Returns
    -------
    BuildReport

    Raises
    ------
    QuatrigError
        Bad arguments, an incompatible existing store, a bad file with ``strict``, a worker process that died
        (the store keeps what was done: build again to finish).
    KeyboardInterrupt
        After Ctrl-C (or SIGTERM), once what was done is committed.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    feats = check_features(features)
    if dtype not in ("float32", "float64"):
        raise QuatrigError(f"dtype: expected 'float32' or 'float64', got {dtype!r}")
    if fps is not None:
        fps = float(fps)
        if not fps > 0 or fps == float("inf"):
            raise QuatrigError(f"fps: expected a positive number, got {fps}")
    window = _check_int("window", window)
    stride = _check_int("stride", stride)
    if stride is not None and window is None:
        raise QuatrigError("stride: needs a window")
    workers = _check_int("workers", workers)
    target, target_key = _target(skeleton)
    paths = _sources.expand(sources)
    config = {"features": list(feats), "fps": fps, "dtype": dtype, "skeleton": target_key, "window": window,
              "stride": stride or window}  # fmt: skip
    writer = Writer(out, config, overwrite=overwrite)

    # what to do: new files, changed files (content hash), and failures that were not the file's fault
    have = writer.rows_by_path()
    todo: list[tuple[str, int]] = []
    skipped = 0
    for p in paths:
        try:
            size = os.path.getsize(p)
        except OSError:
            size = 0
        rows = have.get(p)
        if rows and rows[0].get("hash") and rows[0].get("size") == size:
            bad_file = rows[0]["status"] == "error" and rows[0].get("error_type") == "FormatError"
            done = bad_file or all(r["status"] == "ok" for r in rows)
            if done and file_hash(p) == rows[0]["hash"]:
                skipped += 1
                continue
        todo.append((p, size))
    writer.set_pending(todo)
    tasks = [Task(p, feats, fps, dtype, target) for p, _ in todo]
    total_bytes = sum(s for _, s in todo)

    n_workers = workers or default_workers()
    closers: list = []
    hashes: _StartupHashes | None = None
    executor = None
    died = strict_error = None
    processed = nbytes = n_units = 0
    worker_cpu = 0.0
    results: Iterable[list[dict]]
    with _Stop() as stop:
        try:
            if not tasks:
                label = "nothing to do"
                results = iter(())
            elif scheduler is not None:
                client, closers, nthreads = _dask(scheduler, workers)
                label = f"dask ({nthreads} workers)"
                units = _units(tasks, todo, nthreads)
                n_units = len(units)
                results = _placed(_DaskRunner(client, str(writer.path.resolve())), writer, units, 2 * nthreads + 2,
                                  stop)  # fmt: skip
            elif n_workers == 1 or len(tasks) < 2:
                label = "1 process"
                n_units = len(tasks)
                results = _serial(tasks, stop)
            else:
                from concurrent.futures import ProcessPoolExecutor

                label = f"pool of {n_workers} processes"
                units = _units(tasks, todo, n_workers)
                n_units = len(units)
                stage = writer.staging_dir()
                window = 2 * n_workers + 1
                # the batches submitted at once are hashed by their workers; the later ones here, meanwhile
                hashes = _StartupHashes([t.path for u in units[window:] for t in u])
                hashes.start()
                closers.append(hashes)
                executor = ProcessPoolExecutor(n_workers, mp_context=_pool_context(), initializer=init_worker)
                results = _placed(_PoolRunner(executor, str(stage), str(writer.path.resolve()), hashes), writer,
                                  units, window, stop)  # fmt: skip
            with _Bar(len(tasks), total_bytes, "quatrig batch", progress) as bar:
                try:
                    for unit in results:
                        if hashes is not None:
                            hashes.stop()  # the workers are up: every core is theirs
                        for res in unit:
                            writer.add(res)
                            processed += 1
                            nbytes += res.get("size") or 0
                            worker_cpu += res.get("cpu") or 0.0
                            bar.advance(res.get("size") or 0)
                            if strict and res["status"] != "ok":
                                strict_error = res
                                break
                        if strict_error is not None:
                            break
                        if (writer.pending_bytes >= FLUSH_BYTES
                                or time.monotonic() - writer.last_commit >= FLUSH_SECONDS):  # fmt: skip
                            writer.flush()
                except _WorkerDied as exc:
                    died = exc
                finally:
                    if hasattr(results, "close"):
                        results.close()
        finally:
            if executor is not None:
                _stop_pool(executor, died is not None)
            for c in closers:
                try:
                    c.close()
                except Exception:  # pragma: no cover - a cluster that is already gone
                    pass
        writer.finish()
        interrupted = stop.requested
    rows = writer.manifest["rows"]
    report = BuildReport(
        path=Path(out), sources=len(paths), processed=processed, skipped=skipped,
        ok=sum(r["status"] == "ok" for r in rows), errors=sum(r["status"] == "error" for r in rows),
        pending=sum(r["status"] == "pending" for r in rows), bytes=nbytes, seconds=time.perf_counter() - t0,
        scheduler=label, failed=[r["error"] for r in rows if r["status"] == "error"],
        worker_cpu=worker_cpu + writer.worker_cpu,
        main_cpu=time.process_time() - c0 - (worker_cpu if label == "1 process" else 0.0), tasks=n_units,
        bytes_by_workers=writer.bytes_placed, bytes_here=writer.bytes_here,
    )  # fmt: skip
    if interrupted:
        raise KeyboardInterrupt(f"stopped: {report.pending} files pending in {out}; build again to finish")
    if died is not None:
        raise QuatrigError(f"a worker process died ({died}); {out} keeps the {report.ok} clips done and lists "
                           f"{report.pending} files as pending: build again to finish (in a script, call build "
                           "under `if __name__ == \"__main__\":`, as for any process pool: its workers "
                           "import the main module)")  # fmt: skip
    if strict_error is not None:
        raise _as_format_error(strict_error, f"(strict: stopped at the first bad file; {out} keeps what was done "
                                             "and records this one)")  # fmt: skip
    return report


def _as_format_error(row: dict, note: str) -> FormatError:
    """A manifest row's error (text 'path:line:column: message', as the worker's FormatError printed it) as a
    FormatError again, with its file and place, and ``note`` after the message."""
    import re

    text, path = str(row.get("error") or ""), str(row.get("path") or "")
    line = column = None
    if path and text.startswith(path + ":"):
        text = text[len(path) + 1 :]
        m = re.match(r"(\d+)(?::(\d+))?: ", text)
        if m:
            line, column = int(m.group(1)), (int(m.group(2)) if m.group(2) else None)
            text = text[m.end() :]
        else:
            text = text.lstrip()
    return FormatError(f"{text} {note}", path=path or None, line=line, column=column)
