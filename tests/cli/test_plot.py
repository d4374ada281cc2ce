"""``quatrig plot``: figures written for named and automatically chosen joints."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import pytest

from quatrig.cli.main import main

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "render" / "arms.bvh"


def test_plot_overview_auto_joints(tmp_path):
    out = tmp_path / "p.png"
    assert main(["plot", str(FIXTURE), "-o", str(out), "--dpi", "50"]) == 0
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100
    assert main(["plot", str(FIXTURE), "-o", str(out)]) == 1  # exists, no --force


@pytest.mark.parametrize("kind", ["rotations", "speed", "trajectories", "pose"])
def test_plot_kinds_with_named_joint(tmp_path, kind):
    out = tmp_path / f"{kind}.png"
    assert main(["plot", str(FIXTURE), "-o", str(out), "--kind", kind, "-j", "LeftUpperArm", "--dpi", "40"]) == 0
    assert out.stat().st_size > 1000


def test_unknown_joint_is_one_line(tmp_path, capsys):
    assert main(["plot", str(FIXTURE), "-o", str(tmp_path / "x.png"), "-j", "Tail"]) == 1
    err = capsys.readouterr().err.strip()
    assert "no joint 'Tail'" in err and len(err.splitlines()) == 1


def test_choose_joints_picks_the_moving_ones():
    import quatrig
    from quatrig.plot import choose_joints

    clip = quatrig.load(FIXTURE)
    names = {clip.skeleton.names[j] for j in choose_joints(clip, 3)}
    assert names == {"LeftUpperArm", "RightUpperArm", "LeftUpperLeg"}
