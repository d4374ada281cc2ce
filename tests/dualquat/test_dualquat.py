"""quatrig.dualquat against scipy's Rotation and 4×4 matrices: properties, hand cases, errors, kernels."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from quatrig import QuatError, quat
from quatrig import dualquat as dq
from quatrig.dualquat import _kernels

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
unitq = (
    st.tuples(*[st.floats(-1, 1)] * 4)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: np.array(v) / np.linalg.norm(v))
)


def scipy_rot(q):
    q = np.asarray(q)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def matrix(q, t):
    m = np.eye(4)
    m[:3, :3] = scipy_rot(q).as_matrix()
    m[:3, 3] = t
    return m


@settings(max_examples=60, deadline=None)
@given(unitq, vec3, vec3)
def test_transform_points_and_directions_match_scipy(q, t, p):
    d = dq.from_rotation_translation(q, t)
    assert np.allclose(dq.transform_points(d, p), scipy_rot(q).apply(p) + t, atol=1e-9)
    assert np.allclose(dq.transform_directions(d, p), scipy_rot(q).apply(p), atol=1e-9)
    assert np.allclose(dq.transform_points(-d, p), scipy_rot(q).apply(p) + t, atol=1e-9)  # −q̂ is the same


@settings(max_examples=60, deadline=None)
@given(unitq, vec3, unitq, vec3)
def test_product_is_the_matrix_product(qa, ta, qb, tb):
    a, b = dq.from_rotation_translation(qa, ta), dq.from_rotation_translation(qb, tb)
    assert np.allclose(dq.to_matrix(dq.mul(a, b)), matrix(qa, ta) @ matrix(qb, tb), atol=1e-9)
    assert np.allclose(dq.to_matrix(dq.inv(a)), np.linalg.inv(matrix(qa, ta)), atol=1e-9)
    assert np.allclose(dq.mul(a, dq.conj(a)), dq.identity(), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(unitq, vec3)
def test_matrix_and_rotation_translation_round_trips(q, t):
    m = matrix(q, t)
    d = dq.from_matrix(m)
    assert d[0] >= 0
    assert np.allclose(dq.to_matrix(d), m, atol=1e-9)
    q2, t2 = dq.to_rotation_translation(d)
    assert abs(abs(q2 @ q) - 1) < 1e-9 and np.allclose(t2, t, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(unitq, vec3, vec3, st.floats(0.1, 5))
def test_conjugates_norm_normalize(q, t, p, scale):
    d = dq.from_rotation_translation(q, t)
    # a point as 1 + ε p: q̂ (1 + ε p) q̂** (the full conjugate) has dual part R p + t
    point = np.concatenate([[1, 0, 0, 0, 0], p])
    moved = dq.mul(dq.mul(d, point), dq.full_conj(d))
    assert np.allclose(moved[5:], scipy_rot(q).apply(p) + t, atol=1e-9)
    assert np.allclose(dq.conj(dq.conj(d)), d) and np.allclose(dq.dual_conj(dq.dual_conj(d)), d)
    assert np.allclose(dq.full_conj(d), dq.conj(dq.dual_conj(d)))
    assert np.allclose(dq.norm(d), [1, 0], atol=1e-12)
    assert np.allclose(dq.norm(scale * d), [scale, 0], atol=1e-9)
    assert np.allclose(dq.normalize(scale * d), d, atol=1e-12)
    assert dq.is_unit(d) and not dq.is_unit(scale * d + (0 if abs(scale - 1) > 1e-6 else 1))


def test_normalize_makes_real_and_dual_orthogonal():
    rng = np.random.default_rng(1)
    raw = rng.normal(size=(100, 8))
    n = dq.normalize(raw)
    assert np.all(dq.is_unit(n, atol=1e-12))
    with pytest.raises(QuatError, match="zero real part"):
        dq.normalize([0, 0, 0, 0, 1, 0, 0, 0])


@settings(max_examples=40, deadline=None)
@given(unitq, vec3, unitq, vec3, st.floats(0, 1))
def test_sclerp(qa, ta, qb, tb, s):
    a, b = dq.from_rotation_translation(qa, ta), dq.from_rotation_translation(qb, tb)
    same = lambda x, y: np.allclose(dq.to_matrix(x), dq.to_matrix(y), atol=1e-7)  # noqa: E731
    assert same(dq.sclerp(a, b, 0.0), a) and same(dq.sclerp(a, b, 1.0), b)
    # the rotation part of ScLERP is slerp (short way)
    r, _ = dq.to_rotation_translation(dq.sclerp(a, b, s))
    assert abs(abs(r @ quat.slerp(qa, qb, s)) - 1) < 1e-7
    # constant speed along one screw: two half steps make the whole relative motion
    half = dq.sclerp(a, b, 0.5)
    assert same(dq.mul(half, dq.mul(dq.inv(a), half)), b)
    assert same(dq.sclerp(a, b, s), dq.sclerp(a, -b, s))  # −b is the same transform


@settings(max_examples=40, deadline=None)
@given(unitq, vec3)
def test_power(q, t):
    d = dq.from_rotation_translation(q, t)
    same = lambda x, y: np.allclose(dq.to_matrix(x), dq.to_matrix(y), atol=1e-7)  # noqa: E731
    assert same(dq.power(d, 2), dq.mul(d, d))
    assert same(dq.power(d, -1), dq.inv(d))
    h = dq.power(d, 0.5)
    assert same(dq.mul(h, h), d)
    assert same(dq.power(d, 0), dq.identity())


def test_pure_translation_screw():
    a = dq.from_translation([0, 0, 0])
    b = dq.from_translation([4, 0, 2])
    assert np.allclose(dq.transform_points(dq.sclerp(a, b, 0.25), [0, 0, 0]), [1, 0, 0.5])
    tiny = dq.from_rotation_translation(quat.from_axis_angle([0, 1, 0], 1e-12), [4, 0, 0])
    assert np.allclose(dq.transform_points(dq.power(tiny, 0.5), [0, 0, 0]), [2, 0, 0], atol=1e-9)


def test_blend_hand_cases_and_antipodality():
    rng = np.random.default_rng(2)
    qs = quat.random(4, rng) if hasattr(quat, "random") else quat.normalize(rng.normal(size=(4, 4)))
    ts = rng.normal(size=(4, 3))
    d = dq.from_rotation_translation(qs, ts)
    w = np.array([0.1, 0.5, 0.3, 0.1])
    ref = dq.blend(d, w)
    assert dq.is_unit(ref)
    flips = np.array([[-1], [1], [-1], [-1]])  # any sign of the non-pivot inputs: the same answer
    assert np.allclose(ref, dq.blend(d * flips, w))
    assert np.allclose(dq.to_matrix(ref), dq.to_matrix(dq.blend(-d, w)))  # pivot flipped too: same transform
    assert np.allclose(dq.blend(d, 7 * w), ref)  # weights need not sum to 1
    assert np.allclose(dq.to_matrix(dq.blend(d, [0, 1, 0, 0])), dq.to_matrix(d[1]))
    # two rotations about one axis through the origin blend to the nlerp rotation
    c = dq.from_rotation_translation(quat.from_axis_angle([0, 0, 1], [0.0, 2.0]), [0, 0, 0])
    r, t = dq.to_rotation_translation(dq.blend(c, [0.5, 0.5]))
    assert abs(abs(r @ quat.from_axis_angle([0, 0, 1], 1.0)) - 1) < 1e-12 and np.allclose(t, 0)
    with pytest.raises(QuatError, match="zero real part"):
        dq.blend(d, np.zeros(4))
    with pytest.raises(QuatError, match="pivot"):
        dq.blend(d, w, pivot=9)


def test_blend_pivot_is_the_largest_weight():
    # rotations of 0°, 100° and 200° about z (half-angles 0°, 50°, 100°): aligned to the first (largest
    # weight), the third is flipped; aligned to the second it is not, and the blends differ
    q = quat.from_axis_angle([0, 0, 1], np.radians([0.0, 100.0, 200.0]))
    d = dq.from_rotation_translation(q, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    w = np.array([0.45, 0.35, 0.2])
    default, first, second = dq.blend(d, w), dq.blend(d, w, pivot=0), dq.blend(d, w, pivot=1)
    assert np.allclose(default, first)
    assert not np.allclose(dq.to_matrix(default), dq.to_matrix(second), atol=1e-3)
    signs = np.array([1.0, 1.0, -1.0])[:, None]  # by hand: Σ sᵢ wᵢ q̂ᵢ with the third flipped
    assert np.allclose(default, dq.normalize(np.einsum("n,ni->i", w, d * signs)))
    assert dq.PIVOT == "largest-weight"


def test_blend_numba_equals_numpy():
    if not _kernels._core.numba_enabled():
        pytest.skip("numba not available")
    rng = np.random.default_rng(3)
    n = _kernels._core.NUMBA_THRESHOLD + 5
    d = dq.from_rotation_translation(quat.normalize(rng.normal(size=(n, 3, 4))), rng.normal(size=(n, 3, 3)))
    w = rng.random((n, 3))
    piv = np.argmax(w, axis=1)
    assert np.allclose(_kernels.blend_nb(d, w, piv), _kernels.blend_np(d, w, piv), rtol=0, atol=1e-14)
    assert np.allclose(dq.blend(d, w), dq.normalize(_kernels.blend_np(d, w, piv)), atol=1e-14)


def test_broadcasting_and_errors():
    d = dq.from_rotation_translation(quat.identity((2, 1)), np.zeros((3, 3)))
    assert d.shape == (2, 3, 8)
    assert dq.transform_points(d, np.zeros(3)).shape == (2, 3, 3)
    assert dq.mul(d, dq.identity()).shape == (2, 3, 8)
    assert dq.blend(np.stack([d, d], axis=-2), np.ones(2)).shape == (2, 3, 8)
    with pytest.raises(QuatError, match=r"expected a of shape \(\.\.\., 8\)"):
        dq.mul(np.zeros(7), dq.identity())
    with pytest.raises(QuatError, match="NaN"):
        dq.transform_points([np.nan] * 8, [0, 0, 0])
    with pytest.raises(QuatError, match="last row"):
        dq.from_matrix(np.ones((4, 4)))
    with pytest.raises(QuatError, match=r"\(\.\.\., 4, 4\)"):
        dq.from_matrix(np.eye(3))


def test_product_and_points_numba_equal_numpy():
    if not _kernels._core.numba_enabled():
        pytest.skip("numba not available")
    rng = np.random.default_rng(5)
    n = _kernels._core.NUMBA_THRESHOLD + 7
    a = dq.normalize(rng.normal(size=(n, 8)))
    b = dq.normalize(rng.normal(size=(n, 8)))
    p = rng.normal(size=(n, 3))
    assert np.allclose(_kernels.mul_nb(a, b), _kernels.mul_np(a, b), rtol=0, atol=1e-14)
    assert np.allclose(_kernels.mul_nb(a, b[0]), _kernels.mul_np(a, b[0]), rtol=0, atol=1e-14)  # broadcast
    assert np.allclose(_kernels.transform_points_nb(a, p), _kernels.transform_points_np(a, p), rtol=0, atol=1e-13)
    assert np.allclose(dq.mul(a, b), _kernels.mul_np(a, b), atol=1e-14)  # the public function takes the kernel
    big = dq.transform_points(a[:, None], p[None, :3])  # (n, 3) points, broadcast
    assert big.shape == (n, 3, 3) and np.allclose(big, _kernels.transform_points_np(a[:, None], p[None, :3]))
