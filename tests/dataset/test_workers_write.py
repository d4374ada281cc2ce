"""Pool and Dask workers compress and write the chunks inside their batches' frames themselves (the building
process writes only the frames that share a chunk with a neighbour batch): the store is the one this process
writes alone, bit for bit, whatever the chunking and batching; tasks are batches of files."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from dataset_helpers import assert_same_store, child_env
from hypothesis import given
from hypothesis import strategies as st

from quatrig import dataset
from quatrig.dataset import _build

FEW = ["local_rotations", "world_positions", "root"]


@pytest.fixture
def small_chunks(monkeypatch):
    """16 frames per chunk (decided by the building process, passed to the workers): most chunks of a batch
    lie wholly inside it, so the workers write them, and many batch ends share a chunk."""
    import quatrig.dataset._store as store

    monkeypatch.setattr(store, "chunk_frames", lambda bytes_per_frame, target=1 << 20: 16)


@pytest.fixture
def sources(humanoid_set):
    return humanoid_set["files"][:40]


@pytest.fixture
def one(small_chunks, sources, tmp_path):
    out = tmp_path / "one.zarr"
    report = dataset.build(sources, out, FEW, workers=1)
    assert report.bytes_by_workers == 0 and report.bytes_here > 0
    return out


def _chunks(path) -> set[int]:
    import zarr

    root = zarr.open_group(str(path), mode="r")
    return {arr.chunks[0] for _, g in root.groups() for name, arr in g.arrays() if name in FEW}


def test_pool_workers_write_their_chunks_and_the_store_is_the_same(one, sources, tmp_path):
    out = tmp_path / "pool.zarr"
    report = dataset.build(sources, out, FEW, workers=2)
    assert report.scheduler.startswith("pool of 2") and report.tasks > 2
    assert_same_store(one, out)
    assert _chunks(out) == _chunks(one) == {16}
    written = report.bytes_by_workers + report.bytes_here
    assert report.bytes_by_workers > 0.6 * written  # the workers wrote most frames; here only batch ends
    assert not (out / ".staging").exists()  # staging files are gone


def test_dask_workers_write_where_their_features_are(one, sources, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    for k in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):  # a shell's own settings would be kept
        monkeypatch.delenv(k, raising=False)
    with dataset.local_cluster(2) as cluster, distributed.Client(cluster) as client:
        keys = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_", "NUMBA_NUM_THREADS", "QUATRIG_BVH_THREADS")
        env = client.run(lambda: {k: os.environ.get(k) for k in keys})
        # distributed's 64 KiB trim threshold replaced by the pool workers' settings
        want = {"MALLOC_TRIM_THRESHOLD_": str(512 << 20), "MALLOC_MMAP_THRESHOLD_": str(256 << 20),
                "NUMBA_NUM_THREADS": "1", "QUATRIG_BVH_THREADS": "1"}  # fmt: skip
        assert list(env.values()) == [want] * 2

        def slow():
            from quatrig.dataset._worker import slow_malloc

            return slow_malloc()

        assert not any(client.run(slow).values())
        out = tmp_path / "dask.zarr"
        report = dataset.build(sources, out, FEW, scheduler=client)
        assert client.status == "running"  # a client passed in stays open
    assert report.scheduler == "dask (2 workers)" and report.tasks > 2
    assert_same_store(one, out)
    assert report.bytes_by_workers > 0.6 * (report.bytes_by_workers + report.bytes_here)


@given(st.lists(st.integers(0, 5000), max_size=60), st.integers(1, 8))
def test_batches_are_consecutive_runs_of_files(sizes, workers):
    runs = _build.plan_batches(sizes, workers)
    assert [i for r in runs for i in r] == list(range(len(sizes)))  # every file once, in order
    target = max(1, min(_build.BATCH_BYTES, sum(sizes) // (3 * workers)))
    for r in runs[:-1]:  # each closes as soon as it holds the target (or the most files)
        got = sum(sizes[i] for i in r)
        assert len(r) == _build.BATCH_FILES or (got >= target and got - sizes[r[-1]] < target)


def test_bvh_scan_threads_follow_the_environment():
    code = "from quatrig.io.bvh import _numbers; print(_numbers._threads())"
    one = subprocess.run([sys.executable, "-c", code], env=child_env(QUATRIG_BVH_THREADS="1"), capture_output=True,
                         text=True, check=True)  # fmt: skip
    assert one.stdout.strip() == "1"
    env = child_env()
    env.pop("QUATRIG_BVH_THREADS", None)
    default = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert int(default.stdout) == max(1, min(4, len(os.sched_getaffinity(0))))


def _worker_threads() -> tuple:
    preloaded = sys.modules.get("quatrig.dataset._preload")  # inherited from the forkserver, not imported here
    import numba
    from numba.np.ufunc import parallel

    from quatrig.io.bvh import _numbers

    env = os.environ.get("NUMBA_NUM_THREADS")
    active = bool(preloaded is not None and preloaded.ACTIVE)
    return active, env, numba.config.NUMBA_NUM_THREADS, parallel.NUM_THREADS, _numbers._threads()


def test_pool_workers_run_one_thread_and_importing_the_preload_elsewhere_changes_nothing():
    """The forkserver's preload module gives the pool's workers one numba thread and one BVH scan thread;
    imported anywhere else (pytest's doctest collection imports every module) it leaves the process alone."""
    pytest.importorskip("numba")
    from concurrent.futures import ProcessPoolExecutor

    from quatrig.dataset._worker import init_worker

    ctx = _build._pool_context()
    with ProcessPoolExecutor(1, mp_context=ctx, initializer=init_worker) as ex:
        assert ex.submit(_worker_threads).result() == (True, "1", 1, 1, 1)  # preloaded, one thread each
    env = child_env()
    for k in ("NUMBA_NUM_THREADS", "QUATRIG_BVH_THREADS"):
        env.pop(k, None)
    code = ("import os, quatrig.dataset._preload as p; e = os.environ.get; "
            "print(e('NUMBA_NUM_THREADS'), e('QUATRIG_BVH_THREADS'), p.in_forkserver())")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["None", "None", "False"]


def test_distributed_malloc_setting_is_recognised(monkeypatch):
    from quatrig.dataset._worker import slow_malloc

    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # what distributed gives its workers
    assert slow_malloc()
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "33554432")
    assert slow_malloc()  # measured: still 2x the CPU with a 64 KiB trim threshold
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "268435456")
    assert not slow_malloc()
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_")
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_")
    assert not slow_malloc()


