"""Retargeting speed: a 10,000-frame CMU clip onto the humanoid and onto a Mixamo-style skeleton.

Frames per second of

- ``quatrig.retarget(clip, target)``, the whole call a user makes: *first call on the pair* (the slots, the
  mapping and the plan are built; the kernel is already loaded, as after any earlier call in the process)
  and *warm* (the plan of the pair is cached: only the frames are paid for), on every core and on one
  thread, with every result kept (so each call writes fresh memory and pays its page faults, as a script
  that keeps all its clips does; the other rows drop each result, as a loop that saves and moves on), and
  on the numpy path (``QUATRIG_NUMBA=0``, what a process that has not imported numba runs for
  clips under ~2 M joint-frames);
- ``plan(clip)``, the reusable plan (``quatrig.retarget.plan(source_skeleton, target)``);
- the retarget kernel alone on precomputed source world rotations (``RetargetPlan.target_rotations``);
- a plain numpy per-frame implementation of the per-frame job (source FK, the target's rotations, the
  root placed from the source's), a loop over frames with numpy on each frame's (J, ·) arrays, the way a
  script would write it; timed on 300 frames and checked against ``retarget(..., ground=False,
  stance=False)`` on them (it does neither the ground nor the stance correction, which ``retarget`` does).

Ratios are against the plain per-frame version.  Target: ≥ 1 M frames/s of 31 joints.  Best of several
runs (the machine is shared: the load average is printed).  Run alone: ``python benchmarks/bench_retarget.py``
(the corpus clip is tiled to 10,000 frames; without the corpus a synthetic motion on a LAFAN1-named
skeleton is used).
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


def plain_per_frame(plan, rotations: np.ndarray, translations: np.ndarray):
    """The whole retargeting, one frame at a time with numpy (the reference): source FK, the target's local
    rotations (the same math as the plan), the root placed from the source's hip joints, scaled."""
    from quatrig.quat import conj, mul, rotate, slerp

    src, nt = plan.source, len(plan.target)
    out = np.empty((len(rotations), nt, 4))
    trans = np.empty((len(rotations), nt, 3))
    j0, par0 = plan.root_index, plan.parents[plan.root_index]
    for f in range(len(rotations)):
        sw, sp = np.empty((len(src), 4)), np.empty((len(src), 3))
        for j in range(len(src)):  # source FK
            p = src.parents[j]
            if p < 0:
                sw[j], sp[j] = rotations[f, j], translations[f, j]
            else:
                sw[j], sp[j] = mul(sw[p], rotations[f, j]), sp[p] + rotate(sw[p], translations[f, j])
        world = np.empty((nt, 4))
        for j in range(nt):
            p = plan.parents[j]
            if plan.mode[j] == 0:
                out[f, j] = plan.rest[j]
                world[j] = plan.rest[j] if p < 0 else mul(world[p], plan.rest[j])
                continue
            if plan.mode[j] == 1:
                tj = mul(sw[plan.a[j]], plan.K[j])
            else:
                tj = mul(slerp(mul(sw[plan.a[j]], plan.Pa[j]), mul(sw[plan.b[j]], plan.Pb[j]), plan.w[j]), plan.K[j])
            world[j] = tj
            out[f, j] = tj if p < 0 else mul(conj(world[p]), tj)
        trans[f] = plan.target.offsets
        anchor = sp[plan.legs_anchor].mean(axis=0)
        hips = plan.scale * anchor - rotate(world[j0], plan.legs_offset)
        trans[f, j0] = hips if par0 < 0 else rotate(conj(plan.rest_world[par0]), hips - plan.rest_positions[par0])
    return out, trans


