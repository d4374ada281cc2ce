"""Animation sampling speed: a 31-joint clip, 1,000 keys per joint, sampled at 100,000 times.

Reports samples·joints per second for quatrig (linear, cubic, step, and a dense FrameClip)
beside scipy's ``Slerp`` on the same keys (one Slerp per joint), and the ratio.
Run alone: ``python benchmarks/bench_anim.py``.
"""

from __future__ import annotations

import time

import numpy as np


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(n_keys: int = 1000, n_times: int = 100_000, repeat: int = 3) -> list[tuple[str, float, float]]:
    from scipy.spatial.transform import Rotation, Slerp

    from quatrig import quat
    from quatrig.anim import FrameClip, KeyframeClip, Track
    from quatrig.figures import humanoid

    rng = np.random.default_rng(0)
    sk = humanoid()
    nj = len(sk)
    times = np.cumsum(rng.uniform(0.01, 0.05, (nj, n_keys)), axis=1)
    keys = quat.unroll(quat.normalize(np.cumsum(rng.normal(scale=0.1, size=(n_keys, nj, 4)), axis=0) + [4, 0, 0, 0]))
    span = (times[:, 0].max(), times[:, -1].min())
    t = np.sort(rng.uniform(*span, n_times))
    clips = {
        kind: KeyframeClip(sk, {j: Track(times[j], keys[:, j], kind) for j in range(nj)}) for kind in
        ("linear", "cubic", "step")
    }  # fmt: skip
    dense = FrameClip(sk, keys, fps=30.0)
    t_dense = np.sort(rng.uniform(dense.start, dense.end, n_times))
    slerps = [Slerp(times[j], Rotation.from_quat(quat.to_xyzw(keys[:, j]))) for j in range(nj)]

    def run_scipy():
        return [s(t).as_quat() for s in slerps]

    # correctness on the way: linear equals scipy's Slerp
    ours = clips["linear"].sample(t[:1000]).rotations
    ref = np.stack([quat.from_xyzw(s(t[:1000]).as_quat()) for s in slerps], axis=1)
    assert np.allclose(np.abs(np.sum(ours * ref, axis=-1)), 1, atol=1e-9)

    work = n_times * nj
    rows = []
    sec_scipy = _best(run_scipy, repeat)
    for name, fn in (
        ("quatrig KeyframeClip linear", lambda: clips["linear"].sample(t)),
        ("quatrig KeyframeClip cubic", lambda: clips["cubic"].sample(t)),
        ("quatrig KeyframeClip step", lambda: clips["step"].sample(t)),
        ("quatrig FrameClip (dense, slerp)", lambda: dense.sample(t_dense)),
        ("scipy Slerp (one per joint)", run_scipy),
    ):
        sec = sec_scipy if fn is run_scipy else _best(fn, repeat)
        rows.append((name, work / sec, sec_scipy / sec))
    print(f"\nanim sampling: {nj} joints × {n_keys} keys, {n_times:,} times (best of {repeat})")
    print(f"{'method':<36} {'samples·joints/s':>18} {'× scipy':>8}")
    for name, rate, ratio in rows:
        print(f"{name:<36} {rate:>18,.0f} {ratio:>8.2f}")
    latency(repeat)
    return rows


def latency(repeat: int = 3) -> list[tuple[str, float]]:
    """What a player pays per frame (one time, 31 joints), and keyframe reduction of a long noisy clip."""
    from quatrig import quat
    from quatrig.anim import FrameClip, KeyframeClip, Track
    from quatrig.figures import humanoid

    rng = np.random.default_rng(1)
    sk = humanoid()
    nj = len(sk)
    small = KeyframeClip(sk, {j: Track(np.sort(rng.uniform(0, 3, 10)) + np.arange(10) * 1e-3, quat.random(10, rng))
                              for j in range(nj)})  # fmt: skip
    big = {kind: KeyframeClip(sk, {j: Track(np.arange(1000) * 0.01, quat.random(1000, rng), kind) for j in range(nj)})
           for kind in ("linear", "cubic")}  # fmt: skip
    for c in big.values():
        c.sample(0.5)  # first call builds the per-track caches
    n = 6000
    noisy = FrameClip(sk, quat.normalize(np.tile([1.0, 0, 0, 0], (n, nj, 1)) + rng.normal(scale=0.05, size=(n, nj, 4))),
                      fps=120)  # fmt: skip
    noisy.reduce(0.01)  # warm-up (numba FK compilation, caches)
    rows = []
    for name, fn, calls in (
        (f"sample 1 time, {nj} linear tracks × 10 keys", lambda: small.sample(1.3), 200),
        (f"sample 1 time, {nj} linear tracks × 1000 keys", lambda: big["linear"].sample(4.2), 200),
        (f"sample 1 time, {nj} cubic tracks × 1000 keys", lambda: big["cubic"].sample(4.2), 50),
        (f"reduce(1 mm) {n} noisy frames × {nj} joints", lambda: noisy.reduce(0.001), 1),
    ):
        sec = _best(lambda fn=fn, calls=calls: [fn() for _ in range(calls)], repeat) / calls
        rows.append((name, sec))
    print(f"\n{'per call':<50} {'ms':>10}")
    for name, sec in rows:
        print(f"{name:<50} {1e3 * sec:>10.3f}")
    return rows


if __name__ == "__main__":
    main()
