"""The Quaternion convenience class."""

import numpy as np
import pytest

from quatrig import Quaternion, QuatError
from quatrig import quat as Q


def test_operators_and_methods(rng):
    a = Quaternion(Q.random(5, rng))
    b = Quaternion(Q.random(5, rng))
    assert np.allclose((a * b).array, Q.mul(a.array, b.array))
    assert np.allclose((a * a.inverse()).array, Q.identity(5))
    v = rng.normal(size=(5, 3))
    assert np.allclose(a.rotate(v), Q.rotate(a.array, v))
    assert np.allclose((2 * a).normalized().array, a.array)
    assert a.isclose(-a).all()
    assert np.allclose(a.conj().array, Q.conj(a.array))


def test_constructors():
    q = Quaternion.from_axis_angle([0, 0, 1], 90, degrees=True)
    assert np.allclose(q.rotate([1, 0, 0]), [0, 1, 0])
    assert Quaternion.from_euler([0, 0, 90], "XYZ", degrees=True).isclose(q)
    assert Quaternion.from_matrix(q.to_matrix()).isclose(q)
    assert Quaternion.from_rotvec(q.to_rotvec()).isclose(q)
    assert Quaternion.between([1, 0, 0], [0, 1, 0]).isclose(q)
    assert Quaternion().isclose(Quaternion.identity())


def test_container_behaviour():
    q = Quaternion(Q.identity((4,)))
    assert len(q) == 4 and q.shape == (4,)
    assert isinstance(q[1:3], Quaternion) and len(q[1:3]) == 2
    assert np.asarray(q).shape == (4, 4)
    assert q.w.tolist() == [1, 1, 1, 1]
    with pytest.raises(TypeError):
        len(Quaternion())
    assert "w=1" in repr(Quaternion())


def test_bad_input():
    with pytest.raises(QuatError, match=r"expected q of shape"):
        Quaternion([1, 2, 3])
    with pytest.raises(QuatError):
        Quaternion([0, 0, 0, 0]).normalized()


def test_to_euler_passes_lock_options():
    angles, lock = Quaternion.from_euler([0.2, np.pi / 2, 0.1], "XYZ").to_euler("XYZ", return_lock=True)
    assert lock and angles[2] == 0.0
