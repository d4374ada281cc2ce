"""Axis-angle, rotation vectors, exp/log, matrices, xyzw and scipy conversions."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from quatrig import QuatError
from quatrig import quat as Q
from support import same_rotation


def test_axis_angle_formula():
    q = Q.from_axis_angle([0, 3, 0], 1.2)
    assert np.allclose(q, [np.cos(0.6), 0, np.sin(0.6), 0])


def test_axis_angle_degrees_and_broadcast():
    q = Q.from_axis_angle([[1, 0, 0], [0, 0, 1]], [90, 180], degrees=True)
    ref = Rotation.from_rotvec(np.deg2rad([[90, 0, 0], [0, 0, 180]]))
    assert same_rotation(q, Q.from_scipy(ref))
    q = Q.from_axis_angle([0, 0, 1], np.linspace(0, 1, 5))
    assert q.shape == (5, 4)


def test_axis_angle_round_trip(rng):
    q = Q.random(500, rng)
    axis, angle = Q.to_axis_angle(q)
    assert np.all((angle >= 0) & (angle <= np.pi))
    assert np.allclose(np.linalg.norm(axis, axis=1), 1)
    assert same_rotation(Q.from_axis_angle(axis, angle), q)


def test_axis_angle_identity_convention():
    axis, angle = Q.to_axis_angle([1, 0, 0, 0])
    assert angle == 0 and axis.tolist() == [1, 0, 0]


def test_zero_axis_with_angle_is_error():
    with pytest.raises(QuatError, match="zero vector"):
        Q.from_axis_angle([0, 0, 0], 1.0)
    assert np.allclose(Q.from_axis_angle([0, 0, 0], 0.0), [1, 0, 0, 0])


def test_rotvec_against_scipy(rng):
    rv = rng.normal(size=(500, 3)) * 2
    rv[:5] *= 1e-9  # tiny angles use the series
    q = Q.from_rotvec(rv)
    assert same_rotation(q, Q.from_scipy(Rotation.from_rotvec(rv)))
    back = Q.to_rotvec(q)
    ref = Rotation.from_quat(Q.to_xyzw(q)).as_rotvec()
    assert np.allclose(back, ref, atol=1e-12)


def test_rotvec_degrees():
    assert np.allclose(Q.to_rotvec(Q.from_rotvec([0, 90, 0], degrees=True), degrees=True), [0, 90, 0])


def test_exp_log_round_trip(rng):
    q = Q.random(300, rng) * rng.uniform(0.5, 2.0, size=(300, 1))
    assert np.allclose(Q.exp(Q.log(q)), q)
    # exp of a pure quaternion is the rotation by twice its length
    v = rng.normal(size=(300, 3))
    pure = np.concatenate([np.zeros((300, 1)), v], axis=1)
    assert same_rotation(Q.exp(pure), Q.from_rotvec(2 * v))


def test_log_of_identity_is_zero():
    assert np.allclose(Q.log([1, 0, 0, 0]), 0)
    assert np.allclose(Q.exp([0, 0, 0, 0]), [1, 0, 0, 0])


def test_matrix_against_scipy(rng):
    q = Q.random(500, rng)
    m = Q.to_matrix(q)
    assert np.allclose(m, Rotation.from_quat(Q.to_xyzw(q)).as_matrix())
    assert np.allclose(np.einsum("nij,nj->ni", m, [[1.0, 2.0, 3.0]] * 500), Q.rotate(q, [1.0, 2.0, 3.0]))


@pytest.mark.parametrize("orthogonalize", [True, False])
def test_from_matrix_round_trip(rng, orthogonalize):
    q = Q.random(500, rng)
    # include the hard cases: 180° turns about each axis (trace = -1)
    q[:3] = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    back = Q.from_matrix(Q.to_matrix(q), orthogonalize=orthogonalize)
    assert same_rotation(back, q, atol=1e-12)
    assert np.all(back[:, 0] >= 0)


def test_from_matrix_noisy_input(rng):
    q = Q.random(100, rng)
    m = Q.to_matrix(q) + rng.normal(scale=1e-4, size=(100, 3, 3))
    back = Q.from_matrix(m)
    assert np.all(Q.angle(back, q) < 1e-3)
    assert np.allclose(Q.norm(back), 1)


def test_from_matrix_bad_shape():
    with pytest.raises(QuatError, match=r"expected m of shape \(\.\.\., 3, 3\)"):
        Q.from_matrix(np.eye(4))


def test_xyzw_and_scipy_round_trip(rng):
    q = Q.random(10, rng)
    assert np.array_equal(Q.from_xyzw(Q.to_xyzw(q)), q)
    assert same_rotation(Q.from_scipy(Q.to_scipy(q)), q)
    assert np.array_equal(Q.to_xyzw([1, 2, 3, 4]), [2, 3, 4, 1])


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))
@settings(max_examples=50, deadline=None)
def test_rotvec_round_trip_property(x, y, z):
    rv = np.array([x, y, z])
    q = Q.from_rotvec(rv)
    assert np.isclose(Q.norm(q), 1)
    assert same_rotation(Q.from_rotvec(Q.to_rotvec(q)), q, atol=1e-9)


def test_exp_overflow_is_an_error_not_inf():
    with pytest.raises(QuatError, match="overflows"):
        Q.exp([800.0, 0, 0, 0])
    assert np.isfinite(Q.exp([700.0, 0.1, 0, 0])).all()


@pytest.mark.parametrize("m", [np.zeros((3, 3)), np.diag([1.0, 1.0, -1.0]), np.diag([1.0, 0.0, 1.0])])
@pytest.mark.parametrize("orthogonalize", [True, False])
def test_from_matrix_rejects_non_rotations(m, orthogonalize):
    with pytest.raises(QuatError, match="not a rotation"):
        Q.from_matrix(np.stack([np.eye(3), m]), orthogonalize=orthogonalize)
