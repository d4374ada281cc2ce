"""between, angle, swing_twist, random."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quatrig import QuatError
from quatrig import quat as Q
from support import same_rotation


def test_between_maps_u_to_v(rng):
    u = rng.normal(size=(500, 3)) * rng.uniform(0.01, 100, size=(500, 1))
    v = rng.normal(size=(500, 3)) * rng.uniform(0.01, 100, size=(500, 1))
    q = Q.between(u, v)
    out = Q.rotate(q, u / np.linalg.norm(u, axis=1, keepdims=True))
    assert np.allclose(out, v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-12)
    # shortest arc: the angle equals the angle between the vectors
    cosang = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    assert np.allclose(Q.angle([1, 0, 0, 0], q), np.arccos(np.clip(cosang, -1, 1)), atol=1e-7)


@pytest.mark.parametrize("u", [[1, 0, 0], [0, 1, 0], [0, 0, 3], [1, 1, 1], [1e-6, 0, 2e-6]])
def test_between_opposite_vectors(u):
    u = np.array(u, dtype=float)
    q = Q.between(u, -u * 5)
    assert np.isclose(Q.angle([1, 0, 0, 0], q), np.pi)
    assert np.allclose(Q.rotate(q, u), -u, atol=1e-12)


def test_between_same_vector_is_identity():
    assert np.allclose(Q.between([0, 2, 0], [0, 5, 0]), [1, 0, 0, 0])


def test_between_zero_vector():
    with pytest.raises(QuatError, match="u contains a zero vector"):
        Q.between([0, 0, 0], [1, 0, 0])
    with pytest.raises(QuatError, match="v contains a zero vector"):
        Q.between([1, 0, 0], [[1, 0, 0], [0, 0, 0]])


def test_angle_sign_invariant_and_scipy(rng):
    a, b = Q.random(300, rng), Q.random(300, rng)
    ang = Q.angle(a, b)
    ref = (Rotation.from_quat(Q.to_xyzw(a)).inv() * Rotation.from_quat(Q.to_xyzw(b))).magnitude()
    assert np.allclose(ang, ref, atol=1e-9)
    assert np.allclose(Q.angle(-a, b), ang) and np.allclose(Q.angle(a, -b), ang)
    assert np.allclose(Q.angle(a, a), 0, atol=1e-7)


def test_swing_twist_decomposition(rng):
    q = Q.random(500, rng)
    axis = rng.normal(size=(500, 3))
    swing, twist = Q.swing_twist(q, axis)
    assert same_rotation(Q.mul(swing, twist), q, atol=1e-12)
    n = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    # twist is about the axis; swing's axis is perpendicular to it
    assert np.allclose(np.cross(twist[:, 1:], n), 0, atol=1e-12)
    assert np.allclose(np.sum(swing[:, 1:] * n, axis=1), 0, atol=1e-12)


def test_swing_twist_singular_case():
    q = Q.from_axis_angle([1, 0, 0], np.pi)  # half turn perpendicular to y
    swing, twist = Q.swing_twist(q, [0, 1, 0])
    assert np.allclose(twist, [1, 0, 0, 0])
    assert same_rotation(swing, q)


def test_random_is_uniform(rng):
    q = Q.random(200000, rng)
    assert np.allclose(Q.norm(q), 1)
    # uniform on SO(3): rotated z axis uniform on the sphere; angle density (1 - cos θ)/π
    z = Q.rotate(q, [0, 0, 1])
    assert np.allclose(z.mean(axis=0), 0, atol=0.01)
    theta = Q.angle([1, 0, 0, 0], q)
    assert np.isclose(np.mean(theta), np.pi / 2 + 2 / np.pi, atol=0.01)  # E[θ] = π/2 + 2/π


def test_random_reproducible():
    assert np.array_equal(Q.random(3, rng=7), Q.random(3, rng=7))
    assert Q.random().shape == (4,)


def test_tiny_vectors_still_have_a_direction():
    q = Q.between([1e-300, 0, 0], [0, 1e-300, 0])
    assert np.allclose(q, Q.from_axis_angle([0, 0, 1], np.pi / 2))
    assert np.allclose(Q.from_axis_angle([1e-320, 0, 0], 1.0), Q.from_axis_angle([1, 0, 0], 1.0))
    swing, twist = Q.swing_twist(Q.from_axis_angle([0, 1, 0], 0.5), [0, 1e-310, 0])
    assert np.allclose(twist, Q.from_axis_angle([0, 1, 0], 0.5))
