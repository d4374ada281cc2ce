"""Skinning speed: a 10,000-vertex, 4-influence mesh over 1,000 frames (vertex-frames per second).

quatrig's ``SkinnedMesh.deform`` (numba kernels) for LBS and DQS, float64 and float32 output,
beside two numpy peers:

- numpy einsum LBS written the smplx way: dense (V, J) weights blend the 4×4 joint matrices of
  every vertex (``T = einsum('vj,fjab->fvab')``), then ``v' = T · [v; 1]``;
- a vectorized numpy DQS: gather each influence's dual quaternion, align signs to the pivot, sum,
  normalize, transform (quatrig's own numpy path, ``mesh._kernels.dqs_np``).

The peers run on a slice of the frames (their cost per frame does not depend on the count), and
every result is checked against quatrig's.  Run alone: ``python benchmarks/bench_skin.py``
(``--quick``, or QUATRIG_BENCH_QUICK=1: 100 frames).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _setup(n_vertices: int, n_frames: int, n_joints: int = 24, seed: int = 0):
    from quatrig import Skeleton, quat
    from quatrig.mesh import SkinnedMesh

    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, n_joints)]
    sk = Skeleton([f"j{j}" for j in range(n_joints)], parents, rng.normal(scale=0.2, size=(n_joints, 3)))
    joints = np.stack([rng.choice(n_joints, 4, replace=False) for _ in range(n_vertices)])
    weights = rng.random((n_vertices, 4)) ** 2
    mesh = SkinnedMesh.from_bind_pose(rng.normal(size=(n_vertices, 3)), rng.normal(size=(n_vertices, 3)),
                                      [[0, 1, 2]], joints, weights, sk.fk())  # fmt: skip
    rot = quat.normalize(sk.rest_rotations + 0.4 * rng.normal(size=(n_frames, n_joints, 4)))
    return sk, mesh, sk.fk(rot)


def smplx_lbs(mesh, matrices: np.ndarray) -> np.ndarray:
    """smplx's lbs(): dense weights (V, J) blend 4×4 matrices per vertex, then transform homogeneous vertices."""
    v, nj = mesh.n_vertices, matrices.shape[-3]
    dense = np.zeros((v, nj))
    np.add.at(dense, (np.arange(v)[:, None].repeat(mesh.n_influences, 1), mesh.joints), mesh.weights)
    t = np.einsum("vj,fjab->fvab", dense, matrices)
    homo = np.concatenate([mesh.positions, np.ones((v, 1))], axis=1)
    return np.einsum("fvab,vb->fva", t, homo)[..., :3]


