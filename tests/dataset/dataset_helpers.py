"""Helpers of the dataset tests: a child environment, and comparisons of stores and datasets."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

import quatrig

SRC = str(Path(quatrig.__file__).resolve().parents[1])


def child_env(**extra) -> dict:
    """Environment for a child Python that imports this checkout's quatrig."""
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("QUATRIG_PROGRESS", "0")
    env.update(extra)
    return env


def manifest_core(path) -> list[dict]:
    """Manifest rows without the per-run timings."""
    from quatrig.dataset._store import read_manifest

    return [{k: v for k, v in r.items() if k != "seconds"} for r in read_manifest(path)["rows"]]


def assert_same_items(a, b) -> None:
    """Two datasets hold the same items, bit for bit, and the same stats."""
    assert len(a) == len(b) and a.features == b.features
    for i in range(len(a)):
        x, y = a[i], b[i]
        for k in a.features:
            assert x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k]), (i, k)
    sa, sb = a.stats, b.stats
    assert sa.keys() == sb.keys()
    for g in sa:
        for k in sa[g]:
            for part in ("mean", "std"):
                assert np.array_equal(sa[g][k][part], sb[g][k][part]), (g, k, part)


def raw_arrays(path) -> dict:
    """Every array of a store by its path inside it (the bytes a dask.array/xarray reader sees)."""
    import warnings

    import zarr

    warnings.filterwarnings("ignore", "Object at manifest.json", UserWarning)  # our JSON beside the hierarchy
    root = zarr.open_group(str(path), mode="r")
    out = {}
    for name, arr in root.arrays():
        out[name] = arr[...]
    for gname, g in root.groups():
        for name, arr in g.arrays():
            out[f"{gname}/{name}"] = arr[...]
        for sname, sg in g.groups():
            for name, arr in sg.arrays():
                out[f"{gname}/{sname}/{name}"] = arr[...]
    return out


def assert_same_store(a, b) -> None:
    """Bit-identical arrays and the same manifest rows (timings aside)."""
    ra, rb = raw_arrays(a), raw_arrays(b)
    assert ra.keys() == rb.keys()
    for k in ra:
        assert ra[k].dtype == rb[k].dtype and ra[k].shape == rb[k].shape and np.array_equal(ra[k], rb[k]), k
    assert manifest_core(a) == manifest_core(b)


def half_sent_then_killed() -> None:
    """A pool task that dies as a worker killed while it sends its result does (the OOM killer, a kill -9): it
    takes the result pipe's lock, writes the start of a message announcing 1,000 bytes, and is killed with the
    lock held.  Uses the internals of CPython's ProcessPoolExecutor (the worker's result queue); skipped by the
    caller when they differ."""
    import multiprocessing as mp
    import signal
    import struct

    result_queue = mp.current_process()._args[1]
    result_queue._wlock.acquire()
    result_queue._writer._send(struct.pack("!i", 1000) + b"partial")  # a header, then 7 of its 1,000 bytes
    os.kill(os.getpid(), signal.SIGKILL)
