"""Reading BVH in a forked child (DataLoader workers, mp.Pool) after the parent read a big file."""

from __future__ import annotations

import multiprocessing as mp
import sys

import numpy as np
import pytest

from quatrig import FrameClip, Skeleton
from quatrig.io import bvh
from quatrig.io.bvh import _numbers
from quatrig.quat import from_euler


def big_text(n_frames: int, n_joints: int = 8, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    sk = Skeleton(
        [f"j{k}" for k in range(n_joints)], list(range(-1, n_joints - 1)), np.tile([0.0, 10.0, 0.0], (n_joints, 1))
    )
    rot = from_euler(rng.uniform(-170, 170, (n_frames, n_joints, 3)), "ZXY", degrees=True)
    return bvh.to_text(FrameClip(sk, rot, fps=60), rotation_order="ZXY")


def _frames_in_child(path: str) -> int:
    return len(bvh.read(path))


@pytest.mark.skipif(not hasattr(mp, "get_context") or sys.platform == "win32", reason="needs fork")
def test_read_in_fork_child_after_parent_read_big_file(tmp_path, monkeypatch):
    # the parent's read must go through the threaded, chunked numba scan (≥ PARALLEL_MIN_BYTES)
    monkeypatch.setattr(_numbers, "PARALLEL_MIN_BYTES", 1 << 16)
    monkeypatch.setattr(_numbers, "NUMBA_MIN_BYTES", 1 << 12)
    path = tmp_path / "big.bvh"
    path.write_text(big_text(2000))
    assert path.stat().st_size > 1 << 17
    assert len(bvh.read(path)) == 2000
    with mp.get_context("fork").Pool(2) as pool:
        got = pool.map_async(_frames_in_child, [str(path)] * 3).get(timeout=60)
    assert got == [2000] * 3
