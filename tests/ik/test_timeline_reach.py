"""Timeline reach / look_at moves and the [limits] table of timeline files."""

import numpy as np
import pytest

import quatrig
from quatrig import ik
from quatrig.anim import Timeline
from quatrig.errors import FormatError
from quatrig.figures import humanoid

FILE = """
name = "reach"
fps = 30
duration = 3
[skeleton]
figure = "humanoid"
[limits]
LeftLowerArm = {hinge = [0, -1, 0], range = [0, 140]}
[[move]]
bone = "LeftUpperArm"
start = 0
duration = 0.5
axis = [0, 0, 1]
angle = -60
[[move]]
bone = "LeftHand"
reach = [0.45, 1.45, 0.35]
start = 0.5
duration = 1.0
release = 0.5
hold = 0.5
[[move]]
bone = "Head"
look_at = [0.45, 1.45, 0.35]
start = 0.5
duration = 1.0
"""


def test_file_reach_look_at_and_limits(tmp_path):
    p = tmp_path / "reach.toml"
    p.write_text(FILE)
    clip = quatrig.load(p)
    sk = clip.skeleton
    assert sk.limits["LeftLowerArm"].twist == pytest.approx((0.0, np.radians(140)))
    assert sk.limits["LeftUpperLeg"].kind == "cone"  # the humanoid's own limits are kept
    t = clip.frame_times
    hand = clip.world_positions()[:, sk.index("LeftHand")]
    held = (t >= 1.5) & (t <= 2.0)
    assert np.allclose(hand[held], [0.45, 1.45, 0.35], atol=1e-9)
    # before the reach starts, the hand is where the plain move puts it
    tl = Timeline(sk, clip.metadata["timeline"].moves, duration=3)
    plain = tl.to_clip(30).world_positions()[:, sk.index("LeftHand")]
    assert np.array_equal(hand[t <= 0.5], plain[t <= 0.5])
    assert np.allclose(hand[-1], plain[-1])  # released
    assert sk.limits.violations(clip.rotations).max() < 1e-7
    head = clip.fk()
    j = sk.index("Head")
    fwd = np.einsum("...ij,j->...i", quatrig.quat.to_matrix(head.rotations[-1, j]), [0, 0, 1.0])
    to = np.array([0.45, 1.45, 0.35]) - head.positions[-1, j]
    cos = fwd @ to / np.linalg.norm(to)
    assert cos > 0.95  # looks at the target (within the neck's cone)


def test_moving_target_in_code():
    sk = humanoid()

    def target(t):
        return np.stack([0.4 + 0.1 * np.sin(t), 1.4 + 0 * t, 0.3 + 0 * t], axis=-1)

    tl = Timeline(sk, duration=2).constrain(ik.Reach("LeftHand", target, 0.0, 0.2, limits=False))
    clip = tl.to_clip(20)
    t = clip.frame_times
    hand = clip.world_positions()[:, sk.index("LeftHand")]
    assert np.allclose(hand[t >= 0.2], target(t[t >= 0.2]), atol=1e-9)


@pytest.mark.parametrize(
    "extra,key",
    [
        ('[[move]]\nbone = "LeftHand"\nreach = [1, 2]\nstart = 0\nduration = 1\n', "move[0].reach"),
        ('[[move]]\nbone = "Nope"\nreach = [1, 2, 3]\nstart = 0\nduration = 1\n', "move[0].bone"),
        ('[[move]]\nbone = "LeftHand"\nreach = [1, 2, 3]\nstart = 0\nduration = 1\nspin = 2\n', "move[0].spin"),
        ("[limits]\nLeftLowerArm = {hinge = [0, 0, 0], range = [0, 10]}\n", "limits.LeftLowerArm"),
        ("[limits]\nNope = {fixed = true}\n", "limits.Nope"),
        ('[limits]\npreset = "robot"\n', "limits.preset"),
    ],
)
def test_file_errors_name_the_key(tmp_path, extra, key):
    p = tmp_path / "bad.toml"
    p.write_text('[skeleton]\nfigure = "humanoid"\n' + extra)
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert key in str(e.value) and e.value.line is not None


def test_json_file_and_pickle(tmp_path):
    import json
    import pickle

    data = {"fps": 10, "duration": 1, "skeleton": {"figure": "humanoid"},
            "limits": {"preset": "none", "LeftLowerArm": {"hinge": [0, -1, 0], "range": [0, 90]}},
            "move": [{"bone": "LeftHand", "reach": [0.4, 1.2, 0.3], "start": 0, "duration": 1}]}  # fmt: skip
    p = tmp_path / "r.json"
    p.write_text(json.dumps(data))
    clip = quatrig.load(p)
    lim = clip.skeleton.limits
    assert list(lim.specs) == ["LeftLowerArm"] and lim["LeftLowerArm"].twist[1] == pytest.approx(np.pi / 2)
    sk = pickle.loads(pickle.dumps(humanoid()))
    assert sk.limits == humanoid().limits and sk == humanoid()
