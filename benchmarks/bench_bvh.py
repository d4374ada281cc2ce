"""BVH load speed: MB/s from text to a quaternion clip, against the peers.

A 31-joint (96 channels), 10,000-frame file is generated (CMU-like layout:
root pos XYZ + rot ZYX, other joints rot ZYX, values printed ``%.6f`` as
Blender writes them), about 9 MB.  Peers: upc-pymotion (to quaternions with
``get_data()``), bvhio (``readAsBvh``, which makes glm quaternions), fairmotion
(``bvh.load`` + ``conversions.R2Q``), the ``bvh`` 0.3 package (tokenizing
only) and ``np.loadtxt`` on the motion block alone.  The slow peers run on the
first 1,000 frames of the same file (MB/s does not depend on the length).
Every row is the best of ``--repeat`` runs (3) after a warm-up run.  A second
table times the same motion written in exponent notation (``1.234560e+01``, as
Bandai-Namco's ``e-06`` values).  Last, first-call latencies in a fresh process
(import + read, then the first FK), with a warm and with a cold numba cache.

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


def exponent_text(text: str) -> str:
    """The same file with every motion value in exponent notation (``1.234560e+01``, Bandai-Namco style ``e-06``)."""
    head, _, body = text.partition("Frame Time:")
    first, _, rest = body.partition("\n")
    rows = ["\t".join(f"{float(v):.6e}" for v in line.split()) for line in rest.splitlines() if line.strip()]
    return head + "Frame Time:" + first + "\n" + "\n".join(rows) + "\n"


_FIRST_CALL = """
import sys, time
t0 = time.perf_counter()
from quatrig.io import bvh
clip = bvh.read(sys.argv[1])
t1 = time.perf_counter()
clip.world_positions()
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def first_call(path, cache_dir: str | None = None) -> tuple[float, float]:
    """Seconds of ``import + read`` and then of the first FK, in a fresh process (numba cache as given)."""
    import subprocess

    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT_DIR / "src") + os.pathsep + env.get("PYTHONPATH", "")
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _FIRST_CALL, str(path)], capture_output=True, text=True, env=env,
                         timeout=600, check=True).stdout.split()  # fmt: skip
    return float(out[0]), float(out[1])


def _row(name, factory, path, frames, repeat, note) -> dict:
    size = os.path.getsize(path)
    try:
        fn = factory(path)
        fn()  # warm-up (and the import)
        sec = _best(fn, repeat)
        return {"name": name, "mbps": size / sec / 1e6, "sec": sec, "size": size, "note": note, "frames": frames}
    except Exception as exc:  # a peer that fails is reported, not fatal
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0][:60]
        return {"name": name, "mbps": None, "note": f"n/a ({reason})", "size": size}


def _table(title: str, rows: list[dict]) -> None:
    print(title)
    print(f"{'library':<14} {'frames':>7} {'seconds':>9} {'MB/s':>9} {'quatrig ×':>10}  what is timed")
    ours = rows[0]["mbps"]
    for r in rows:
        if r["mbps"] is None:
            print(f"{r['name']:<14} {'':>7} {'':>9} {'n/a':>9} {'':>10}  {r['note']}")
            continue
        ratio = ours / r["mbps"] if ours else float("nan")
        print(f"{r['name']:<14} {r['frames']:>7} {r['sec']:>9.4f} {r['mbps']:>9.2f} {ratio:>10.1f}  {r['note']}")


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10_000)
    ap.add_argument("--short-frames", type=int, default=1_000, help="frames for the slow peers")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs, for every peer (after a warm-up)")
    ap.add_argument("--no-first-call", action="store_true", help="skip the fresh-process first-call timings")
    args = ap.parse_args(argv if argv is not None else [])
    rows, exp_rows = [], []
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
        exp_path = Path(tmp) / "bench_31j_exponents.bvh"
        exp_path.write_text(exponent_text(text))
        from quatrig.io.bvh import read

        read(long_path)  # compile / load the numba cache outside the timing
        for name, factory, short, note in PEERS:
            path, frames = (short_path, args.short_frames) if short else (long_path, args.frames)
            rows.append(_row(name, factory, path, frames, args.repeat, note))
        for name, factory, short, note in PEERS:
            if not short:  # the slow peers' speed does not depend on the number style
                exp_rows.append(_row(name, factory, exp_path, args.frames, args.repeat, note))
        firsts = None
        if not args.no_first_call:
            small = Path(tmp) / "small.bvh"
            small.write_text(generate(100))
            cold = Path(tmp) / "numba_cache"
            firsts = {
                "small file (100 frames), warm numba cache": first_call(small),
                f"{long_path.stat().st_size / 1e6:.0f} MB file, warm numba cache": first_call(long_path),
                f"{long_path.stat().st_size / 1e6:.0f} MB file, cold numba cache": first_call(long_path, str(cold)),
            }
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(machine: {os.cpu_count()} cores, load average {load:.1f} while running: other work slows every row; "
          f"every row is the best of {args.repeat} runs after one warm-up run)")  # fmt: skip
    _table(f"BVH load, 31 joints × 96 channels, generated file {rows[0]['size'] / 1e6:.1f} MB, values '%.6f' "
           f"({args.frames} frames; bvhio and fairmotion on the first {args.short_frames})", rows)  # fmt: skip
    _table(f"Same motion, every value in exponent notation '%.6e' ({exp_rows[0]['size'] / 1e6:.1f} MB)", exp_rows)
    if firsts:
        print("First call in a fresh process (import quatrig.io.bvh + read; then the first world_positions):")
        for what, (t_read, t_fk) in firsts.items():
            print(f"  {what:<42} read {t_read:6.2f} s   FK {t_fk:6.2f} s")
    return rows + exp_rows


if __name__ == "__main__":
    main(sys.argv[1:])
