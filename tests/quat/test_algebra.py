"""quat.algebra against scipy and hand-computed values."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from quatrig import QuatError, QuatrigError
from quatrig import quat as Q
from support import same_rotation

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
quats = arrays(np.float64, (5, 4), elements=finite).filter(lambda q: np.all(np.linalg.norm(q, axis=1) > 1e-3))
vecs = arrays(np.float64, (5, 3), elements=finite)


def test_hamilton_units():
    one, i, j, k = np.eye(4)
    assert np.array_equal(Q.mul(i, j), k)
    assert np.array_equal(Q.mul(j, k), i)
    assert np.array_equal(Q.mul(k, i), j)
    assert np.array_equal(Q.mul(j, i), -k)
    for u in (i, j, k):
        assert np.array_equal(Q.mul(u, u), -one)
    assert np.array_equal(Q.mul(Q.mul(i, j), k), -one)  # ijk = -1


def test_mul_matches_scipy_composition(rng):
    a, b = Q.random(1000, rng), Q.random(1000, rng)
    ref = Rotation.from_quat(Q.to_xyzw(a)) * Rotation.from_quat(Q.to_xyzw(b))  # b applied first
    assert same_rotation(Q.mul(a, b), Q.from_xyzw(ref.as_quat()))


def test_mul_applies_b_first(rng):
    a, b = Q.random(50, rng), Q.random(50, rng)
    v = rng.normal(size=(50, 3))
    assert np.allclose(Q.rotate(Q.mul(a, b), v), Q.rotate(a, Q.rotate(b, v)))


def test_mul_broadcasts(rng):
    a = Q.random((3, 1), rng)
    b = Q.random((1, 4), rng)
    out = Q.mul(a, b)
    assert out.shape == (3, 4, 4)
    assert np.allclose(out[2, 3], Q.mul(a[2, 0], b[0, 3]))


def test_mul_out_argument(rng):
    a, b = Q.random(10, rng), Q.random(10, rng)
    out = np.empty((10, 4))
    res = Q.mul(a, b, out=out)
    assert res is out
    assert np.allclose(out, Q.mul(a, b))


def test_mul_large_batch_matches_small(rng):
    # large inputs take the compiled kernel; the answer must not change
    a, b = Q.random(20000, rng), Q.random(20000, rng)
    big = Q.mul(a, b)
    small = np.concatenate([Q.mul(a[i : i + 1000], b[i : i + 1000]) for i in range(0, 20000, 1000)])
    assert np.allclose(big, small, atol=1e-15)


@given(quats)
@settings(max_examples=60, deadline=None)
def test_inverse_property(q):
    prod = Q.mul(q, Q.inv(q))
    assert np.allclose(prod, Q.identity(5), atol=1e-9)
    prod = Q.mul(Q.inv(q), q)
    assert np.allclose(prod, Q.identity(5), atol=1e-9)


@given(quats, vecs)
@settings(max_examples=60, deadline=None)
def test_rotate_keeps_length_and_matches_scipy(q, v):
    out = Q.rotate(q, v)
    assert np.allclose(np.linalg.norm(out, axis=1), np.linalg.norm(v, axis=1), rtol=1e-9, atol=1e-9)
    ref = Rotation.from_quat(Q.to_xyzw(q)).apply(v)
    assert np.allclose(out, ref, atol=1e-9 * (1 + np.abs(v).max()))


def test_rotate_is_q_p_qinv(rng):
    q = rng.normal(size=(20, 4))  # not unit: q p q^-1 still a rotation
    v = rng.normal(size=(20, 3))
    p = np.concatenate([np.zeros((20, 1)), v], axis=1)
    full = Q.mul(Q.mul(q, p), Q.inv(q))
    assert np.allclose(full[:, 0], 0, atol=1e-12)
    assert np.allclose(Q.rotate(q, v), full[:, 1:])


def test_rotate_double_cover(rng):
    q = Q.random(100, rng)
    v = rng.normal(size=(100, 3))
    assert np.allclose(Q.rotate(q, v), Q.rotate(-q, v))


def test_rotate_hand_computed():
    q = Q.from_axis_angle([1, 0, 0], np.pi / 2)
    assert np.allclose(Q.rotate(q, [0, 1, 0]), [0, 0, 1])
    assert np.allclose(Q.rotate(q, [0, 0, 1]), [0, -1, 0])


def test_conj_norm_normalize():
    q = np.array([1.0, 2.0, 3.0, 4.0])
    assert np.array_equal(Q.conj(q), [1, -2, -3, -4])
    assert Q.norm(q) == pytest.approx(np.sqrt(30))
    assert Q.norm(Q.normalize(q)) == pytest.approx(1.0)
    assert Q.is_unit(Q.normalize([[1, 1, 0, 0], [0, 0, 0, 5]])).all()


def test_canonical_picks_nonnegative_w():
    q = np.array([[-0.5, 0.5, 0.5, 0.5], [0.0, -1.0, 0.0, 0.0], [0.5, -0.5, 0.5, 0.5]])
    c = Q.canonical(q)
    assert np.array_equal(c[0], [0.5, -0.5, -0.5, -0.5])
    assert np.array_equal(c[1], [0.0, 1.0, 0.0, 0.0])
    assert np.array_equal(c[2], q[2])


@pytest.mark.parametrize("fn", [Q.normalize, Q.inv])
def test_zero_quaternion_is_an_error(fn):
    with pytest.raises(QuatError, match="zero quaternion"):
        fn([[1, 0, 0, 0], [0, 0, 0, 0]])


def test_rotate_zero_quaternion_is_an_error():
    with pytest.raises(QuatError, match="zero"):
        Q.rotate([0, 0, 0, 0], [1, 0, 0])


@pytest.mark.parametrize("bad", [[1, 0, 0], np.zeros((2, 3)), 5.0])
def test_wrong_shape_names_argument_and_shapes(bad):
    with pytest.raises(QuatError, match=r"expected q of shape \(\.\.\., 4\), got"):
        Q.normalize(bad)


def test_error_message_shape_text():
    with pytest.raises(QuatError, match=r"expected a of shape \(\.\.\., 4\), got \(3,\)"):
        Q.mul([1, 0, 0], [1, 0, 0, 0])


@pytest.mark.parametrize("bad", [[np.nan, 0, 0, 1], [np.inf, 0, 0, 0]])
def test_nan_and_inf_rejected(bad):
    with pytest.raises(QuatError, match="NaN or infinity"):
        Q.mul(bad, [1, 0, 0, 0])


def test_errors_are_quatrig_errors():
    assert issubclass(QuatError, QuatrigError)
    with pytest.raises(QuatrigError):
        Q.normalize("not a quaternion")


def test_identity_shapes():
    assert Q.identity().tolist() == [1, 0, 0, 0]
    assert Q.identity((2, 3)).shape == (2, 3, 4)
    assert Q.identity(3, dtype=np.float32).dtype == np.float32


def test_dot():
    assert Q.dot([1, 0, 0, 0], [[1, 0, 0, 0], [0, 1, 0, 0]]).tolist() == [1, 0]


def test_tiny_quaternions_are_rotations_not_errors():
    tiny = Q.from_axis_angle([0, 0, 1], 0.7) * 1e-200
    assert np.allclose(Q.normalize(tiny), Q.from_axis_angle([0, 0, 1], 0.7))
    assert np.allclose(Q.rotate(tiny, [1, 0, 0]), Q.rotate(Q.from_axis_angle([0, 0, 1], 0.7), [1, 0, 0]))
    assert np.allclose(Q.to_matrix(tiny), Q.to_matrix(Q.from_axis_angle([0, 0, 1], 0.7)))
    assert np.isclose(Q.angle(tiny, [1, 0, 0, 0]), 0.7)
    # operations whose result depends on |q| say so instead of returning inf or NaN
    with pytest.raises(QuatError, match="too small"):
        Q.inv(tiny)


@pytest.mark.parametrize("n", [10, 20000])  # small: numpy path; large: compiled kernels fall back
def test_huge_quaternions_are_rotations_not_nan(n):
    q = np.tile(Q.from_axis_angle([0, 0, 1], np.pi / 2) * 1e160, (n, 1))
    ref = Q.from_axis_angle([0, 0, 1], np.pi / 2)
    assert np.allclose(Q.normalize(q), ref)
    assert np.allclose(Q.rotate(q, [1, 0, 0]), [0, 1, 0])
    assert np.allclose(Q.to_matrix(q), Q.to_matrix(ref))
    assert np.allclose(Q.to_euler(q, "ZXY"), [np.pi / 2, 0, 0])
    assert np.allclose(Q.to_rotvec(q), [0, 0, np.pi / 2])
    assert np.allclose(Q.slerp(q, ref, 0.5), ref)
