"""Interpolants against scipy's Slerp and hand-written Hermite splines."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from quatrig import quat
from quatrig.anim import INTERPOLANTS, Track
from quatrig.anim.interpolants import angular_velocity_tangents


def same_rot(a, b, atol=1e-9):
    return np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1) < atol)


def test_registry_has_all_names():
    assert {"step", "linear", "cubic", "squad"} <= set(INTERPOLANTS)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 12))
def test_linear_matches_scipy_slerp(seed, k):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.05, 1.0, k)) - 0.3
    q = quat.random(k, rng)
    t = rng.uniform(times[0], times[-1], 200)
    ours = Track(times, q, "linear").sample(t)
    ref = quat.from_xyzw(Slerp(times, Rotation.from_quat(quat.to_xyzw(q)))(t).as_quat())
    assert same_rot(ours, ref, 1e-9)


def test_slerp_constant_angular_speed():
    a = quat.from_axis_angle([1, 2, 3], 0.3)
    b = quat.from_axis_angle([-1, 0, 2], 2.0)
    tr = Track([1.0, 3.0], [a, b])
    t = np.linspace(1, 3, 41)
    q = tr.sample(t)
    steps = quat.angle(q[:-1], q[1:])
    assert np.allclose(steps, steps[0], atol=1e-10)
    assert np.isclose(steps.sum(), quat.angle(a, b))


def test_negative_dot_keys_take_short_path():
    a = quat.from_axis_angle([0, 0, 1], np.radians(170))
    b = -quat.from_axis_angle([0, 0, 1], np.radians(-170))  # 20° away the short way, stored with negative dot
    assert np.dot(a, b) < 0 or np.dot(a, -b) < 0
    for kind in ("linear", "cubic", "squad"):
        mid = Track([0, 1], [a, b], kind).sample([0.5])[0]
        assert same_rot(mid, quat.from_axis_angle([0, 0, 1], np.pi)[None], 1e-9), kind


def test_sampling_at_between_and_outside_keys():
    times = np.array([0.5, 1.0, 2.0])
    vals = np.array([[0, 0, 0], [1, 2, 3], [3, 2, 1]], float)
    tr = Track(times, vals)
    assert np.allclose(tr.sample(times), vals)
    assert np.allclose(tr.sample([0.75]), [[0.5, 1, 1.5]])
    assert np.allclose(tr.sample([-5.0, 0.0]), vals[[0, 0]])
    assert np.allclose(tr.sample([2.5, 99.0]), vals[[2, 2]])
    st_ = Track(times, vals, "step")
    assert np.allclose(st_.sample([0.5, 0.99, 1.0, 1.5, 3.0]), vals[[0, 0, 1, 1, 2]])


def hermite(p0, m0, p1, m1, u, dt):
    """Hand-written cubic Hermite (one segment)."""
    return ((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * dt * m0 + (-2 * u**3 + 3 * u**2) * p1
            + (u**3 - u**2) * dt * m1)  # fmt: skip


def test_cubic_vectors_with_tangents_match_hermite(rng):
    times = np.array([0.0, 0.4, 1.5, 2.0])
    vals = rng.normal(size=(4, 3))
    tan = rng.normal(size=(4, 2, 3))
    tr = Track(times, vals, "cubic", tangents=tan)
    for k in range(3):
        dt = times[k + 1] - times[k]
        for u in (0.0, 0.2, 0.5, 0.9):
            expect = hermite(vals[k], tan[k, 1], vals[k + 1], tan[k + 1, 0], u, dt)
            assert np.allclose(tr.sample([times[k] + u * dt])[0], expect, atol=1e-12)


def test_cubic_vectors_catmull_rom(rng):
    times = np.array([0.0, 1.0, 3.0, 4.0])
    vals = rng.normal(size=(4, 3))
    tr = Track(times, vals, "cubic")
    m1 = (vals[2] - vals[0]) / 3.0
    m2 = (vals[3] - vals[1]) / 3.0
    for u in (0.1, 0.5, 0.77):
        assert np.allclose(tr.sample([1 + 2 * u])[0], hermite(vals[1], m1, vals[2], m2, u, 2.0), atol=1e-12)
    # a straight line at constant speed is reproduced exactly
    line = Track([0, 1, 2, 3], np.outer([0, 1, 2, 3], [1, 2, 0]), "cubic")
    assert np.allclose(line.sample([0.3, 1.7, 2.5]), np.outer([0.3, 1.7, 2.5], [1, 2, 0]))


def test_cubic_rotations_with_tangents_gltf_form(rng):
    times = np.array([0.0, 1.0, 2.5])
    q = quat.unroll(quat.random(3, rng))
    tan = rng.normal(scale=0.3, size=(3, 2, 4))
    tr = Track(times, q, "cubic", tangents=tan)
    u, dt = 0.3, 1.5
    raw = hermite(q[1], tan[1, 1], q[2], tan[2, 0], u, dt)
    assert np.allclose(tr.sample([1.0 + u * dt])[0], raw / np.linalg.norm(raw), atol=1e-12)
    assert np.allclose(tr.sample(times), q, atol=1e-12)


def _body_velocity(tr, t, h=1e-5):
    a, b = tr.sample([t - h, t + h])
    return quat.to_rotvec(quat.mul(quat.conj(a), b)) / (2 * h)


def test_cubic_rotations_auto_is_c1_and_interpolates(rng):
    times = np.array([0.0, 0.3, 1.2, 1.5, 3.0])  # uneven spacing
    q = quat.random(5, rng)
    tr = Track(times, q, "cubic")
    assert same_rot(tr.sample(times), q, 1e-12)
    w = angular_velocity_tangents(times, tr.values)
    for k in (1, 2, 3):
        left = _body_velocity(tr, times[k] - 1e-3)
        right = _body_velocity(tr, times[k] + 1e-3)
        assert np.allclose(left, right, atol=0.05 * (1 + np.linalg.norm(w[k])))
        assert np.allclose(_body_velocity(tr, times[k] + 1e-7, 1e-7), w[k], rtol=1e-3, atol=1e-3)
    # not C¹ is detectable: linear has a kink at the keys
    lin = Track(times, q, "linear")
    assert not np.allclose(_body_velocity(lin, times[2] - 1e-3), _body_velocity(lin, times[2] + 1e-3), atol=0.05)


def test_cubic_two_keys_is_slerp(rng):
    q = quat.random(2, rng)
    t = np.linspace(0, 2, 9)
    assert same_rot(Track([0, 2], q, "cubic").sample(t), Track([0, 2], q).sample(t), 1e-12)


def test_squad_interpolates_keys(rng):
    times = np.arange(5.0)
    q = quat.random(5, rng)
    tr = Track(times, q, "squad")
    assert same_rot(tr.sample(times), q, 1e-12)
    assert np.allclose(np.linalg.norm(tr.sample(np.linspace(0, 4, 50)), axis=1), 1)


def test_single_key_tracks_hold(rng):
    q = quat.random(1, rng)
    for kind in ("step", "linear", "cubic", "squad"):
        assert np.allclose(Track([2.0], q, kind).sample([0, 2, 5]), np.repeat(q, 3, 0))


def test_unknown_interpolation_errors():
    from quatrig.errors import QuatrigError

    with pytest.raises(QuatrigError, match="unknown interpolation"):
        Track([0, 1], [[0, 0, 0], [1, 1, 1]], "bezier")


@pytest.mark.parametrize("kind", ["cubic", "squad"])
def test_precomputed_tangents_are_cached_and_exact(rng, kind):
    times = np.cumsum(rng.uniform(0.1, 1.0, 12))
    for values in (quat.random(12, rng), rng.normal(size=(12, 3))):
        tr = Track(times, values, kind)
        t = rng.uniform(times[0] - 1, times[-1] + 1, 50)
        first = tr.sample(t)
        prepared = tr._prepared
        assert prepared is not None
        again = np.stack([tr.sample(x) for x in t])  # one time per call, as a player samples
        assert tr._prepared is prepared  # computed once per track
        uncached = tr.interpolation.evaluate(tr.times, tr.values, t, tr.is_rotation, None)
        assert np.array_equal(first, uncached) and np.allclose(again, first, atol=1e-15)


def test_packed_few_times_path_equals_per_track(rng):
    from quatrig.anim import KeyframeClip
    from quatrig.figures import humanoid

    sk = humanoid()
    rot, tr = {}, {}
    for j in range(31):
        k = int(rng.integers(1, 8))
        kind = ("linear", "step", "step-left")[j % 3]
        rot[j] = Track(np.sort(rng.uniform(0, 3, k)) + np.arange(k) * 1e-3, quat.random(k, rng), kind)
        tr[j] = Track(np.sort(rng.uniform(0, 3, k)) + np.arange(k) * 1e-3, rng.normal(size=(k, 3)), kind)
    clip = KeyframeClip(sk, rot, tr)
    keys = clip.frame_times
    t = np.concatenate([[-1.0, 5.0], keys, rng.uniform(0, 3, 20)])
    for x in t:
        p = clip.sample(x)
        for j in range(31):
            assert same_rot(p.rotations[j][None], rot[j].sample([x]), 1e-15), (j, x)
            assert np.allclose(p.translations[j], tr[j].sample([x])[0], atol=1e-15), (j, x)


def test_interpolants_take_the_short_path_for_raw_keys_of_negative_dot():
    # straight through the interpolants (Track would unroll the signs first)
    from quatrig.anim.interpolants import Cubic, Linear, Squad

    c = quat.from_axis_angle([0, 0, 1], np.radians(10))
    d = -quat.from_axis_angle([0, 0, 1], np.radians(30))
    keys = np.stack([c, d])
    assert np.dot(c, d) < 0
    u = np.array([0.0, 0.25, 0.5, 1.0])
    for interp in (Linear(), Cubic(), Squad()):
        got = interp.evaluate(np.array([0.0, 1.0]), keys, u, True)
        same_sign = interp.evaluate(np.array([0.0, 1.0]), np.stack([c, -d]), u, True)
        assert same_rot(got, same_sign, 1e-12), type(interp).__name__  # the sign of a key does not matter
        if not isinstance(interp, Squad):  # two keys: slerp, 10° → 30° the short way
            expect = quat.from_axis_angle([0, 0, 1], np.radians(10 + 20 * u))
            assert same_rot(got, expect, 1e-12), type(interp).__name__
        assert np.isclose(np.degrees(quat.angle(got[2], [1, 0, 0, 0])), 20), type(interp).__name__
    # three raw keys with a sign flip in the middle: each segment short
    e = quat.from_axis_angle([0, 0, 1], np.radians(50))
    keys3 = np.stack([c, d, e])
    got = Linear().evaluate(np.array([0.0, 1.0, 2.0]), keys3, np.array([0.5, 1.5]), True)
    assert same_rot(got, quat.from_axis_angle([0, 0, 1], np.radians([20, 40])), 1e-12)


@pytest.mark.parametrize("tangents", [False, True])
def test_packed_path_equals_per_track_for_cubic(rng, tangents):
    from quatrig.anim import KeyframeClip
    from quatrig.figures import humanoid

    sk = humanoid()
    rot, tr = {}, {}
    for j in range(31):
        k = int(rng.integers(1, 9))
        times = np.sort(rng.uniform(0, 3, k)) + np.arange(k) * 1e-3
        q = quat.unroll(quat.random(k, rng))
        rot[j] = Track(times, q, "cubic", tangents=rng.normal(scale=0.5, size=(k, 2, 4)) if tangents else None)
        vt = rng.normal(size=(k, 2, 3)) if tangents else None
        tr[j] = Track(times, rng.normal(size=(k, 3)), "cubic", tangents=vt)
    clip = KeyframeClip(sk, rot, tr)
    t = np.concatenate([[-1.0, 5.0], clip.frame_times, rng.uniform(0, 3, 20)])
    many = clip.sample(np.repeat(t, 250))  # many times (> 2^16 / 310 padded keys): the per-track path
    for n, x in enumerate(t):
        p = clip.sample(x)  # one time: the packed path
        assert same_rot(p.rotations, many.rotations[250 * n], 1e-13), x
        assert np.allclose(p.translations, many.translations[250 * n], atol=1e-13), x
