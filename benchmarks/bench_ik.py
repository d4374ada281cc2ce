"""IK speed and convergence: two-bone over 100,000 targets, FABRIK and CCD on a 10-joint chain.

Reports solves per second for quatrig (numba kernels and the numpy path) beside a plain
one-target-at-a-time numpy FABRIK and ikpy (a Python IK library: scipy optimizer over URDF chains,
three revolute links per ball joint), and an iterations-to-tolerance table of FABRIK against CCD
as in the FABRIK paper (Aristidou & Lasenby 2011), on 1,000 targets from random poses and 1,000
uniform in the reach ball, tolerance 1e-4 of the chain's length, at most 100 iterations.
Run alone: ``python benchmarks/bench_ik.py`` (``--quick`` for fewer targets).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np


def _best(fn, repeat: int = 3) -> tuple[float, float]:
    """(best wall seconds, CPU seconds of that run: all threads of the process)."""
    best, cpu = np.inf, np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, c = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best, cpu = wall, c
    return best, cpu


def _numpy_only(fn):
    def run():
        old = os.environ.get("QUATRIG_NUMBA")
        os.environ["QUATRIG_NUMBA"] = "0"
        try:
            return fn()
        finally:
            if old is None:
                del os.environ["QUATRIG_NUMBA"]
            else:
                os.environ["QUATRIG_NUMBA"] = old

    return run


def snake(n: int = 10, seed: int = 0):
    from quatrig.skeleton import Skeleton

    rng = np.random.default_rng(seed)
    offs = np.zeros((n + 1, 3))
    offs[1:] = rng.normal(size=(n, 3))
    offs[1:] /= np.linalg.norm(offs[1:], axis=1, keepdims=True)
    return Skeleton([f"j{i}" for i in range(n + 1)], [-1] + list(range(n)), offs)


def snake_limits(sk):
    """Limits on every joint of the snake but its tip: elliptical cones with a twist range, hinges about two
    axes, circular cones (as tests/ik/test_solve.py's limited chain)."""
    from quatrig import ik

    specs = {}
    for i, name in enumerate(sk.names[:-1]):
        if i % 3 == 0:
            specs[name] = ik.cone((0.5, 0.8), twist=(-0.3, 0.3))
        elif i % 3 == 1:
            specs[name] = ik.hinge([1, 0, 0] if i % 2 else [0, 0, 1], -1.2, 1.2)
        else:
            specs[name] = ik.cone(0.6, twist=(-0.4, 0.4))
    return ik.Limits(sk, specs)


def pose_targets(sk, k: int, seed: int) -> np.ndarray:
    import quatrig

    return sk.world_positions(quatrig.quat.random((k, len(sk)), rng=seed))[:, -1]


def ball_targets(sk, k: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    reach = np.linalg.norm(sk.offsets[1:], axis=1).sum()
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * reach * rng.uniform(0, 1, (k, 1)) ** (1 / 3)


def plain_fabrik(points: np.ndarray, lengths: np.ndarray, target: np.ndarray, tol: float, max_iter: int = 100):
    """The textbook FABRIK, one target at a time, numpy vectors (the usual Python implementation)."""
    p = points.copy()
    base = p[0].copy()
    if np.linalg.norm(target - base) >= lengths.sum():
        u = (target - base) / np.linalg.norm(target - base)
        return base + np.concatenate([[0.0], np.cumsum(lengths)])[:, None] * u, 1
    for k in range(max_iter):
        if np.linalg.norm(p[-1] - target) <= tol:
            return p, k
        p[-1] = target
        for i in range(len(p) - 2, -1, -1):
            r = np.linalg.norm(p[i + 1] - p[i])
            p[i] = (1 - lengths[i] / r) * p[i + 1] + lengths[i] / r * p[i]
        p[0] = base
        for i in range(len(p) - 1):
            r = np.linalg.norm(p[i + 1] - p[i])
            p[i + 1] = (1 - lengths[i] / r) * p[i] + lengths[i] / r * p[i + 1]
    return p, max_iter


def _ikpy_version() -> str:
    try:
        from importlib.metadata import version

        return version("ikpy")
    except Exception:
        return ""


def ikpy_chain(sk):
    from ikpy.chain import Chain
    from ikpy.link import OriginLink, URDFLink

    links = [OriginLink()]
    for j in range(len(sk) - 1):
        off = sk.offsets[j] if j else np.zeros(3)
        for a, axis in enumerate(np.eye(3)):
            links.append(URDFLink(name=f"j{j}_{a}", origin_translation=off if a == 0 else np.zeros(3),
                                  origin_orientation=np.zeros(3), rotation=axis))  # fmt: skip
    links.append(URDFLink(name="tip", origin_translation=sk.offsets[-1], origin_orientation=np.zeros(3),
                          rotation=None, joint_type="fixed"))  # fmt: skip
    mask = [False] + [True] * (len(links) - 2) + [False]
    return Chain(links, active_links_mask=mask)


def main(quick: bool = False) -> None:
    import warnings

    import quatrig
    from quatrig import ik
    from quatrig.skeleton import Skeleton

    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    rows = []

    # -------------------------------------------------------------- two-bone
    n2 = 20_000 if quick else 100_000
    leg = Skeleton(["hip", "knee", "foot"], [-1, 0, 1], [[0, 0, 0], [0, -0.45, 0], [0, -0.42, 0]])
    rng = np.random.default_rng(0)
    tg = rng.normal(size=(n2, 3)) * 0.4 + [0, -0.4, 0.1]
    pole = np.array([0.0, -0.3, 1.0])
    rot = np.broadcast_to(leg.rest_rotations, (n2, 3, 4))
    r = ik.two_bone(leg, rot, "foot", tg, pole)  # compile / load the kernel
    d = np.linalg.norm(tg, axis=1)
    ok = (d <= 0.87) & (d >= 0.03)
    assert np.allclose(leg.world_positions(r)[ok, 2], tg[ok], atol=1e-9)

    buf = np.empty((n2, 3, 4))

    def two(numpy: bool = False, out=None):
        run = lambda: ik.two_bone(leg, rot, "foot", tg, pole, out=out)  # noqa: E731
        if numpy:
            return _best(_numpy_only(run), 1)
        for _ in range(5):  # steady state: TBB's threads and the kernel's pages warm (16 ms a run)
            run()
        return _best(run, 10)

    assert np.array_equal(ik.two_bone(leg, rot, "foot", tg, pole, out=buf), r)
    tb = [
        ("two-bone, quatrig (numba), a new array per call", n2, *two()),
        ("two-bone, quatrig (numba), out= preallocated", n2, *two(out=buf)),
        ("two-bone, quatrig (numpy path)", n2, *two(numpy=True)),
    ]
    try:
        chain = ikpy_chain(leg)
        k_ikpy = 5 if quick else 20
        t0, c0 = time.perf_counter(), time.process_time()
        errs = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for t in tg[ok][:k_ikpy]:
                q = chain.inverse_kinematics(t)
                errs.append(np.linalg.norm(chain.forward_kinematics(q)[:3, 3] - t))
        tb.append((f"ikpy {_ikpy_version()} on the same leg, one target at a time (median error {np.median(errs):.0e})",
                   k_ikpy, time.perf_counter() - t0, time.process_time() - c0))  # fmt: skip
    except ImportError:
        tb.append(("ikpy (not installed)", 0, float("nan"), float("nan")))

    # -------------------------------------------------------------- FABRIK / CCD on 10 joints
    sk = snake(10)
    nf = 2_000 if quick else 10_000
    tg = pose_targets(sk, nf, 1)
    res = ik.solve(sk, None, {"j10": tg})  # compile / load
    rows.append(("FABRIK 10 joints, quatrig (numba)", nf, *_best(lambda: ik.solve(sk, None, {"j10": tg}), 10)))
    conv = float(res.converged.mean())
    rows.append(("FABRIK 10 joints, quatrig (numpy path)", nf,
                 *_best(_numpy_only(lambda: ik.solve(sk, None, {"j10": tg})), 1)))  # fmt: skip
    ik.solve(sk, None, {"j10": tg}, method="ccd")  # compile / load
    rows.append(("CCD 10 joints, quatrig (numba)", nf, *_best(lambda: ik.solve(sk, None, {"j10": tg}, method="ccd"))))
    nc = nf // 5
    ccd_np = _numpy_only(lambda: ik.solve(sk, None, {"j10": tg[:nc]}, method="ccd"))
    rows.append(("CCD 10 joints, quatrig (numpy path)", nc, *_best(ccd_np, 1)))
    pts = sk.world_positions()
    lengths = np.linalg.norm(sk.offsets[1:], axis=1)
    tol = 1e-4 * lengths.sum()
    k_plain = 100 if quick else 300
    t0, c0 = time.perf_counter(), time.process_time()
    for t in tg[:k_plain]:
        plain_fabrik(pts, lengths, t, tol)
    rows.append(("FABRIK 10 joints, plain numpy one target at a time", k_plain, time.perf_counter() - t0,
                 time.process_time() - c0))  # fmt: skip
    try:
        chain = ikpy_chain(sk)
        k_ikpy = 3 if quick else 8
        t0, c0 = time.perf_counter(), time.process_time()
        errs = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for t in tg[:k_ikpy]:
                q = chain.inverse_kinematics(t)
                errs.append(np.linalg.norm(chain.forward_kinematics(q)[:3, 3] - t))
        rows.append((f"ikpy {_ikpy_version()} (median error {np.median(errs):.1e})",
                     k_ikpy, time.perf_counter() - t0, time.process_time() - c0))  # fmt: skip
    except ImportError:
        rows.append(("ikpy (not installed)", 0, float("nan"), float("nan")))

    def table(title, rows):
        ref = rows[0][1] / rows[0][2]
        la = os.getloadavg()
        print(f"\n{title}  [load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
        print(f"{'solver':78s} {'targets':>8s} {'solves/s':>11s} {'per CPU-s':>11s} {'quatrig numba is':>17s}")
        for name, n, wall, cpu in rows:
            rate, per_cpu = n / wall, n / cpu if cpu > 0 else float("nan")
            print(f"{name:78s} {n:8d} {rate:11,.0f} {per_cpu:11,.0f} {ref / rate:15,.1f}x")

    table(f"two-bone IK, {n2:,} targets (a 2-bone leg with a pole; bar: ≥ 5 M solves/s on 2 cores)", tb)
    table(f"10-joint chain to 1e-4 of its length (FABRIK converged {conv:.1%} of random-pose targets)", rows)
    print("(per CPU-s: solves per second of CPU time, all threads: what one idle core would do)")

    # -------------------------------------------------------------- iterations to tolerance
    print("\niterations to 1e-4 of the chain's length (10-joint chain, straight start, at most 100)")
    k_it = 300 if quick else 1000

    def it_row(label, method, timed_res):
        res, wall = timed_res
        it = res.iterations[res.converged]
        fail = 1 - res.converged.mean()
        med = np.median(it) if len(it) else float("nan")
        p90 = np.percentile(it, 90) if len(it) else float("nan")
        mx = it.max() if len(it) else 0
        print(f"{label:24s} {method:36s} {med:7.0f} {p90:5.0f} {mx:5d} {fail:6.1%} {res.converged.size / wall:9,.0f}")

    print(f"{'targets':24s} {'method':36s} {'median':>7s} {'p90':>5s} {'max':>5s} {'fail':>6s} {'solves/s':>9s}")

    def timed(*a, **kw):
        t0 = time.perf_counter()
        res = ik.solve(*a, **kw)
        return res, time.perf_counter() - t0

    for label, t in (
        ("from random poses", pose_targets(sk, k_it, 2)),
        ("uniform in reach ball", ball_targets(sk, k_it, 3)),
    ):
        for method in ("fabrik", "ccd"):
            it_row(label, method, timed(sk, None, {"j10": t}, method=method, max_iterations=100))
    # the same chain with limits on every joint (cones, elliptical cones, hinges), targets reachable within them
    lim = snake_limits(sk)
    k_lim = 150 if quick else 500
    t = sk.world_positions(lim.clamp(quatrig.quat.random((k_lim, len(sk)), rng=4)))[:, -1]
    label = "within limits (limited)"
    for method, name, kw in (
        ("fabrik", "fabrik, no limits", {"limits": False}),
        ("ccd", "ccd, no limits", {"limits": False}),
        ("fabrik", "fabrik + limits, FABRIK alone", {"limits": lim, "fallback": None}),
        ("fabrik", "fabrik + limits, CCD finish (default)", {"limits": lim}),
        ("ccd", "ccd + limits", {"limits": lim}),
    ):
        res = timed(sk, None, {"j10": t}, method=method, max_iterations=100, **kw)
        if kw.get("limits") is not False:
            assert lim.violations(res[0].rotations).max() < 1e-9
        it_row(label, name, res)
    print("(limited solves run numpy over frames, limits inside both FABRIK passes; only large clamps use numba)")
    load = os.getloadavg()
    print(f"\nload average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
