"""``quatrig demo reach``: limits on next to limits off, rendered headless."""

import imageio.v3 as iio
import numpy as np
import pytest

from quatrig.cli.main import main
from quatrig.ik.demos import reach_demo


def test_reach_demo_data():
    d = reach_demo(fps=10)
    on, off = d.violations()
    assert on < 1e-7 and off > np.radians(90)  # the free elbow bends far the wrong way
    sk = d.clip_limited.skeleton
    hand = sk.index("LeftHand")
    err_on = np.linalg.norm(d.clip_limited.world_positions()[:, hand] - d.target, axis=1)
    assert np.median(err_on[d.times >= 1.0]) < 1e-3  # and the limited hand still follows the target
    assert err_on[d.times >= 1.0].max() < 2e-3  # at every frame (near the chest too, where the elbow folds)


def test_reach_demo_renders(tmp_path):
    from quatrig.errors import RenderError
    from quatrig.render.context import create_offscreen_context

    try:
        create_offscreen_context().release()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")
    out = tmp_path / "reach.mp4"
    assert main(["demo", "reach", "--out", str(out), "--size", "160x96", "--fps", "4", "-q"]) == 0
    frames = iio.imread(out)
    assert frames.shape == (33, 96, 160, 3)
    assert frames[16].std() > 5  # something is drawn
