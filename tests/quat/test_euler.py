"""Euler angles in all 12 orders, both kinds, against scipy; gimbal lock."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quatrig import QuatError
from quatrig import quat as Q
from support import same_rotation

ORDERS = list(Q.ORDERS)


def test_there_are_24_names():
    assert len(ORDERS) == 24 and len(set(o.lower() for o in ORDERS)) == 12


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("degrees", [False, True])
def test_from_euler_matches_scipy(order, degrees, rng):
    angles = rng.uniform(-np.pi, np.pi, size=(200, 3))
    if degrees:
        angles = np.rad2deg(angles)
    q = Q.from_euler(angles, order, degrees=degrees)
    ref = Rotation.from_euler(order, angles, degrees=degrees)
    assert same_rotation(q, Q.from_scipy(ref))


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("degrees", [False, True])
def test_to_euler_matches_scipy(order, degrees, rng):
    q = Q.random(300, rng)
    angles = Q.to_euler(q, order, degrees=degrees)
    ref = Rotation.from_quat(Q.to_xyzw(q)).as_euler(order, degrees=degrees)
    assert np.allclose(angles, ref, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_middle_axis_near_lock(order, rng):
    """Angles around ±90° (Tait–Bryan) or 0/180° (proper) of the middle axis: round trip stays exact."""
    symmetric = order[0].lower() == order[2].lower()
    limits = [0.0, np.pi] if symmetric else [-np.pi / 2, np.pi / 2]
    angles = rng.uniform(-np.pi, np.pi, size=(400, 3))
    eps = np.array([0.0, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3, 1e-1])
    mids = np.concatenate([lim + np.sign(np.mean(limits) - lim) * eps for lim in limits])
    angles[: len(mids) * 20, 1] = np.repeat(mids, 20)[: len(angles)]
    q = Q.from_euler(angles, order)
    back = Q.to_euler(q, order)
    assert same_rotation(Q.from_euler(back, order), q, atol=1e-12)
    # away from the lock itself, the angles agree with scipy's
    far = np.min(np.abs(angles[:, 1:2] - np.array(limits)), axis=1) > 1e-5
    ref = Rotation.from_quat(Q.to_xyzw(q[far])).as_euler(order)
    assert np.allclose(back[far], ref, atol=1e-7)


@pytest.mark.parametrize("order", ORDERS)
def test_lock_reported_and_third_angle_zero(order):
    symmetric = order[0].lower() == order[2].lower()
    mid = 0.0 if symmetric else np.pi / 2
    angles = np.array([[0.3, mid, 0.4], [0.3, 0.7, 0.4]])
    q = Q.from_euler(angles, order)
    back, lock = Q.to_euler(q, order, return_lock=True)
    assert lock.tolist() == [True, False]
    assert back[0, 2] == 0.0
    assert same_rotation(Q.from_euler(back, order), q, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_angle_ranges(order, rng):
    q = Q.random(1000, rng)
    a = Q.to_euler(q, order)
    assert np.all(np.abs(a[:, [0, 2]]) <= np.pi + 1e-12)
    if order[0].lower() == order[2].lower():
        assert np.all((a[:, 1] >= -1e-12) & (a[:, 1] <= np.pi + 1e-12))
    else:
        assert np.all(np.abs(a[:, 1]) <= np.pi / 2 + 1e-12)


def test_bvh_order_meaning():
    # 'ZXY' intrinsic = Rz · Rx · Ry
    a = np.array([0.3, -0.2, 0.5])
    rz = Q.from_axis_angle([0, 0, 1], a[0])
    rx = Q.from_axis_angle([1, 0, 0], a[1])
    ry = Q.from_axis_angle([0, 1, 0], a[2])
    assert np.allclose(Q.from_euler(a, "ZXY"), Q.mul(Q.mul(rz, rx), ry))
    # extrinsic 'zxy' = Ry · Rx · Rz
    assert np.allclose(Q.from_euler(a, "zxy"), Q.mul(Q.mul(ry, rx), rz))


def test_double_cover_gives_same_angles(rng):
    q = Q.random(100, rng)
    assert np.allclose(Q.to_euler(q, "XYZ"), Q.to_euler(-q, "XYZ"))


def test_stacked_shapes():
    a = np.zeros((2, 5, 3))
    assert Q.from_euler(a, "xyz").shape == (2, 5, 4)
    assert Q.to_euler(Q.identity((2, 5)), "XYZ").shape == (2, 5, 3)


@pytest.mark.parametrize("bad", ["XYY", "xYz", "ABC", "XY", "", "XYZX", 3])
def test_bad_order_names(bad):
    with pytest.raises(QuatError, match="expected order"):
        Q.from_euler([0, 0, 0], bad)


def test_bad_angles_shape():
    with pytest.raises(QuatError, match=r"expected angles of shape \(\.\.\., 3\)"):
        Q.from_euler([0, 0], "XYZ")
