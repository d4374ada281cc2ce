"""``quatrig demo``: with no display it renders quatrig-demo.mp4 in the current folder and says where."""

from __future__ import annotations

import imageio.v3 as iio
import pytest

from quatrig.cli.main import main


@pytest.fixture(autouse=True)
def _needs_gl():
    from quatrig.errors import RenderError
    from quatrig.render.context import create_offscreen_context

    try:
        create_offscreen_context().release()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")


def test_headless_demo_writes_mp4_here(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["demo", "--size", "160x96", "--fps", "4", "-q"]) == 0
    out = tmp_path / "quatrig-demo.mp4"
    frames = iio.imread(out)
    assert frames.shape[1:] == (96, 160, 3) and frames.shape[0] == 33  # 8 s at 4 fps
    cap = capsys.readouterr()
    assert str(out) in cap.err + cap.out
    size = out.stat().st_size
    # again: the next free name, said so; the first file is left alone
    assert main(["demo", "--size", "160x96", "--fps", "2", "-q"]) == 0
    second = tmp_path / "quatrig-demo-2.mp4"
    assert iio.imread(second).shape[0] == 17 and out.stat().st_size == size
    cap = capsys.readouterr()
    assert "quatrig-demo-2.mp4" in cap.err and str(second) in cap.err + cap.out
    # an explicit --out is never replaced without --force (-f)
    assert main(["demo", "--out", str(out), "--size", "160x96", "--fps", "2", "-q"]) == 1
    assert capsys.readouterr().err.strip() == f"quatrig demo: error: {out} exists; use --force to replace it"
    assert main(["demo", "--out", str(out), "--size", "160x96", "--fps", "2", "-q", "-f"]) == 0
    assert iio.imread(out).shape[0] == 17


def test_bad_values_are_usage_errors(capsys):
    for argv in (["--fps", "0"], ["--size", "1280*720"], ["--samples", "-3"], ["--window-size", "0x0"]):
        with pytest.raises(SystemExit) as e:
            main(["demo", "--out", "never.gif", *argv])
        assert e.value.code == 2
        assert "usage: quatrig demo" in capsys.readouterr().err


def test_gimbal_demo_to_file_with_plot(tmp_path):
    out = tmp_path / "g.gif"
    assert main(["demo", "gimbal", "--out", str(out), "--size", "160x96", "--fps", "5", "-q"]) == 0
    from PIL import Image, ImageSequence

    # 5.2 s at 5 fps = 27 frames; identical frames of the holds are merged by GIF, the timing is kept
    with Image.open(out) as im:
        total_ms = sum(f.info["duration"] for f in ImageSequence.Iterator(im))
    assert total_ms == 27 * 200
    assert (tmp_path / "g-curves.png").stat().st_size > 5000


def test_list_and_unknown(capsys):
    assert main(["demo", "--list"]) == 0
    names = capsys.readouterr().out.split()
    assert "wave" in names and "gimbal" in names
    assert main(["demo", "moonwalk"]) == 1
    assert "no demo 'moonwalk'" in capsys.readouterr().err


def test_twist_demo_to_png_with_its_plot(tmp_path, capsys):
    out = tmp_path / "twist.png"
    assert main(["demo", "twist", "--out", str(out), "--size", "320x180", "--frames", "180:181", "-q"]) == 0
    img = iio.imread(out)[..., :3].astype(int)
    assert img.shape == (180, 320, 3)
    assert (img[..., 0] > img[..., 2] + 40).mean() > 0.005 and (img[..., 2] > img[..., 0] + 40).mean() > 0.005
    assert (tmp_path / "twist-curves.png").stat().st_size > 5000
    assert "volume kept by LBS and DQS" in capsys.readouterr().out
    names = (main(["demo", "--list"]), capsys.readouterr().out.split())[1]
    assert "twist" in names
