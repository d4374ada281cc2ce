"""Retargeting speed: a 10,000-frame CMU clip onto the humanoid and onto a Mixamo-style skeleton.

Frames per second of

- ``quatrig.retarget`` end to end (finding the slots, the plan, source FK, the retarget kernel, root and
  ground, building the clip), and ``RetargetPlan.apply`` (the same with the plan built once),
- the retarget kernel alone (``RetargetPlan.target_rotations`` on the source's world rotations): numba,
  and the numpy path (a loop over joints vectorized over frames),
- a plain numpy per-frame implementation of the same math (a loop over frames, numpy on each frame's
  (J, 4) arrays), the way a script would write it; timed on 300 frames.

The ratios are against the plain per-frame version.  Target: ≥ 1 M frames/s of 31 joints.
Run alone: ``python benchmarks/bench_retarget.py`` (the corpus clip is tiled to 10,000 frames; without
the corpus a synthetic 31-joint motion on a CMU-named skeleton is used).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

CORPUS = Path(os.environ.get("QUATRIG_CORPUS", Path(__file__).resolve().parents[2] / "shared" / "corpus"))


def _best(fn, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _source(n_frames: int):
    import quatrig
    from quatrig.anim import FrameClip

    path = CORPUS / "bvh" / "fairmotion_cmu_01_01.bvh"
    if path.exists():
        clip = quatrig.load(path)
        reps = -(-n_frames // len(clip))
        rot = np.concatenate([clip.rotations] * reps)[:n_frames]
        trans = np.concatenate([clip.translations] * reps)[:n_frames]
        return FrameClip(clip.skeleton, rot, trans, fps=clip.fps, name="cmu_01_01 x tiled"), "fairmotion_cmu_01_01"
    from quatrig.quat import from_axis_angle, mul
    from quatrig.retarget.figures import scheme_skeleton

    sk = scheme_skeleton("lafan1", units=100)
    rng = np.random.default_rng(0)
    t = np.arange(n_frames) / 120
    ang = 0.5 * np.sin(t[:, None] * rng.uniform(1, 4, len(sk)))
    rot = mul(sk.rest_rotations, from_axis_angle(rng.normal(size=(len(sk), 3)), ang))
    return FrameClip(sk, rot, fps=120, name="synthetic"), "synthetic (corpus absent)"


def plain_per_frame(plan, source_world: np.ndarray) -> np.ndarray:
    """The same math as RetargetPlan.target_rotations, one frame at a time with numpy (the reference)."""
    from quatrig.quat import conj, mul, slerp

    nt = len(plan.target)
    out = np.empty((len(source_world), nt, 4))
    for f in range(len(source_world)):
        S = source_world[f]
        world = np.empty((nt, 4))
        for j in range(nt):
            p = plan.parents[j]
            if plan.mode[j] == 0:
                out[f, j] = plan.rest[j]
                world[j] = plan.rest[j] if p < 0 else mul(world[p], plan.rest[j])
                continue
            if plan.mode[j] == 1:
                tj = mul(S[plan.a[j]], plan.K[j])
            else:
                tj = mul(slerp(mul(S[plan.a[j]], plan.Pa[j]), mul(S[plan.b[j]], plan.Pb[j]), plan.w[j]), plan.K[j])
            world[j] = tj
            out[f, j] = tj if p < 0 else mul(conj(world[p]), tj)
    return out


def _rows(tname, tgt, clip, world, n_frames, repeat):
    from quatrig.retarget import RetargetPlan, resolve_mapping, retarget

    src = clip.skeleton
    plan = RetargetPlan(src, tgt, resolve_mapping(src, tgt, "auto"))
    retarget(clip.frames(slice(0, 200)), tgt, verbose=False)  # compile / load the kernels once
    plan.target_rotations(world.rotations[:200], use_numba=True)
    k = 300
    t_plain = _best(lambda: plain_per_frame(plan, world.rotations[:k]), 1) / k * n_frames
    ref = plain_per_frame(plan, world.rotations[:k])
    fast = plan.target_rotations(world.rotations[:k], use_numba=True)
    assert np.allclose(np.abs(np.sum(fast * ref, axis=-1)), 1, atol=1e-12)
    t_nb = _best(lambda: plan.target_rotations(world.rotations, use_numba=True), repeat)
    t_np = _best(lambda: plan.target_rotations(world.rotations, use_numba=False), repeat)
    t_all = _best(lambda: retarget(clip, tgt, verbose=False), max(1, repeat // 2))
    t_apply = _best(lambda: plan.apply(clip), max(1, repeat // 2))
    return [(tname, name, n_frames / sec, t_plain / sec) for name, sec in (
        ("quatrig.retarget end to end", t_all), ("RetargetPlan.apply (plan reused)", t_apply),
        ("retarget kernel, numba", t_nb), ("retarget kernel, numpy path", t_np),
        ("plain numpy per frame", t_plain))]  # fmt: skip


def main(n_frames: int = 10_000, repeat: int = 5) -> list[tuple[str, str, float, float]]:
    from quatrig.figures import humanoid
    from quatrig.retarget.figures import scheme_skeleton

    clip, label = _source(n_frames)
    src = clip.skeleton
    world = src.fk(clip.rotations, clip.translations)
    rows = []
    targets = {"humanoid (31 joints)": humanoid(),
               "Mixamo-style, cm, A-pose (27 joints)": scheme_skeleton("mixamo", a_pose=45, units=100,
                                                                       rest_rotations=True)}  # fmt: skip
    for tname, tgt in targets.items():
        rows += _rows(tname, tgt, clip, world, n_frames, repeat)
    load = os.getloadavg()
    print(f"Retargeting {n_frames:,} frames of {label} ({len(src)} joints incl. end sites); "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")  # fmt: skip
    print(f"| {'target':38s} | {'implementation':32s} | {'frames/s':>12s} | {'× plain':>8s} |")
    print(f"|{'-' * 40}|{'-' * 34}|{'-' * 14}|{'-' * 10}|")
    for tname, name, fps, ratio in rows:
        print(f"| {tname:38s} | {name:32s} | {fps:12,.0f} | {ratio:8.1f} |")
    return rows


if __name__ == "__main__":
    main()