def test_the_bvh_reader_vouches_only_for_what_the_checked_constructor_keeps(humanoid_set):
    """bvh.read builds its clip with FrameClip._trusted: the checked constructor leaves the same arrays alone
    (unit within its tolerance, sign-continuous, finite), on generated and corpus files."""
    import quatrig
    from quatrig.anim import FrameClip
    from support import corpus_files

    files = [p for p in humanoid_set["files"][:10] if p not in humanoid_set["broken"]] + corpus_files("bvh", "*.bvh")
    for p in files:
        try:
            clip = quatrig.load(p)
        except Exception:  # a corpus file the reader rejects is not this test's concern
            continue
        checked = FrameClip(clip.skeleton, clip.rotations, clip.translations, fps=clip.fps)
        assert np.array_equal(checked.rotations, clip.rotations) and np.array_equal(checked.translations,
                                                                                      clip.translations), p  # fmt: skip


def test_a_hash_found_before_is_used_only_for_the_unchanged_file(tmp_path, humanoid_set):
    from quatrig.dataset._worker import Task, file_hash, known_hash, process

    src = tmp_path / "a.bvh"
    src.write_bytes(open(humanoid_set["files"][0], "rb").read())
    known = known_hash(src)
    assert known is not None and known[0] == file_hash(src) and known[1] == src.stat().st_size
    task = Task(str(src), ("local_rotations",), None, "float32")
    # a stand-in hash proves which one the worker took
    fake = ("sha256:" + "0" * 64, known[1], known[2])
    assert process(replace(task, known=fake))["hash"] == fake[0]  # same size and mtime: trusted
    os.utime(src, ns=(known[2], known[2] + 1_000_000))  # touched since: hashed again
    assert process(replace(task, known=fake))["hash"] == known[0]
    assert process(task)["hash"] == known[0]


def test_pool_build_records_every_files_own_hash(small_chunks, sources, tmp_path):
    # most of these files are hashed by the building process while the pool starts (Task.known)
    from quatrig.dataset._worker import file_hash

    out = tmp_path / "pool.zarr"
    dataset.build(sources, out, FEW, workers=2)
    rows = dataset.open(out).manifest
    assert len(rows) == len(sources)
    assert all(r["hash"] == file_hash(r["path"]) for r in rows)
