"""Per-bone timelines: before start, after the end, eased in between; relative moves, repeats, the demo."""

import numpy as np
import pytest

from quatrig import quat
from quatrig.anim import Move, Timeline, ease
from quatrig.anim.demos import DEMOS, wave, wave_timeline
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid

Z = [0, 0, 1]


def same_rot(a, b, atol=1e-9):
    return np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1) < atol)


@pytest.fixture
def sk():
    return humanoid()


@pytest.mark.parametrize("easing", ["linear", "smoothstep", "ease-in-quad", "ease-out-cubic", "ease-in-out-sine"])
def test_move_before_after_and_eased_between(sk, easing):
    init = quat.from_axis_angle([1, 0, 0], 0.4)
    target = quat.from_axis_angle([0, 1, 1], 1.2)
    tl = Timeline(sk, initial={"LeftLowerArm": init})
    tl.move("LeftLowerArm", start=1.0, duration=2.0, quat=target, easing=easing)
    j = sk.index("LeftLowerArm")
    r = tl.sample([0.0, 0.99, 1.0, 3.0, 3.01, 10.0]).rotations[:, j]
    assert same_rot(r[:3], np.array([init] * 3))
    assert same_rot(r[3:], np.array([target] * 3))
    for u in (0.1, 0.5, 0.8):
        got = tl.sample(1.0 + 2.0 * u).rotations[j]
        e = float(ease(easing, u))
        assert same_rot(got, quat.slerp(init, target, e)), u
    other = tl.sample([0.0, 2.0]).rotations[:, sk.index("RightHand")]
    assert same_rot(other, np.array([[1, 0, 0, 0]] * 2))


def test_relative_local_and_parent(sk):
    init = quat.from_axis_angle([1, 0, 0], np.pi / 2)
    delta = quat.from_axis_angle(Z, 0.7)
    for rel, expect in (("local", quat.mul(init, delta)), ("parent", quat.mul(delta, init))):
        tl = Timeline(sk, initial={"Head": init}).move("Head", 0, 1, quat=delta, relative=rel)
        assert same_rot(tl.sample(2.0).rotations[sk.index("Head")], expect), rel


def test_relative_turn_keeps_its_direction_beyond_180(sk):
    tl = Timeline(sk).move("Hips", 0, 1, axis=[0, 1, 0], angle=270, degrees=True, relative=True, easing="linear")
    q = tl.sample(np.linspace(0, 1, 28)).rotations[:, 0]
    yaw = np.unwrap([quat.to_axis_angle(x)[1] * np.sign(quat.to_axis_angle(x)[0][1] or 1) for x in q])
    assert np.all(np.diff(yaw) > 0)
    assert np.isclose(quat.angle(q[0], q[-1]), np.pi / 2)  # ends at 270° = -90°


def test_absolute_target_takes_shortest_arc(sk):
    tl = Timeline(sk).move("Hips", 0, 1, axis=[0, 1, 0], angle=270, degrees=True, easing="linear")
    mid = tl.sample(0.5).rotations[0]
    assert np.isclose(quat.angle(mid, [1, 0, 0, 0]), np.pi / 4)


def test_repeat_alternate_waves_back_and_forth(sk):
    tl = Timeline(sk).move("Neck", 1.0, 0.5, axis=Z, angle=0.6, repeat=4, alternate=True)
    j = sk.index("Neck")
    ang = lambda t: quat.angle(tl.sample(t).rotations[j], [1, 0, 0, 0])  # noqa: E731
    assert np.isclose(ang(1.5), 0.6) and np.isclose(ang(2.0), 0, atol=1e-12)
    assert np.isclose(ang(2.5), 0.6) and np.isclose(ang(3.0), 0, atol=1e-12) and np.isclose(ang(9.0), 0, atol=1e-12)
    assert tl.end == 3.0
    tl3 = Timeline(sk).move("Neck", 0.0, 0.5, axis=Z, angle=0.6, repeat=3, alternate=True)
    assert np.isclose(quat.angle(tl3.sample(5.0).rotations[j], [1, 0, 0, 0]), 0.6)


def test_later_move_starts_from_current_rotation(sk):
    j = sk.index("LeftHand")
    tl = Timeline(sk).move("LeftHand", 0, 2, axis=Z, angle=1.0, easing="linear")
    tl.move("LeftHand", 1.0, 1.0, quat=[1, 0, 0, 0], easing="linear")  # takes over half way
    assert np.isclose(quat.angle(tl.sample(1.0).rotations[j], [1, 0, 0, 0]), 0.5)
    assert np.isclose(quat.angle(tl.sample(1.5).rotations[j], [1, 0, 0, 0]), 0.25)
    assert same_rot(tl.sample(3.0).rotations[j], np.array([1.0, 0, 0, 0]))


def test_zero_duration_is_a_jump(sk):
    tl = Timeline(sk).move("Head", 1.0, 0.0, axis=Z, angle=0.5)
    r = tl.sample([0.99, 1.0]).rotations[:, sk.index("Head")]
    assert np.isclose(quat.angle(r[0], [1, 0, 0, 0]), 0) and np.isclose(quat.angle(r[1], [1, 0, 0, 0]), 0.5)


def test_bad_moves_raise(sk):
    with pytest.raises(QuatrigError, match="no bone"):
        Timeline(sk).move("Tail", 0, 1, axis=Z, angle=1)
    with pytest.raises(QuatrigError, match="exactly one"):
        Timeline(sk).move("Head", 0, 1, axis=Z, angle=1, quat=[1, 0, 0, 0])
    with pytest.raises(QuatrigError, match="repeat"):
        Move("Head", 0, 1, [1, 0, 0, 0], repeat=0)
    with pytest.raises(QuatrigError, match="easing"):
        Move("Head", 0, 1, [1, 0, 0, 0], easing="bouncy")