def _rows(tname, tgt, clip, n_frames, repeat):
    import numba

    from quatrig.retarget import clear_plans, plan, retarget

    src = clip.skeleton
    rp = plan(src, tgt, verbose=False)
    world = src.fk(clip.rotations, clip.translations)
    retarget(clip.frames(slice(0, 300)), tgt, verbose=False)  # the kernels are loaded (compiled once)
    rp.target_rotations(world.rotations[:300], use_numba=True)
    k = 300
    head = clip.frames(slice(0, k))
    t_plain = _best(lambda: plain_per_frame(rp, head.rotations, head.translations), 1) / k * n_frames
    ref_r, ref_t = plain_per_frame(rp, head.rotations, head.translations)
    ours = retarget(head, tgt, verbose=False, ground=False, stance=False)  # the peer has neither
    assert np.allclose(np.abs(np.sum(ours.rotations * ref_r, axis=-1)), 1, atol=1e-12)
    assert np.allclose(ours.translations, ref_t, atol=1e-9 * np.abs(ref_t).max())

    def first_call():
        clear_plans()
        retarget(clip, tgt, verbose=False)

    def numpy_path():
        os.environ["QUATRIG_NUMBA"] = "0"
        try:
            retarget(clip, tgt, verbose=False)
        finally:
            del os.environ["QUATRIG_NUMBA"]

    # the two-thread rows interleaved round by round (this machine's memory bandwidth drifts by the second:
    # timed one after another, whichever row ran in a slow spell looked slower), best of the rounds each
    rows2 = {"first": first_call, "warm": lambda: retarget(clip, tgt, verbose=False), "plan": lambda: rp(clip),
             "nostance": lambda: retarget(clip, tgt, verbose=False, stance=False)}  # fmt: skip
    best2 = dict.fromkeys(rows2, np.inf)
    for _ in range(2 * repeat):
        for key, fn in rows2.items():
            best2[key] = min(best2[key], _best(fn, 1))
    t_first, t_warm, t_plan, t_nostance = (best2[k] for k in ("first", "warm", "plan", "nostance"))
    # every result kept: each call writes fresh memory (its page faults count, ~17 MB a call); last, since a
    # call after it also starts on fresh memory
    kept: list = []
    t_kept = _best(lambda: kept.append(retarget(clip, tgt, verbose=False)), 2 * repeat)
    kept.clear()
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t_warm1 = _best(lambda: retarget(clip, tgt, verbose=False), 2 * repeat)
        t_nb1 = _best(lambda: rp.target_rotations(world.rotations, use_numba=True), repeat)
    finally:
        numba.set_num_threads(threads)
    t_np = _best(numpy_path, max(2, repeat // 2))
    t_nb = _best(lambda: rp.target_rotations(world.rotations, use_numba=True), repeat)
    names = (
        ("retarget(), first call on the pair", t_first),
        (f"retarget(), warm ({threads} threads)", t_warm),
        ("retarget(), warm, 1 thread", t_warm1),
        ("retarget(), warm, every result kept", t_kept),
        ("retarget(), warm, stance=False", t_nostance),
        ("plan(clip) (plan reused)", t_plan),
        ("retarget(), numpy path", t_np),
        ("kernel alone, numba", t_nb),
        ("kernel alone, numba, 1 thread", t_nb1),
        ("plain numpy per frame", t_plain),
    )
    return [(tname, name, n_frames / sec, t_plain / sec) for name, sec in names]


def main(n_frames: int = 10_000, repeat: int = 5) -> list[tuple[str, str, float, float]]:
    from quatrig.figures import humanoid
    from quatrig.retarget.figures import scheme_skeleton

    clip, label = _source(n_frames)
    src = clip.skeleton
    rows = []
    targets = {"humanoid (31 joints)": humanoid(),
               "Mixamo-style, cm, A-pose (27 joints)": scheme_skeleton("mixamo", a_pose=45, units=100,
                                                                       rest_rotations=True)}  # fmt: skip
    load0 = os.getloadavg()
    for tname, tgt in targets.items():
        rows += _rows(tname, tgt, clip, n_frames, repeat)
    load = os.getloadavg()
    print(f"Retargeting {n_frames:,} frames of {label} ({len(src)} joints incl. end sites); load average "
          f"{load0[0]:.2f} at the start, {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end, on "
          f"{os.cpu_count()} cores")  # fmt: skip
    print(f"| {'target':38s} | {'implementation':36s} | {'frames/s':>12s} | {'× plain':>8s} | ≥ 1 M |")
    print(f"|{'-' * 40}|{'-' * 38}|{'-' * 14}|{'-' * 10}|-------|")
    for tname, name, fps, ratio in rows:
        print(f"| {tname:38s} | {name:36s} | {fps:12,.0f} | {ratio:8.0f} | {'yes' if fps >= 1e6 else 'no':5s} |")
    return rows


if __name__ == "__main__":
    main()
