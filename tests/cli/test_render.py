"""``quatrig render``: files written, never overwritten without --force, exit codes 0/1/2."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import pytest

from quatrig.cli.main import main

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "render" / "arms.bvh"


@pytest.fixture(scope="module", autouse=True)
def _needs_gl():
    from quatrig.errors import RenderError
    from quatrig.render.context import create_offscreen_context

    try:
        create_offscreen_context().release()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")


def test_render_gif_and_refuse_overwrite(tmp_path, capsys):
    out = tmp_path / "a.gif"
    assert main(["render", str(FIXTURE), "-o", str(out), "--size", "160x120", "--frames", "0:6", "-q"]) == 0
    assert iio.imread(out, index=None).shape[:3] == (6, 120, 160)
    assert "wrote" in capsys.readouterr().out
    assert main(["render", str(FIXTURE), "-o", str(out), "--size", "160x120", "-q"]) == 1
    err = capsys.readouterr().err
    assert "already exists" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert main(["render", str(FIXTURE), "-o", str(out), "--size", "160x120", "--frames", "0:3", "-q", "-f"]) == 0
    assert iio.imread(out, index=None).shape[0] == 3


def test_render_one_frame_png_and_mp4(tmp_path):
    png = tmp_path / "shot.png"
    assert main(["render", str(FIXTURE), "--frame", "5", "-o", str(png), "--size", "200x100", "--camera", "front"]) == 0
    assert iio.imread(png).shape == (100, 200, 3)
    mp4 = tmp_path / "clip.mp4"
    assert main(["render", str(FIXTURE), "-o", str(mp4), "--size", "160x120", "--fps", "12", "-q", "--axes"]) == 0
    assert iio.imread(mp4).shape == (12, 120, 160, 3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["-o", "x.avi"], "must end in"),
        (["-o", "x.png", "--size", "big"], "size must look like"),
        (["-o", "x.png", "--frame", "999"], "empty"),
        (["-o", "x.png", "--camera", "sideways"], "--camera must be"),
        (["-o", "x.png", "--color", "mauve"], "colour"),
    ],
)
def test_user_errors_are_one_line_exit_1(tmp_path, capsys, argv, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(FIXTURE), *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_missing_file_and_usage(tmp_path, capsys):
    assert main(["render", str(tmp_path / "none.bvh"), "-o", str(tmp_path / "x.png")]) == 1
    with pytest.raises(SystemExit) as e:
        main(["render", str(FIXTURE)])  # -o is required
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["render", "--help"])
    assert e.value.code == 0
