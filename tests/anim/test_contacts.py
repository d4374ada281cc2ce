"""Foot contacts: thresholds, hysteresis, short contacts, skating; corpus walks."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig.anim import KeyframeClip, Track, demos
from quatrig.anim.contacts import _hysteresis, contacts, figure_height, foot_joints, skating
from quatrig.figures import humanoid
from support import corpus_files


def _hips_clip(times, positions):
    sk = humanoid()
    track = Track(times, np.asarray(positions, dtype=float) + sk.offsets[0])
    return KeyframeClip(sk, translations={"Hips": track}).to_frames(60)


def test_foot_joints_by_name():
    assert foot_joints(humanoid()) == ("LeftFoot", "LeftToe", "RightFoot", "RightToe")


def test_standing_figure_is_always_in_contact():
    c = contacts(demos.wave())
    assert c.mask.all() and c.count().tolist() == [1, 1, 1, 1]


def test_jump_lifts_every_foot_out_of_contact():
    # the whole figure rises 0.4 m between t = 1 and 1.2 s, stays up until 2 s, lands at 2.2 s
    clip = _hips_clip([0, 1, 1.2, 2, 2.2, 3], [[0, 0, 0], [0, 0, 0], [0, 0.4, 0], [0, 0.4, 0], [0, 0, 0], [0, 0, 0]])
    c = contacts(clip)
    t = c.times
    assert c.mask[t < 0.95].all()
    assert not c.mask[(t > 1.1) & (t < 2.1)].any()
    assert c.mask[t > 2.3].all()
    assert c.count().tolist() == [2, 2, 2, 2]


def test_thresholds_scale_with_the_figure_units():
    # the same jump in centimetres: the same contacts
    sk = humanoid()
    cm = sk.replace(offsets=sk.offsets * 100)
    times = [0, 1, 1.2, 2, 2.2, 3]
    up = np.array([[0, 0, 0], [0, 0, 0], [0, 40, 0], [0, 40, 0], [0, 0, 0], [0, 0, 0]], dtype=float)
    clip_cm = KeyframeClip(cm, translations={"Hips": Track(times, up + cm.offsets[0])}).to_frames(60)
    clip_m = _hips_clip(times, up / 100)
    assert figure_height(cm) == pytest.approx(100 * figure_height(sk))
    np.testing.assert_array_equal(contacts(clip_cm).mask, contacts(clip_m).mask)


def test_sliding_feet_are_measured_as_skating():
    # the figure glides along X at 0.1 m/s: every planted foot slides at 0.1 m/s
    clip = _hips_clip([0, 2], [[0, 0, 0], [0.2, 0, 0]])
    c = contacts(clip)
    assert c.mask.all()
    np.testing.assert_allclose(skating(clip, c), 0.1, rtol=1e-9)
    assert np.all(skating(demos.wave()) < 1e-9)


def test_hysteresis_holds_state_between_the_bands():
    on = np.array([0, 1, 0, 0, 0, 0, 1, 0], dtype=bool)[:, None]
    off = np.array([1, 0, 0, 1, 0, 0, 0, 0], dtype=bool)[:, None]
    np.testing.assert_array_equal(_hysteresis(on, off)[:, 0], [0, 1, 1, 0, 0, 0, 1, 1])


def test_hovering_foot_does_not_flicker():
    # hips bob ±1 mm around a height that puts the feet at the threshold: one contact state, not many
    sk = humanoid()
    h = 0.06 * figure_height(sk)
    t = np.linspace(0, 2, 121)
    y = h + 0.001 * np.sin(2 * np.pi * 10 * t)
    y[:10] = 0.0  # planted at the start so the ground is known
    clip = KeyframeClip(sk, translations={"Hips": Track(t, np.c_[0 * t, y, 0 * t] + sk.offsets[0])}).to_frames(60)
    c = contacts(clip, ["LeftToe"], speed=10.0)
    assert c.count()[0] == 1


def test_short_contacts_are_dropped():
    up, down = [0, 0.4, 0], [0, 0, 0]
    clip = _hips_clip([0, 1, 1.01, 1.03, 1.04, 2], [up, up, down, down, up, up])
    c = contacts(clip, ground=0.0, speed=100.0, min_duration=0.2)
    assert not c.mask.any()


def test_bad_arguments_are_named():
    with pytest.raises(quatrig.QuatrigError, match="hysteresis"):
        contacts(demos.wave(), hysteresis=-1)
    with pytest.raises(quatrig.QuatrigError, match="thresholds"):
        contacts(demos.wave(), height=0)
    with pytest.raises(quatrig.SkeletonError):
        contacts(demos.wave(), ["NoSuchFoot"])


@pytest.mark.parametrize("path", corpus_files("bvh", "*walk*"), ids=lambda p: p.name)
def test_corpus_walks_have_alternating_steps(path):
    clip = quatrig.load(path)
    c = contacts(clip)
    steps = c.count()
    assert steps.min() >= (2 if clip.duration > 2 else 1), (path.name, clip.duration, steps)
    # a walk plants each foot a good part of the time, never always or never
    frac = c.mask.mean(axis=0)
    assert np.all((frac > 0.2) & (frac < 0.9)), (path.name, frac)
