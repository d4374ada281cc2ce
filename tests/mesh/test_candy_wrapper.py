"""The candy wrapper: a closed two-bone cylinder twisted and bent; LBS loses volume, DQS keeps it.

The volumes are the signed divergence-theorem volume of the deformed closed mesh
(``quatrig.mesh.volume``) over the rest volume.  docs/skinning.md reports the same table.
"""

from __future__ import annotations

import numpy as np
import pytest

from quatrig import quat
from quatrig.mesh import limb, volume


def kept(kind: str, degrees, method: str):
    sk, m = limb()
    axis = [1, 0, 0] if kind == "twist" else [0, 0, 1]
    rot = np.tile(sk.rest_rotations, (len(degrees), 1, 1))
    rot[:, 1] = quat.from_axis_angle(axis, np.radians(degrees))
    return volume(m.deform(sk.fk(rot), method), m.indices) / volume(m.positions, m.indices)


def test_volume_of_known_solids():
    sk, m = limb(length=2.0, radius=0.25, sides=256, rings=3)
    assert volume(m.positions, m.indices) == pytest.approx(np.pi * 0.25**2 * 2.0, rel=1e-3)
    flipped = m.indices[:, [0, 2, 1]]
    assert volume(m.positions, flipped) == pytest.approx(-volume(m.positions, m.indices))
    moved = quat.rotate(quat.from_axis_angle([1, 2, 3], 0.7), m.positions) + [5, -3, 2]
    assert volume(moved, m.indices) == pytest.approx(volume(m.positions, m.indices), rel=1e-12)


def test_candy_wrapper_twist():
    angles = [90, 135, 175]
    lbs, dqs = kept("twist", angles, "lbs"), kept("twist", angles, "dqs")
    assert np.all(dqs >= 0.99), dqs  # DQS keeps ≥ 99 % at every twist, 175° included
    assert lbs[2] < 0.8 and np.all(np.diff(lbs) < 0), lbs  # LBS collapses, more with every degree
    assert np.all(dqs - lbs > 0.1)


def test_bend():
    lbs, dqs = kept("bend", [90, 135], "lbs"), kept("bend", [90, 135], "dqs")
    assert np.all(dqs >= 0.99) and np.all(lbs < 0.95), (lbs, dqs)


def test_lbs_cross_section_shrinks_to_a_point_near_180():
    sk, m = limb(rings=65)
    rot = np.tile(sk.rest_rotations, (1, 1, 1))
    rot[0, 1] = quat.from_axis_angle([1, 0, 0], np.radians(179.9))
    p = m.deform(sk.fk(rot))[0]
    mid = np.abs(m.positions[:, 0] - 1.0) < 1e-9  # the ring at the joint (weights ½, ½)
    assert mid.sum() == 32 and np.linalg.norm(p[mid, 1:], axis=1).max() < 1e-3 * 0.25
