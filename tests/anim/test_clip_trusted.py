"""``FrameClip._trusted`` gives the checked constructor's clip for arrays that already pass its checks."""

import numpy as np
import pytest

from quatrig.anim.clip import FrameClip
from quatrig.skeleton import humanoid


@pytest.mark.parametrize("frames", [1, 2, 37])
def test_trusted_clip_equals_the_checked_one_on_valid_arrays(frames):
    sk = humanoid()
    rng = np.random.default_rng(frames)
    q = rng.normal(size=(frames, len(sk), 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    checked = FrameClip(sk, q, np.broadcast_to(sk.offsets, (frames, len(sk), 3)) + rng.normal(size=(frames, 1, 3)),
                        fps=24, start=0.5, name="walk", metadata={"a": 1})  # fmt: skip
    fast = FrameClip._trusted(sk, checked.rotations, checked.translations, 24, start=0.5, name="walk",
                              metadata={"a": 1})  # fmt: skip
    assert fast.rotations is checked.rotations and fast.translations is checked.translations
    for attr in ("fps", "start", "end", "name", "metadata", "interpolation", "meshes", "skeleton"):
        assert getattr(fast, attr) == getattr(checked, attr), attr
    t = np.linspace(0.4, checked.end + 0.1, 50)
    np.testing.assert_array_equal(fast.fk(t).positions, checked.fk(t).positions)
    assert repr(fast) == repr(checked)
