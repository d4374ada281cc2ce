"""``quatrig plot``: figures written for named and automatically chosen joints."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import quatrig
from quatrig import plot
from quatrig.cli.main import main
from support import corpus_files

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "render" / "arms.bvh"


def _inked(fig) -> list[float]:
    """Fraction of non-white pixels inside each axes of a drawn figure."""
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    h = img.shape[0]
    out = []
    for ax in fig.axes:
        b = ax.get_window_extent()
        crop = img[int(h - b.y1) + 2 : int(h - b.y0) - 2, int(b.x0) + 2 : int(b.x1) - 2]
        out.append(float(np.mean(crop.min(-1) < 200)))
    return out


def test_plot_overview_auto_joints(tmp_path):
    out = tmp_path / "p.png"
    assert main(["plot", str(FIXTURE), "-o", str(out), "--dpi", "50"]) == 0
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100
    assert main(["plot", str(FIXTURE), "-o", str(out)]) == 1  # exists, no --force
    # what the page holds: the chosen joints' curves, then speed, trajectories and a 3D pose, every panel inked
    clip = quatrig.load(FIXTURE)
    plot.use_agg()
    fig = plot.overview(clip)
    chosen = [clip.skeleton.names[j] for j in plot.choose_joints(clip)]
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[: 2 * len(chosen) : 2] == chosen
    assert "angular speed of local rotations" in titles and any("trajectories" in t for t in titles)
    assert any(getattr(ax, "name", "") == "3d" for ax in fig.axes)
    assert min(_inked(fig)) > 0.005
    speed = next(ax for ax in fig.axes if ax.get_title().startswith("angular speed"))
    assert {t.get_text() for t in speed.get_legend().get_texts()} == set(chosen)


@pytest.mark.parametrize("kind", ["rotations", "speed", "trajectories", "pose"])
def test_plot_kinds_with_named_joint(tmp_path, kind):
    out = tmp_path / f"{kind}.png"
    assert main(["plot", str(FIXTURE), "-o", str(out), "--kind", kind, "-j", "LeftUpperArm", "--dpi", "40"]) == 0
    assert out.stat().st_size > 1000
    img = iio.imread(out)[..., :3].astype(int)
    assert np.mean(img.min(-1) < 200) > 0.01  # something is drawn, not a blank page
    clip = quatrig.load(FIXTURE)
    plot.use_agg()
    if kind == "rotations":
        fig = plot.rotation_curves(clip, ["LeftUpperArm"])
        assert fig.axes[0].get_title() == "LeftUpperArm"
        assert [ln.get_label() for ln in fig.axes[0].get_lines()] == ["w", "x", "y", "z"]
        assert fig.axes[1].get_ylabel().startswith("Euler angles")
        assert np.ptp(np.concatenate([ln.get_ydata() for ln in fig.axes[1].get_lines()])) > 10  # the arm moves
    elif kind == "speed":
        fig = plot.angular_speed(clip, ["LeftUpperArm"])
        ax = fig.axes[0]
        assert ax.get_ylabel() == "angular speed (deg/s)" and ax.get_lines()[0].get_label() == "LeftUpperArm"
        assert np.max(ax.get_lines()[0].get_ydata()) > 1.0
    elif kind == "trajectories":
        fig = plot.trajectories(clip, ["LeftUpperArm", "RightUpperArm"])
        ax = fig.axes[0]
        named = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        assert [ln.get_label() for ln in named] == ["LeftUpperArm", "RightUpperArm"]
        assert named[0].get_color() != named[1].get_color()  # one colour per joint
        assert ax.yaxis_inverted() and not ax.xaxis_inverted()  # seen from above: +Z down the page
    else:
        fig = plot.pose_3d(clip, 0.0)
        ax = fig.axes[0]
        assert ax.name == "3d" and np.allclose(ax.get_box_aspect(), ax.get_box_aspect()[0])
        assert len(ax.get_lines()) == len(clip.skeleton) - 1  # one line per bone
    assert min(_inked(fig)) > 0.002


def test_unknown_joint_is_one_line(tmp_path, capsys):
    assert main(["plot", str(FIXTURE), "-o", str(tmp_path / "x.png"), "-j", "Tail"]) == 1
    err = capsys.readouterr().err.strip()
    assert "no joint 'Tail'" in err and len(err.splitlines()) == 1
    assert f"quatrig info {FIXTURE}" in err and "..." not in err


def test_typo_in_joint_name_suggests_the_right_one(tmp_path, capsys):
    for typo in ("LeftUperArm", "leftupperarm"):  # a letter missing; the wrong case
        assert main(["plot", str(FIXTURE), "-o", str(tmp_path / "x.png"), "-j", typo]) == 1
        err = capsys.readouterr().err.strip()
        assert f"no joint {typo!r}; did you mean LeftUpperArm" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.png").exists()
    clip = quatrig.load(FIXTURE)
    with pytest.raises(quatrig.QuatrigError, match="did you mean LeftUpperArm"):
        plot.rotation_curves(clip, ["LeftUperArm"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--dpi", "0"], "--dpi: must be a positive whole number"),
        (["--dpi", "-5"], "--dpi: must be a positive whole number"),
        (["--dpi", "7.5"], "--dpi: expected a whole number"),
        (["--kind", "pose", "--time", "-1"], "--time: must be 0 or more"),
        (["--kind", "pose", "--time", "soon"], "--time: expected a number"),
        (["--time", "0.5"], "--time is for --kind pose"),
    ],
)
def test_bad_option_values_are_usage_errors(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as e:
        main(["plot", str(FIXTURE), "-o", str(tmp_path / "p.png"), *argv])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: quatrig plot") and message in err and "Traceback" not in err


def test_time_past_the_end_is_an_error_not_clamped(tmp_path, capsys):
    clip = quatrig.load(FIXTURE)
    out = tmp_path / "p.png"
    assert main(["plot", str(FIXTURE), "-o", str(out), "--kind", "pose", "--time", "99"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"--time must be within 0..{clip.end:.4g} s (the clip's time span)") and not out.exists()
    assert main(["plot", str(FIXTURE), "-o", str(out), "--kind", "pose", "--time", f"{clip.end}", "--dpi", "30"]) == 0


def test_exists_message_and_short_force(tmp_path, capsys):
    out = tmp_path / "p.png"
    out.write_bytes(b"x")
    assert main(["plot", str(FIXTURE), "-o", str(out), "--kind", "pose"]) == 1
    assert f"{out} exists; use --force to replace it" in capsys.readouterr().err
    assert main(["plot", str(FIXTURE), "-o", str(out), "--kind", "pose", "-f", "--dpi", "30"]) == 0
    assert out.stat().st_size > 100


def test_choose_joints_picks_the_moving_ones():
    import quatrig
    from quatrig.plot import choose_joints

    clip = quatrig.load(FIXTURE)
    names = {clip.skeleton.names[j] for j in choose_joints(clip, 3)}
    assert names == {"LeftUpperArm", "RightUpperArm", "LeftUpperLeg"}


def test_choose_joints_skips_noisy_fingers_on_mocap():
    files = list(corpus_files("bvh", "bvh11_cmu_131_01.bvh"))
    if not files:
        pytest.skip("corpus bvh11_cmu_131_01.bvh not present")
    from quatrig.plot import choose_joints

    clip = quatrig.load(files[0])
    names = [clip.skeleton.names[j] for j in choose_joints(clip, 4)]
    assert not any(m in n.lower() for n in names for m in ("thumb", "finger", "toe", "_end")), names
    assert len(names) == 4


def test_speed_axis_ignores_a_one_frame_flip():
    from quatrig.anim import FrameClip
    from quatrig.figures import humanoid
    from quatrig.quat import from_axis_angle

    sk = humanoid()
    n = 200
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    j = sk.index("LeftUpperArm")
    rot[:, j] = from_axis_angle([0, 0, 1], np.linspace(0, 1.0, n))
    rot[100, j] = from_axis_angle([1, 0, 0], np.pi * 0.9)  # one glitched frame: a huge speed spike
    clip = FrameClip(sk, rot, fps=100)
    plot.use_agg()
    ax = plot.angular_speed(clip, ["LeftUpperArm"]).axes[0]
    spike = np.max(ax.get_lines()[0].get_ydata())
    assert ax.get_ylim()[1] < 0.2 * spike  # clipped at the 99th percentile, the steady curve stays readable


def test_gimbal_curves_show_the_same_end():
    from quatrig.render.gimbal import gimbal_demo

    d = gimbal_demo(fps=30)
    assert np.allclose(d.euler_of_slerp[-1], d.euler_lerp[-1]) and np.allclose(d.euler_of_slerp[0], d.euler_lerp[0])
    plot.use_agg()
    fig = plot.gimbal_curves(d)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert any("≡" in t for t in texts) and any(t.startswith("same end") for t in texts)
    ys = np.concatenate([ln.get_ydata() for ln in fig.axes[0].get_lines()])
    assert np.nanmax(np.abs(ys)) <= 180.0 + 1e-9  # no curve unwrapped to 270°


def test_gimbal_legends_sit_below_the_curves():
    from quatrig.render.gimbal import gimbal_demo

    plot.use_agg()
    fig = plot.gimbal_curves(gimbal_demo(fps=30))
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in fig.axes:
        box, leg = ax.get_window_extent(r), ax.get_legend().get_window_extent(r)
        assert leg.y1 <= box.y0 and leg.y0 >= 0, (leg, box)  # under the axes, inside the figure
        for t in ax.texts:
            assert not t.get_window_extent(r).overlaps(leg)
    lo, hi = fig.axes[0].get_ylim()
    assert lo < -180 and hi > 180  # the wrapping curves do not run into the frame


@pytest.mark.parametrize("size", [1, 3, 5, 15])
def test_median_filter_equals_scipy(size, rng):
    from scipy.ndimage import median_filter

    x = rng.normal(size=(40, 3, 4))
    want = median_filter(x, size=(size, 1, 1), mode="nearest")
    np.testing.assert_array_equal(plot.median_filter_frames(x, size), want)
