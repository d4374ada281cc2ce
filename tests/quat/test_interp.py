"""slerp, nlerp, squad, unroll."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from quatrig import QuatError
from quatrig import quat as Q
from support import same_rotation


def test_slerp_endpoints(rng):
    a, b = Q.random(100, rng), Q.random(100, rng)
    assert same_rotation(Q.slerp(a, b, 0.0), a)
    assert same_rotation(Q.slerp(a, b, 1.0), b)


def test_slerp_against_scipy(rng):
    a, b = Q.random(1, rng)[0], Q.random(1, rng)[0]
    t = np.linspace(0, 1, 33)
    ref = Slerp([0, 1], Rotation.from_quat(Q.to_xyzw(np.stack([a, b]))))(t)
    assert same_rotation(Q.slerp(a, b, t), Q.from_scipy(ref), atol=1e-12)


def test_slerp_constant_angular_speed(rng):
    a, b = Q.random(2, rng)
    t = np.linspace(0, 1, 101)
    path = Q.slerp(a, b, t)
    steps = Q.angle(path[:-1], path[1:])
    assert np.allclose(steps, steps.mean(), rtol=1e-9, atol=1e-12)
    assert np.isclose(steps.sum(), Q.angle(a, b))


def test_slerp_takes_short_path():
    a = Q.from_axis_angle([0, 0, 1], 0.0)
    b = -Q.from_axis_angle([0, 0, 1], 0.5)  # same rotation as +, other hemisphere
    mid = Q.slerp(a, b, 0.5)
    assert np.isclose(Q.angle(a, mid), 0.25)


def test_slerp_nearly_equal_inputs():
    a = np.array([1.0, 0, 0, 0])
    b = Q.from_axis_angle([0, 1, 0], 1e-9)
    out = Q.slerp(a, b, 0.5)
    assert np.all(np.isfinite(out)) and np.isclose(Q.norm(out), 1)


def test_slerp_broadcasts_t(rng):
    a, b = Q.random((3, 1), rng), Q.random((3, 1), rng)
    assert Q.slerp(a, b, np.linspace(0, 1, 7)[None, :]).shape == (3, 7, 4)


def test_nlerp_endpoints_and_short_path(rng):
    a, b = Q.random(50, rng), Q.random(50, rng)
    assert same_rotation(Q.nlerp(a, b, 0), a)
    assert same_rotation(Q.nlerp(a, b, 1), b)
    mid = Q.nlerp(a, -b, 0.5)
    assert np.allclose(Q.angle(a, mid) + Q.angle(mid, b), Q.angle(a, b))


def test_squad_interpolates_and_is_smooth(rng):
    keys = Q.unroll(Q.random(4, rng))
    t = np.linspace(0, 1, 11)
    out = Q.squad(keys[0], keys[1], keys[2], keys[3], t)
    assert same_rotation(out[0], keys[1]) and same_rotation(out[-1], keys[2])
    assert np.allclose(Q.norm(out), 1)


def test_squad_c1_at_a_key(rng):
    keys = Q.unroll(Q.from_rotvec(rng.normal(size=(5, 3)) * 0.6))
    h = 1e-5
    # segment 1-2 ending at key 2 and segment 2-3 starting there: same angular velocity
    left = Q.squad(keys[0], keys[1], keys[2], keys[3], [1 - h, 1.0])
    right = Q.squad(keys[1], keys[2], keys[3], keys[4], [0.0, h])
    w_left = Q.to_rotvec(Q.mul(Q.conj(left[0]), left[1])) / h
    w_right = Q.to_rotvec(Q.mul(Q.conj(right[0]), right[1])) / h
    assert np.allclose(w_left, w_right, atol=1e-3 * (1 + np.linalg.norm(w_left)))


def test_unroll_flips_to_continuity(rng):
    q = Q.random(200, rng) * 0.1 + np.array([1.0, 0, 0, 0])
    q = Q.normalize(q) * np.where(rng.random(200) < 0.5, -1, 1)[:, None]
    u = Q.unroll(q)
    assert np.all(np.sum(u[1:] * u[:-1], axis=1) >= 0)
    assert same_rotation(u, q)


def test_unroll_other_axis(rng):
    q = Q.random((3, 50), rng)
    u = Q.unroll(q, axis=1)
    assert np.all(np.sum(u[:, 1:] * u[:, :-1], axis=-1) >= 0)
    with pytest.raises(QuatError):
        Q.unroll(q, axis=-1)


@given(st.floats(0, 1))
@settings(max_examples=40, deadline=None)
def test_slerp_stays_unit(t):
    a = Q.from_axis_angle([1, 2, 3], 2.5)
    b = Q.from_axis_angle([-1, 0, 3], -1.0)
    assert np.isclose(Q.norm(Q.slerp(a, b, t)), 1)


def test_slerp_rejects_nan_t():
    with pytest.raises(QuatError, match="t contains NaN"):
        Q.slerp([1, 0, 0, 0], [0, 1, 0, 0], np.nan)
