"""BVH load speed: MB/s and values/s from text to a quaternion clip, on realistic inputs, against the peers.

Table 1 — inputs (generated in a temporary folder, never copied; plus the corpus files when
``../shared/corpus`` or ``QUATRIG_CORPUS`` has them):

- ``quatrig.save`` CMU-like: a 31-joint (96 channels), 10,000-frame clip of smooth motion written
  by ``quatrig.save`` (root pos XYZ + rot ZYX, values ``%.6f`` as Blender writes them), ~10 MB;
- ``±180° %.6f``: 10 MB of angles uniform in ±180° on the same skeleton (10-character numbers);
- ``±180° %.6e``: the same values in exponent notation (``-1.234568e+02``, Bandai-Namco style);
- ``±180° %.2f``: the same values with 2 decimals (short numbers: the per-value rate should not
  differ by more than 1.5x between short and long numbers);
- ``±180° repr``: the same values as 17-digit ``repr`` (the Eisel-Lemire step of the scanner);
- corpus: ``fairmotion_cmu_01_01.bvh`` (CMU, 2.1 MB), Bandai-Namco ``dance-short`` (2.4 MB).

Each row: quatrig (numba kernels loaded, as in any process that has imported numba), quatrig's
numpy path (``QUATRIG_NUMBA=0``: what a fresh process uses below 24 MB) and ``np.loadtxt`` on the
motion block alone, measured side by side, best of ``--repeat`` interleaved passes.

Table 2 — the peers on the CMU-like file: upc-pymotion (to quaternions with ``get_data()``), bvhio
(``readAsBvh``), fairmotion (``bvh.load`` + ``conversions.R2Q``), the ``bvh`` 0.3 package (tokenizing
only) and ``np.loadtxt``; the slow peers on the first 1,000 frames (MB/s does not depend on length).

Fresh-process latencies (cold and warm numba cache) are in ``bench_firstcall.py``.

Run: ``python benchmarks/bench_bvh.py`` (``--frames N``, ``--repeat N``, ``--no-peers``).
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


CORPUS = Path(os.environ.get("QUATRIG_CORPUS", ROOT_DIR.parent / "shared" / "corpus"))
#: Corpus files of table 1 (label, file name); rows for missing files are left out.
CORPUS_FILES = [
    ("corpus CMU 01_01 (fairmotion)", "fairmotion_cmu_01_01.bvh"),
    ("corpus Bandai-Namco dance", "bandainamco_dataset-1_dance-short_normal_001.bvh"),
]


def uniform_text(n_bytes: int = 10_000_000, style: str = "%.6f", seed: int = 1) -> str:
    """BVH text on :func:`cmu_like_skeleton` whose motion values are angles uniform in ±180° (positions too).

    ``style`` is a %-format ('%.6f', '%.6e', '%.2f') or 'repr' (17 significant digits); the frame
    count is chosen from the '%.6f' size, so every style holds the same values.
    """
    from quatrig.io.bvh import to_text

    head = to_text(_rest_clip(), rotation_order="ZYX")
    head = head[: head.index("Frames:")]
    n_chan = 96
    n_frames = max(1, n_bytes // (n_chan * 11))
    vals = np.random.default_rng(seed).uniform(-180.0, 180.0, (n_frames, n_chan))
    fmt = repr if style == "repr" else (lambda v: style % v)
    rows = "\n".join(" ".join(fmt(float(v)) for v in row) for row in vals)
    return f"{head}Frames: {n_frames}\nFrame Time: 0.008333\n{rows}\n"


def _rest_clip():
    from quatrig.anim import FrameClip

    sk = cmu_like_skeleton()
    return FrameClip(sk, np.tile(sk.rest_rotations, (1, 1, 1)), fps=120)


def _motion_block(path) -> str:
    text = Path(path).read_text()
    i = text.index("Frame Time:")
    return text[text.index("\n", i) + 1 :]


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def input_rows(paths: list[tuple[str, Path]], repeat: int) -> list[dict]:
    """Table 1: quatrig (numba), quatrig (numpy path), np.loadtxt on each input, interleaved passes."""
    from quatrig.io.bvh import read

    rows = []
    for label, path in paths:
        size = path.stat().st_size
        block = _motion_block(path)
        n_values = len(block.split())
        numba_fn = lambda p=path: read(p)  # noqa: E731
        os.environ["QUATRIG_NUMBA"] = "0"
        try:
            read(path)
        finally:
            os.environ.pop("QUATRIG_NUMBA")
        read(path)  # warm-up of the numba path (kernels already loaded by main)
        best = {"numba": np.inf, "numpy": np.inf, "loadtxt": np.inf}
        for _ in range(repeat):
            best["numba"] = min(best["numba"], _timed(numba_fn))
            os.environ["QUATRIG_NUMBA"] = "0"
            try:
                best["numpy"] = min(best["numpy"], _timed(numba_fn))
            finally:
                os.environ.pop("QUATRIG_NUMBA")
            best["loadtxt"] = min(best["loadtxt"], _timed(lambda b=block: np.loadtxt(io.StringIO(b))))
        rows.append({"input": label, "size": size, "values": n_values, **best})
    return rows


def _input_table(rows: list[dict]) -> None:
    print(f"{'input':<32} {'MB':>6} {'quatrig MB/s':>12} {'M values/s':>10} {'numpy path MB/s':>15} "
          f"{'np.loadtxt MB/s':>15} {'× loadtxt':>9}")  # fmt: skip
    for r in rows:
        mb = r["size"] / 1e6
        print(f"{r['input']:<32} {mb:>6.2f} {mb / r['numba']:>12.0f} {r['values'] / r['numba'] / 1e6:>10.1f} "
              f"{mb / r['numpy']:>15.0f} {mb / r['loadtxt']:>15.0f} {r['loadtxt'] / r['numba']:>9.1f}")  # fmt: skip
    by = {r["input"]: r for r in rows}
    if "±180° %.2f" in by and "±180° %.6f" in by:
        short, long_ = by["±180° %.2f"], by["±180° %.6f"]
        ratio = (short["values"] / short["numba"]) / (long_["values"] / long_["numba"])
        print(f"per-value rate, short (%.2f) / long (%.6f) numbers: {ratio:.2f}×")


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
    ap.add_argument("--frames", type=int, default=10_000, help="frames of the CMU-like file")
    ap.add_argument("--short-frames", type=int, default=1_000, help="frames for the slow peers")
    ap.add_argument("--repeat", type=int, default=5, help="best of this many passes (after a warm-up)")
    ap.add_argument("--no-peers", action="store_true", help="only table 1 (quatrig and np.loadtxt)")
    args = ap.parse_args(argv if argv is not None else [])
    if os.environ.get("QUATRIG_BENCH_QUICK"):
        args.frames, args.repeat = min(args.frames, 2000), min(args.repeat, 3)
    import quatrig

    rows, peer_rows = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        long_path = tmp / "cmu_like_31j.bvh"
        quatrig.save(bvh_clip(args.frames), long_path)
        size = 10_000_000 if not os.environ.get("QUATRIG_BENCH_QUICK") else 2_000_000
        inputs = [("quatrig.save CMU-like, %.6f", long_path)]
        for style, label in (("%.6f", "±180° %.6f"), ("%.6e", "±180° %.6e"), ("%.2f", "±180° %.2f"),
                             ("repr", "±180° repr (17 digits)")):  # fmt: skip
            p = tmp / f"uniform_{len(inputs)}.bvh"
            p.write_text(uniform_text(size, style))
            inputs.append((label, p))
        inputs += [(label, CORPUS / "bvh" / name) for label, name in CORPUS_FILES if (CORPUS / "bvh" / name).is_file()]
        import numba  # noqa: F401 - as in any process that has imported numba: the kernels are used

        from quatrig.io.bvh import read

        read(inputs[1][1])  # compile / load the numba cache outside the timing
        rows = input_rows(inputs, args.repeat)
        if not args.no_peers:
            text = long_path.read_text()
            head, _, body = text.partition("Frame Time:")
            first, _, rest = body.partition("\n")
            short_lines = rest.split("\n")[: args.short_frames]
            short_text = head.replace(f"Frames: {args.frames}", f"Frames: {len(short_lines)}") + "Frame Time:" + first
            short_path = tmp / "cmu_like_31j_short.bvh"
            short_path.write_text(short_text + "\n" + "\n".join(short_lines) + "\n")
            for name, factory, short, note in PEERS:
                path, frames = (short_path, args.short_frames) if short else (long_path, args.frames)
                peer_rows.append(_row(name, factory, path, frames, min(args.repeat, 3), note))
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"(machine: {os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 min) "
          f"while running: other work slows every row; best of {args.repeat} interleaved passes)")  # fmt: skip
    print("BVH text → FrameClip (quaternions): quatrig with numba loaded, its numpy path, np.loadtxt (floats only)")
    _input_table(rows)
    if peer_rows:
        _table(f"\nPeers on the quatrig.save CMU-like file ({peer_rows[0]['size'] / 1e6:.1f} MB, {args.frames} "
               f"frames; bvhio and fairmotion on the first {args.short_frames})", peer_rows)  # fmt: skip
    return rows + peer_rows


def bvh_clip(n_frames: int = 10_000, seed: int = 0):
    """The CMU-like clip of :func:`generate` (before writing)."""
    from quatrig.io.bvh import read

    return read(generate(n_frames, seed), name="cmu_like")


if __name__ == "__main__":
    main(sys.argv[1:])
