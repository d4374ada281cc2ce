"""FABRIK and CCD: reach, straight when unreachable, limits inside, untouched joints, batches, kernels."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quatrig
from quatrig import ik
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid
from quatrig.ik import _kernels
from quatrig.skeleton import Skeleton


def snake(n=10, seed=0):
    rng = np.random.default_rng(seed)
    offs = np.zeros((n + 1, 3))
    offs[1:] = rng.normal(size=(n, 3))
    offs[1:] *= rng.uniform(0.5, 1.5, (n, 1)) / np.linalg.norm(offs[1:], axis=1, keepdims=True)
    return Skeleton([f"j{i}" for i in range(n + 1)], [-1] + list(range(n)), offs)


def reachable_targets(sk, k, seed=1):
    rot = quatrig.quat.random((k, len(sk)), rng=seed)
    return sk.world_positions(rot)[:, -1]


@pytest.mark.parametrize("method", ["fabrik", "ccd"])
def test_reachable_targets_reached(method):
    sk = snake()
    tg = reachable_targets(sk, 200)
    res = ik.solve(sk, None, {"j10": tg}, method=method, max_iterations=200)
    p = sk.world_positions(res.rotations)[:, -1]
    err = np.linalg.norm(p - tg, axis=1)
    assert np.allclose(err, res.error[:, 0], atol=1e-9)
    assert np.mean(res.converged) > 0.95
    assert np.all(err[res.converged] <= res.tolerance * (1 + 1e-9))
    lengths = np.linalg.norm(sk.offsets[1:], axis=1)
    assert res.tolerance == pytest.approx(1e-4 * lengths.sum())
    # bone lengths never change (rotations only)
    pos = sk.world_positions(res.rotations)
    assert np.allclose(np.linalg.norm(np.diff(pos, axis=1), axis=2), lengths)


@pytest.mark.parametrize("method", ["fabrik", "ccd"])
def test_unreachable_straight(method):
    sk = snake(5)
    tg = np.array([[50.0, 0, 0], [0, -40.0, 10.0]])
    res = ik.solve(sk, None, {"j5": tg}, method=method, max_iterations=300)
    pos = sk.world_positions(res.rotations)
    u = tg / np.linalg.norm(tg, axis=1, keepdims=True)
    lengths = np.linalg.norm(sk.offsets[1:], axis=1)
    expect = np.cumsum(lengths)[None, :, None] * u[:, None, :]
    tol = 1e-9 if method == "fabrik" else 1e-3
    assert np.allclose(pos[:, 1:], expect, atol=tol)
    assert not res.converged.any()


def test_numba_and_numpy_fabrik_agree():
    if not quatrig._kernels.numba_enabled():
        pytest.skip("numba not available")
    sk = snake()
    tg = reachable_targets(sk, 300, seed=5)
    tg[:20] *= 30  # some unreachable
    base = sk.world_positions()
    n = len(tg)
    start = np.broadcast_to(base, (n,) + base.shape)
    lengths = np.broadcast_to(np.linalg.norm(sk.offsets[1:], axis=1), (n, 10)).copy()
    b = np.zeros((n, 3))
    a, a_it = start.copy(), np.zeros(n, np.int64)
    c, c_it = start.copy(), np.zeros(n, np.int64)
    _kernels.fabrik_chain(a, tg, lengths, b, 1e-4, 100, a_it, numba=True)
    _kernels.fabrik_chain(c, tg, lengths, b, 1e-4, 100, c_it, numba=False)
    assert np.array_equal(a_it, c_it)
    assert np.allclose(a, c, atol=1e-12)


def test_limits_never_violated_and_untouched_joints_identical():
    sk = humanoid()
    rng = np.random.default_rng(3)
    start = sk.limits.clamp(quatrig.quat.random((60, len(sk)), rng=rng) * [1, 0.2, 0.2, 0.2])
    start = start / np.linalg.norm(start, axis=-1, keepdims=True)
    goal = sk.limits.clamp(quatrig.quat.random((60, len(sk)), rng=rng) * [1, 0.4, 0.4, 0.4])
    goal = goal / np.linalg.norm(goal, axis=-1, keepdims=True)
    arms = sk.subtree("LeftShoulder") + sk.subtree("RightShoulder")
    goal_pose = start.copy()
    goal_pose[:, arms] = goal[:, arms]  # reachable within the limits
    wp = sk.world_positions(goal_pose)
    tg = {"LeftHand": wp[:, sk.index("LeftHand")], "RightHand": wp[:, sk.index("RightHand")]}
    for method in ("fabrik", "ccd"):
        res = ik.solve(sk, start, tg, method=method, root="Chest")
        v = sk.limits.violations(res.rotations)
        assert v.max() < 1e-7, (method, v.max())
        inside = set(sk.chain("Chest", "LeftHand")) | set(sk.chain("Chest", "RightHand"))
        inside -= {sk.index("LeftHand"), sk.index("RightHand")}
        outside = [j for j in range(len(sk)) if j not in inside]
        assert np.array_equal(res.rotations[:, outside], start[:, outside])
        assert np.median(res.error) < 0.005, (method, np.median(res.error))


def test_sub_bases_two_hands_and_head():
    sk = humanoid()
    pos = sk.world_positions()
    tg = {"LeftHand": pos[sk.index("LeftHand")] + [-0.3, -0.3, 0.3],
          "RightHand": pos[sk.index("RightHand")] + [0.3, -0.3, 0.3],
          "Head": pos[sk.index("Head")] + [0.0, -0.05, 0.1]}  # fmt: skip
    res = ik.solve(sk, None, tg, root="Hips", limits=False, max_iterations=200)
    assert res.converged, res
    p = sk.world_positions(res.rotations)
    for name, t in tg.items():
        assert np.linalg.norm(p[sk.index(name)] - t) <= res.tolerance * 1.0001
    legs = sk.subtree("LeftUpperLeg") + sk.subtree("RightUpperLeg")
    assert np.array_equal(res.rotations[legs], sk.rest_rotations[legs])


def test_effector_orientation_and_shapes():
    sk = humanoid()
    q = quatrig.quat.from_axis_angle([0, 1, 0], 0.4)
    res = ik.solve(sk, None, {"LeftHand": {"position": [0.4, 1.2, 0.3], "rotation": q}}, root="LeftShoulder",
                   limits=False)  # fmt: skip
    w = sk.fk(res.rotations).rotations[sk.index("LeftHand")]
    assert abs(abs(np.dot(w, q)) - 1) < 1e-12
    batch = ik.solve(sk, sk.rest_pose((2, 3)).rotations, {"LeftHand": np.full((2, 3, 3), [0.4, 1.2, 0.3])},
                     root="LeftShoulder")  # fmt: skip
    assert batch.rotations.shape == (2, 3, 31, 4) and batch.error.shape == (2, 3, 1)
    assert batch.iterations.shape == (2, 3) and batch.converged.shape == (2, 3)


def test_target_at_base_and_errors():
    sk = snake(4)
    res = ik.solve(sk, None, {"j4": [0.0, 0, 0]})
    assert np.all(np.isfinite(res.rotations))
    with pytest.raises(QuatrigError, match="method"):
        ik.solve(sk, None, {"j4": [0, 0, 0]}, method="jacobian")
    with pytest.raises(QuatrigError, match="not below"):
        ik.solve(sk, None, {"j1": [0, 0, 0]}, root="j3")
    with pytest.raises(QuatrigError, match="shape"):
        ik.solve(sk, None, {"j4": [0, 0]})


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 8), st.sampled_from(["fabrik", "ccd"]))
def test_random_chains(seed, n, method):
    sk = snake(n, seed)
    tg = reachable_targets(sk, 16, seed=seed + 1)
    res = ik.solve(sk, None, {f"j{n}": tg}, method=method, max_iterations=300)
    pos = sk.world_positions(res.rotations)
    lengths = np.linalg.norm(sk.offsets[1:], axis=1)
    assert np.allclose(np.linalg.norm(np.diff(pos, axis=1), axis=2), lengths)
    assert np.all(np.isfinite(res.rotations))
    err = np.linalg.norm(pos[:, -1] - tg, axis=1)
    assert np.all(err[res.converged] <= res.tolerance * (1 + 1e-9))
    assert np.mean(res.converged) >= 0.75


@pytest.mark.parametrize("method", ["fabrik", "ccd"])
def test_root_motion_through_translations(method):
    sk = humanoid()
    f = 5
    trans = np.broadcast_to(sk.offsets, (f, len(sk), 3)).copy()
    trans[:, 0] = [[x, 0.95, 0.5 * x] for x in np.linspace(0, 2, f)]  # the hips walk away
    hips = trans[:, 0]
    tg = hips + [0.45, 0.25, 0.35]
    res = ik.solve(sk, None, {"LeftHand": tg}, root="LeftShoulder", translations=trans, method=method,
                   limits=False, max_iterations=200)  # fmt: skip
    hand = sk.world_positions(res.rotations, trans)[:, sk.index("LeftHand")]
    assert np.all(res.converged) and np.allclose(hand, tg, atol=res.tolerance * 1.001)


def test_numba_and_numpy_ccd_agree(monkeypatch):
    if not quatrig._kernels.numba_enabled():
        pytest.skip("numba not available")
    sk = snake(8, 3)
    tg = reachable_targets(sk, 400, seed=9)
    tg[:10] *= 20  # unreachable: stalls
    a = ik.solve(sk, None, {"j8": tg}, method="ccd", max_iterations=40)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    b = ik.solve(sk, None, {"j8": tg}, method="ccd", max_iterations=40)
    assert np.array_equal(a.iterations, b.iterations)
    assert np.allclose(np.abs(np.sum(a.rotations * b.rotations, axis=-1)), 1.0, atol=1e-9)
    assert np.allclose(a.error, b.error, atol=1e-9)


def limited_snake():
    """A 10-joint chain of random bone directions: circular cones with twist ranges, elliptical cones,
    hinges about two different axes."""
    sk = snake(10, seed=4)
    specs = {}
    for i, name in enumerate(sk.names[:-1]):
        if i % 3 == 0:
            specs[name] = ik.cone((0.5, 0.8), twist=(-0.3, 0.3))
        elif i % 3 == 1:
            specs[name] = ik.hinge([1, 0, 0] if i % 2 else [0, 0, 1], -1.2, 1.2)
        else:
            specs[name] = ik.cone(0.6, twist=(-0.4, 0.4))
    lim = ik.Limits(sk, specs)
    return sk, lim


def limited_targets(sk, lim, k, seed):
    """End positions of random poses within the limits: reachable without breaking them."""
    return sk.world_positions(lim.clamp(quatrig.quat.random((k, len(sk)), rng=seed)))[:, -1]


def test_limited_fabrik_every_iterate_within_the_limits():
    sk, lim = limited_snake()
    tg = limited_targets(sk, lim, 120, seed=21)
    med = []
    for k in (1, 2, 3, 5, 8):  # FABRIK stopped after k iterations, no CCD finish: each iterate is allowed
        res = ik.solve(sk, None, {"j10": tg}, limits=lim, max_iterations=k, fallback=None)
        assert lim.violations(res.rotations).max() < 1e-9, k
        assert res.iterations.max() <= k
        med.append(float(np.median(res.error)))
    assert all(b < a for a, b in zip(med, med[1:], strict=False)), med  # and they get closer to the targets


def test_limited_fabrik_alone_reaches_most_reachable_targets():
    sk, lim = limited_snake()
    tg = limited_targets(sk, lim, 200, seed=22)
    alone = ik.solve(sk, None, {"j10": tg}, limits=lim, max_iterations=64, fallback=None)
    # measured: ~80 % within 1e-4 of the chain's length (before limits were inside the passes: 3 %)
    assert alone.converged.mean() >= 0.7, alone.converged.mean()
    assert np.median(alone.iterations[alone.converged]) <= 20
    both = ik.solve(sk, None, {"j10": tg}, limits=lim, max_iterations=64)
    assert both.converged.mean() >= 0.93, both.converged.mean()  # measured 95-99 %
    assert np.all(both.error <= alone.error + 1e-12)  # the CCD finish only ever helps
    assert np.array_equal(both.rotations[alone.converged], alone.rotations[alone.converged])
    for res in (alone, both):
        assert lim.violations(res.rotations).max() < 1e-9


def test_limited_fabrik_out_of_reach_points_as_far_as_allowed():
    sk, lim = limited_snake()
    far = np.array([[30.0, 0.0, 0.0], [0.0, -25.0, 5.0]])
    res = ik.solve(sk, None, {"j10": far}, limits=lim, fallback=None)
    assert lim.violations(res.rotations).max() < 1e-9
    start = np.linalg.norm(sk.world_positions()[-1] - far, axis=-1)
    assert np.all(res.error[:, 0] < start) and not res.converged.any()


def test_fallback_is_checked():
    sk, lim = limited_snake()
    with pytest.raises(QuatrigError, match="fallback"):
        ik.solve(sk, None, {"j10": [1.0, 0, 0]}, limits=lim, fallback="jacobian")