def test_to_clip_frames_match_exact_samples(sk):
    tl = Timeline(sk, fps=24).move("LeftUpperArm", 0.1, 0.9, euler=[0, 0, 80], order="XYZ", degrees=True)
    clip = tl.to_clip()
    assert len(clip) == int(np.ceil(24 * 1.0)) + 1 and clip.fps == 24
    assert same_rot(clip.rotations, tl.sample(clip.frame_times).rotations)


# ---------------------------------------------------------------------------- the demo
def test_demo_registry_and_shape():
    clip = DEMOS["wave"]()
    assert len(clip.skeleton) == 31 and 6.0 <= clip.duration <= 10.0
    assert clip.rotations.shape == (len(clip), 31, 4)


def test_wave_loops_cleanly_and_starts_relaxed():
    clip = wave()
    sk = clip.skeleton
    init = wave_timeline().initial  # each bone's own initial orientation
    assert same_rot(clip.rotations[0], init) and same_rot(clip.rotations[-1], init)
    arms = [sk.index(f"{s}{b}") for s in ("Left", "Right") for b in ("UpperArm", "LowerArm")]
    assert not same_rot(init[arms], sk.rest_rotations[arms], 1e-3)  # not the T-pose
    pos = clip.world_positions()
    for side in ("Left", "Right"):  # arms hang down at the start and the end, hands a little in front
        for f in (0, -1):
            hand, shoulder = pos[f, sk.index(f"{side}Hand_End")], pos[f, sk.index(f"{side}UpperArm")]
            assert hand[1] < shoulder[1] - 0.5 and 0 < hand[2] < 0.2 and abs(hand[0]) < abs(shoulder[0]) + 0.2
    # smooth over the loop seam: the step across it is no bigger than typical steps
    pos = clip.world_positions()
    seam = np.abs(clip.sample(clip.end + 1 / clip.fps, loop=True).rotations - clip.rotations[1]).max()
    assert seam < 1e-9
    step = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max()
    assert step < 0.05  # no jumps anywhere (m per frame at 60 fps)
    # across the seam (last frame → frame 1 of the next cycle) the motion is as smooth as anywhere:
    # the figure is at rest at both ends, so the steps there are tiny compared with the typical step
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1)
    assert np.allclose(pos[-1], pos[0], atol=1e-12)
    assert steps[0] < 0.1 * np.median(steps[steps > 0]) and steps[-1] < 0.1 * np.median(steps[steps > 0])


def test_wave_raises_both_hands_above_head_and_waves():
    clip = wave()
    sk = clip.skeleton
    pos = clip.world_positions()
    head = pos[:, sk.index("Head_End"), 1].max()
    for side, sx in (("Left", 1), ("Right", -1)):
        hand = pos[:, sk.index(f"{side}Hand_End")]
        assert hand[:, 1].max() > head  # raised above the head
        mid = (clip.frame_times > 2.0) & (clip.frame_times < 5.6)
        x = hand[mid, 0] * sx
        crossings = np.sum(np.diff(np.sign(x - x.mean())) != 0)
        assert crossings >= 6  # waving side to side


def test_wave_bones_start_staggered():
    tl = wave_timeline()
    firsts = {}
    for m in tl.moves:
        firsts[m.bone] = min(firsts.get(m.bone, np.inf), m.start)
    for side in ("Left", "Right"):
        chain = [firsts[f"{side}{b}"] for b in ("Shoulder", "UpperArm", "LowerArm", "Hand")]
        assert chain == sorted(chain) and len(set(chain)) == 4
    assert firsts["RightShoulder"] > firsts["LeftShoulder"]


def test_repeat_absolute_restarts_relative_accumulates(sk):
    j = sk.index("LeftHand")
    ang = lambda tl, t: quat.angle(tl.sample(t).rotations[j], [1, 0, 0, 0])  # noqa: E731
    tl = Timeline(sk).move("LeftHand", 0, 1, axis=Z, angle=1.0, repeat=3, easing="linear")
    assert np.isclose(ang(tl, 0.999), 0.999) and np.isclose(ang(tl, 1.0), 0, atol=1e-12)  # pops back
    assert np.isclose(ang(tl, 1.5), 0.5) and np.isclose(ang(tl, 5.0), 1.0)
    for rel in ("local", "parent"):
        tl = Timeline(sk).move("LeftHand", 0, 1, axis=Z, angle=1.0, repeat=3, relative=rel, easing="linear")
        t = np.linspace(0, 3, 61)
        q = tl.sample(t).rotations[:, j]
        expect = quat.from_axis_angle(Z, t)  # a steady 1 rad/s spin, no pop between repetitions
        assert same_rot(q, expect, 1e-12), rel
        assert np.isclose(ang(tl, 10.0), 3.0)
    # alternate relative: back and forth, not accumulating
    tl = Timeline(sk).move("LeftHand", 0, 1, axis=Z, angle=1.0, repeat=4, relative=True, alternate=True)
    assert np.isclose(ang(tl, 1.0), 1.0) and np.isclose(ang(tl, 2.0), 0, atol=1e-12) and np.isclose(ang(tl, 9), 0)


def test_the_wave_demo_keeps_within_the_humanoids_own_joint_limits():
    """Elbows are hinges: the forearm only flexes; the arm's roll is the upper arm's (humeral) twist."""
    from quatrig.anim.demos import wave
    from quatrig.figures import humanoid

    clip = wave(60)
    assert humanoid().limits.violations(clip.rotations).max() < 1e-9
