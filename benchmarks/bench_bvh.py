"""BVH load speed: MB/s from text to a quaternion clip, against the peers.

A 31-joint (96 channels), 10,000-frame file is generated (CMU-like layout:
root pos XYZ + rot ZYX, other joints rot ZYX, values printed ``%.6f`` as
Blender writes them), about 9 MB.  Peers: upc-pymotion (to quaternions with
``get_data()``), bvhio (``readAsBvh``, which makes glm quaternions), fairmotion
(``bvh.load`` + ``conversions.R2Q``), the ``bvh`` 0.3 package (tokenizing
only) and ``np.loadtxt`` on the motion block alone.  The slow peers run on the
first 1,000 frames of the same file (MB/s does not depend on the length).

Run: ``python benchmarks/bench_bvh.py`` (``--frames N`` to change the size).
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT_DIR = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT_DIR / "src"))


def cmu_like_skeleton():
    """31 channel joints (the humanoid's 31, End Sites turned into joints) plus an End Site on each leaf."""
    from quatrig.figures import humanoid
    from quatrig.skeleton import Skeleton

    h = humanoid()
    names = list(h.names)
    parents = list(h.parents)
    offsets = [list(o * 100.0) for o in h.offsets]  # centimetres, like CMU
    ends = [False] * len(names)
    for leaf in h.leaves:
        names.append(h.names[leaf] + "_Tip")
        parents.append(int(leaf))
        offsets.append([0.0, 5.0, 0.0])
        ends.append(True)
    return Skeleton(names, parents, offsets, end_sites=ends)


def generate(n_frames: int = 10_000, seed: int = 0) -> str:
    """BVH text of smooth random motion on :func:`cmu_like_skeleton`."""
    from quatrig.anim import FrameClip
    from quatrig.io.bvh import to_text
    from quatrig.quat import from_euler

    sk = cmu_like_skeleton()
    rng = np.random.default_rng(seed)
    nj = len(sk)
    t = np.arange(n_frames)[:, None, None] / 120.0
    amp = rng.uniform(5, 60, (1, nj, 3))
    freq = rng.uniform(0.2, 2.0, (1, nj, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, nj, 3))
    ang = amp * np.sin(2 * np.pi * freq * t + phase) + rng.normal(0, 0.5, (n_frames, nj, 3))
    rot = from_euler(ang, "ZYX", degrees=True)
    trans = np.broadcast_to(sk.offsets, (n_frames, nj, 3)).copy()
    trans[:, 0] = np.stack([100 * np.sin(t[:, 0, 0]), 90 + 3 * np.sin(5 * t[:, 0, 0]), 50 * t[:, 0, 0]], axis=1)
    clip = FrameClip(sk, rot, trans, fps=120)
    return to_text(clip, rotation_order="ZYX")


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _quatrig(path):
    from quatrig.io.bvh import read

    return lambda: read(path).rotations


def _loadtxt(path):
    text = Path(path).read_text()
    i = text.index("Frame Time:")
    block = text[text.index("\n", i) + 1 :]
    return lambda: np.loadtxt(io.StringIO(block))


def _pymotion(path):
    from pymotion.io.bvh import BVH

    def run():
        b = BVH()
        b.load(str(path))
        return b.get_data()[0]

    return run


def _bvhio(path):
    import bvhio

    return lambda: bvhio.readAsBvh(str(path))


def _fairmotion(path):
    from fairmotion.data import bvh
    from fairmotion.ops import conversions

    return lambda: conversions.R2Q(bvh.load(str(path)).rotations())


def _bvh03(path):
    from bvh import Bvh

    def run():
        with open(path) as fh:
            return Bvh(fh.read()).frames

    return run


#: name, factory, runs on the short file, note
PEERS = [
    ("quatrig", _quatrig, False, "text → FrameClip (quaternions)"),
    ("np.loadtxt", _loadtxt, False, "motion block → floats only"),
    ("upc-pymotion", _pymotion, False, "load + get_data() quaternions"),
    ("bvh 0.3", _bvh03, False, "tokenizing only (frames as strings)"),
    ("bvhio", _bvhio, True, "readAsBvh (glm quaternions)"),
    ("fairmotion", _fairmotion, True, "bvh.load + R2Q quaternions"),
]


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10_000)
    ap.add_argument("--short-frames", type=int, default=1_000, help="frames for the slow peers")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv if argv is not None else [])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        long_path = Path(tmp) / "bench_31j.bvh"
        long_path.write_text(generate(args.frames))
        text = long_path.read_text()
        head, _, body = text.partition("Frame Time:")
        first, _, rest = body.partition("\n")
        short_lines = rest.split("\n")[: args.short_frames]
        short_text = head.replace(f"Frames: {args.frames}", f"Frames: {len(short_lines)}") + "Frame Time:" + first
        short_path = Path(tmp) / "bench_31j_short.bvh"
        short_path.write_text(short_text + "\n" + "\n".join(short_lines) + "\n")
        from quatrig.io.bvh import read

        read(long_path)  # compile / load the numba cache outside the timing
        for name, factory, short, note in PEERS:
            path = short_path if short else long_path
            size = os.path.getsize(path)
            try:
                fn = factory(path)
                fn()  # warm-up (and the import)
                sec = _best(fn, args.repeat if not short else 1)
                rows.append({"name": name, "mbps": size / sec / 1e6, "sec": sec, "size": size, "note": note,
                             "frames": args.short_frames if short else args.frames})  # fmt: skip
            except Exception as exc:  # a peer that fails is reported, not fatal
                reason = f"{type(exc).__name__}: {exc}".splitlines()[0][:60]
                rows.append({"name": name, "mbps": None, "note": f"n/a ({reason})", "size": size})
    ours = rows[0]["mbps"]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(machine: {os.cpu_count()} cores, load average {load:.1f} while running: other work slows every row)")
    print(f"BVH load, 31 joints × 96 channels, generated file {rows[0]['size'] / 1e6:.1f} MB "
          f"({args.frames} frames; slow peers on the first {args.short_frames})")  # fmt: skip
    print(f"{'library':<14} {'frames':>7} {'seconds':>9} {'MB/s':>9} {'quatrig ×':>10}  what is timed")
    for r in rows:
        if r["mbps"] is None:
            print(f"{r['name']:<14} {'':>7} {'':>9} {'n/a':>9} {'':>10}  {r['note']}")
            continue
        ratio = ours / r["mbps"] if ours else float("nan")
        print(f"{r['name']:<14} {r['frames']:>7} {r['sec']:>9.4f} {r['mbps']:>9.2f} {ratio:>10.1f}  {r['note']}")
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
