"""``quatrig play``: a real glfw window under Xvfb (started here; skipped when Xvfb is missing)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from quatrig.cli.main import main
from support import corpus_files

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "render" / "arms.bvh"
RED = "#ff1010"


def _bvh_file() -> Path:
    """A corpus BVH when the corpus is there (the BVH reader must read it), else our own fixture."""
    for f in corpus_files("bvh", "bvh11_cmu_131_01.bvh"):
        return f
    return FIXTURE


@pytest.fixture(scope="module")
def xvfb():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(10)


def _red_pixels(path: Path) -> int:
    img = iio.imread(path)[..., :3].astype(int)
    return int(np.sum((img[..., 0] >= 1.6 * img[..., 1:].max(-1)) & (img[..., 0] >= 60)))


def _env(display: str) -> dict:
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    return env


@pytest.mark.window
def test_window_screenshot_shows_the_figure(xvfb, tmp_path):
    shot = tmp_path / "shot.png"
    cmd = [sys.executable, "-m", "quatrig", "play", str(_bvh_file()), "--window-size", "400x300", "--color", RED,
           "--screenshot-after", "1.0", "--screenshot", str(shot), "--quit-after", "1.5"]  # fmt: skip
    res = subprocess.run(cmd, env=_env(xvfb), cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert iio.imread(shot).shape[:2] == (300, 400)
    assert _red_pixels(shot) > 300  # the figure is in the window, drawn in its colour


@pytest.mark.window
def test_s_key_through_xdotool_saves_a_screenshot(xvfb, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    cmd = [sys.executable, "-m", "quatrig", "play", str(FIXTURE), "--window-size", "320x240", "--color", RED,
           "--quit-after", "20"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=_env(xvfb), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    try:
        deadline = time.time() + 15
        shots: list[Path] = []
        while time.time() < deadline and not shots:
            subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", "key", "s"], env=_env(xvfb),
                           capture_output=True, timeout=10)  # fmt: skip
            time.sleep(0.5)
            shots = sorted(tmp_path.glob("quatrig-*.png"))
        assert shots, "pressing S did not save a screenshot"
        time.sleep(0.3)
        assert _red_pixels(shots[0]) > 100
        subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", "key", "Escape"], env=_env(xvfb),
                       capture_output=True, timeout=10)  # fmt: skip
        proc.wait(15)  # Esc closes the window well before --quit-after
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_no_display_says_so_and_offers_out(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["play", str(FIXTURE)]) == 1
    err = capsys.readouterr().err.strip()
    assert "no display" in err and "--out" in err and len(err.splitlines()) == 1
    out = tmp_path / "p.gif"
    try:
        from quatrig.render.context import create_offscreen_context

        create_offscreen_context().release()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"no OpenGL context: {exc}")
    assert main(["play", str(FIXTURE), "--out", str(out), "--size", "160x120", "-q"]) == 0
    assert iio.imread(out, index=None).shape[0] == 12