def main(n_vertices: int = 10_000, n_frames: int = 1000, repeat: int = 7) -> list:
    import quatrig
    from quatrig import _kernels as core
    from quatrig.mesh import _kernels as mk

    if os.environ.get("QUATRIG_BENCH_QUICK") == "1" or "--quick" in sys.argv:
        n_frames = 100
    sk, mesh, wp = _setup(n_vertices, n_frames)
    vf = n_vertices * n_frames
    rows = []
    ours = {}
    outs = {}
    nb = None
    if core.numba_enabled():
        from quatrig.dualquat._kernels import numba_module

        nb = numba_module()
    threads = nb.get_num_threads() if nb else 1
    jobs = {}
    for method in ("lbs", "dqs"):
        for dt in (np.float64, np.float32):
            out = np.empty((n_frames, n_vertices, 3), dt)
            mesh.deform(wp, method, dtype=dt, out=out)  # compile / load the kernel
            # the kernel alone (skinning transforms precomputed), on every thread and on one; the whole call
            if method == "lbs":
                x = np.ascontiguousarray(mesh.skin_matrices(wp)[..., :3, :], dt)

                def kernel(x=x, out=out):
                    mk.lbs_nb(x, mesh.positions, None, mesh.joints, mesh.weights, out, None)
            else:
                q = np.ascontiguousarray(mesh.skin_dualquats(wp), dt)

                def kernel(q=q, out=out):
                    mk.dqs_nb(q, mesh.positions, None, mesh.joints, mesh.weights, mesh.pivots, out, None)

            def one_thread(kernel=kernel):
                nb.set_num_threads(1)
                try:
                    kernel()
                finally:
                    nb.set_num_threads(threads)

            jobs[method, np.dtype(dt).name] = (kernel, one_thread if nb is not None and threads > 1 else None,
                                               lambda m=method, d=dt, out=out: mesh.deform(wp, m, dtype=d, out=out),
                                               out)  # fmt: skip
    # the rows interleaved, run after run: a load swing on the shared machine hits every row alike
    best = {key: [np.inf, np.inf, np.inf] for key in jobs}
    cpu = {key: np.inf for key in jobs}  # deform(): process CPU seconds (all threads) of the cheapest run
    for _ in range(repeat):
        for key, fns in jobs.items():
            for i, fn in enumerate(fns[:3]):
                if fn is not None:
                    c0 = time.process_time()
                    best[key][i] = min(best[key][i], _best(fn, 1))
                    if i == 2:
                        cpu[key] = min(cpu[key], time.process_time() - c0)
    for key, (t_all, t_one, t_call) in best.items():
        ours[key] = (vf / t_all, vf / t_one, vf / t_call)
        outs[key] = jobs[key][3]
    # peers on a slice of the frames
    pf = min(n_frames, 20)
    sub = quatrig.WorldPose(wp.rotations[:pf], wp.positions[:pf])
    mats = mesh.skin_matrices(sub)
    t_smplx = _best(lambda: smplx_lbs(mesh, mats), repeat)
    assert np.allclose(smplx_lbs(mesh, mats), outs["lbs", "float64"][:pf], atol=1e-9)
    q = mesh.skin_dualquats(sub)
    dq_out = np.empty((pf, n_vertices, 3))
    t_npdqs = _best(lambda: mk.dqs_np(q, mesh.positions, None, mesh.joints, mesh.weights, mesh.pivots, dq_out, None),
                    repeat)  # fmt: skip
    assert np.allclose(dq_out, outs["dqs", "float64"][:pf], atol=1e-9)
    peer = {"lbs": pf * n_vertices / t_smplx, "dqs": pf * n_vertices / t_npdqs}
    load = os.getloadavg()
    layer = "?"
    try:
        layer = nb.threading_layer()
    except Exception:
        pass
    print(f"bench_skin: {n_vertices:,} vertices × 4 influences, {len(sk)} joints, {n_frames:,} frames; numba "
          f"{threads} threads (layer {layer}); load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on "
          f"{os.cpu_count()} cores")  # fmt: skip
    print()
    head = ("method", "output", f"kernel {threads} threads", "kernel 1 thread", "deform()", "numpy peer",
            "best kernel / peer")  # fmt: skip
    lines = []
    for (method, dt), (ra, r1, rc) in ours.items():
        name = "einsum LBS, smplx way" if method == "lbs" else "vectorized DQS"
        best = max(ra, r1 if np.isfinite(r1) else 0)
        one = f"{r1 / 1e6:.1f}" if r1 > 0 else "n/a"
        lines.append((method.upper(), dt, f"{ra / 1e6:.1f}", one, f"{rc / 1e6:.1f}",
                      f"{peer[method] / 1e6:.2f} ({name})", f"{best / peer[method]:.0f}×"))  # fmt: skip
        rows.append((method, dt, ra, r1, rc, peer[method]))
    widths = [max(len(str(r[i])) for r in [head, *lines]) for i in range(len(head))]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in lines:
        print("| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) + " |")
    ratio = {m: ours[m, "float32"][2] / ours[m, "float64"][2] for m in ("lbs", "dqs")}
    print()
    print(f"deform() float32 / float64: LBS {ratio['lbs']:.2f}, DQS {ratio['dqs']:.2f} (target ≥ 1)")
    per_cpu = {k: vf / c / 1e6 for k, c in cpu.items()}
    print(
        "deform() per CPU second (M vertex-frames; what the work costs however busy the machine is): "
        + ", ".join(f"{m.upper()} {d} {per_cpu[m, d]:.1f}" for m, d in per_cpu)
        + f"; float32 / float64: LBS {per_cpu['lbs', 'float32'] / per_cpu['lbs', 'float64']:.2f}, "
        f"DQS {per_cpu['dqs', 'float32'] / per_cpu['dqs', 'float64']:.2f}"
    )
    print(f"M vertex-frames/s, the best of {repeat} runs (rows interleaved). kernel: the numba kernel alone on "
          f"precomputed skinning transforms; deform(): the whole call (skin matrices / dual quaternions of the "
          f"{n_frames} poses included). "
          f"Peers on {pf} frames (same per-frame cost), checked equal to quatrig's.")  # fmt: skip
    return rows


if __name__ == "__main__":
    main()
