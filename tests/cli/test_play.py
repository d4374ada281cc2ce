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
from support import corpus_files, display_env, red_mask, wait_for_window

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "render" / "arms.bvh"
RED = "#ff1010"


def _bvh_file() -> Path:
    """A corpus BVH when the corpus is there (the BVH reader must read it), else our own fixture."""
    for f in corpus_files("bvh", "bvh11_cmu_131_01.bvh"):
        return f
    return FIXTURE


def _red_pixels(path: Path) -> int:
    return int(red_mask(iio.imread(path)).sum())


@pytest.mark.window
def test_window_screenshot_shows_the_figure(xvfb, tmp_path):
    shot = tmp_path / "shot.png"
    cmd = [sys.executable, "-m", "quatrig", "play", str(_bvh_file()), "--window-size", "400x300", "--color", RED,
           "--screenshot-after", "1.0", "--screenshot", str(shot), "--quit-after", "1.5"]  # fmt: skip
    res = subprocess.run(cmd, env=display_env(xvfb), cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert iio.imread(shot).shape[:2] == (300, 400)
    assert _red_pixels(shot) > 300  # the figure is in the window, drawn in its colour


@pytest.mark.window
def test_s_key_through_xdotool_saves_a_screenshot(xvfb, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    cmd = [sys.executable, "-m", "quatrig", "play", str(FIXTURE), "--window-size", "320x240", "--color", RED,
           "--quit-after", "90"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=display_env(xvfb), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    try:
        wait_for_window(display_env(xvfb), proc)
        deadline = time.time() + 15
        shots: list[Path] = []
        while time.time() < deadline and not shots:
            subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", "key", "s"], env=display_env(xvfb),
                           capture_output=True, timeout=10)  # fmt: skip
            time.sleep(0.5)
            shots = sorted(tmp_path.glob("quatrig-*.png"))
        assert shots, "pressing S did not save a screenshot"
        time.sleep(0.3)
        assert _red_pixels(shots[0]) > 100
        esc = ["xdotool", "search", "--name", "quatrig", "windowfocus", "key", "Escape"]
        subprocess.run(esc, env=display_env(xvfb), capture_output=True, timeout=10)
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


def test_missing_file_is_reported_before_the_missing_display(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    missing = tmp_path / "nothere.bvh"
    assert main(["play", str(missing)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"quatrig play: error: {missing}: no such file"
    assert main(["play", str(tmp_path)]) == 1
    assert capsys.readouterr().err.strip().endswith(f"{tmp_path} is a folder, not a file")


def test_play_bad_values_are_usage_errors(capsys):
    for argv in (["--window-size", "big"], ["--quit-after", "-1"], ["--camera", "up"], ["--fps", "0"]):
        with pytest.raises(SystemExit) as e:
            main(["play", str(FIXTURE), *argv])
        assert e.value.code == 2
        assert "usage: quatrig play" in capsys.readouterr().err


def _scene_part(path: Path) -> np.ndarray:
    """The picture without the HUD (its fps counter changes) and the timeline bar."""
    img = iio.imread(path)[..., :3].astype(int)
    return img[70:-40]


@pytest.mark.window
def test_space_pauses_and_right_arrow_steps(xvfb, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    env = display_env(xvfb)
    cmd = [sys.executable, "-m", "quatrig", "play", str(FIXTURE), "--window-size", "320x240", "--color", RED,
           "--quit-after", "90"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def key(name: str) -> None:
        subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", "key", name], env=env,
                       capture_output=True, timeout=10)  # fmt: skip

    def shot() -> Path:
        before = set(tmp_path.glob("quatrig-*.png"))
        deadline = time.time() + 20
        while time.time() < deadline:
            key("s")
            time.sleep(0.4)
            new = sorted(set(tmp_path.glob("quatrig-*.png")) - before)
            if new:
                time.sleep(0.2)  # let the PNG be written completely
                return new[0]
        raise AssertionError("pressing S did not save a screenshot")

    try:
        wait_for_window(env, proc)
        playing_a = shot()
        time.sleep(0.3)
        playing_b = shot()
        assert not np.array_equal(_scene_part(playing_a), _scene_part(playing_b))  # it plays
        key("space")
        time.sleep(0.3)
        paused_a = shot()
        time.sleep(0.6)
        paused_b = shot()
        assert np.array_equal(_scene_part(paused_a), _scene_part(paused_b))  # space paused it
        key("Right")
        time.sleep(0.3)
        stepped = shot()
        assert not np.array_equal(_scene_part(paused_b), _scene_part(stepped))  # -> moved one frame on
        time.sleep(0.5)
        assert np.array_equal(_scene_part(stepped), _scene_part(shot()))  # and stays paused there
        key("Escape")
        proc.wait(15)
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_unreachable_display_is_one_line_offering_out(tmp_path):
    env = dict(os.environ, DISPLAY=":987")
    env.pop("WAYLAND_DISPLAY", None)
    res = subprocess.run([sys.executable, "-m", "quatrig", "play", str(FIXTURE)], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    err = res.stderr.strip()
    assert res.returncode == 1
    assert len(err.splitlines()) == 1 and "--out" in err and "GLFWError" not in err and "Traceback" not in err


def test_no_gl_context_is_one_clear_line(tmp_path):
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json")  # EGL finds no driver
    env.pop("WAYLAND_DISPLAY", None)
    env.pop("DISPLAY", None)  # and GLX no X server (an empty DISPLAY may still reach one on :0)
    res = subprocess.run([sys.executable, "-m", "quatrig", "render", str(FIXTURE), "-o", str(tmp_path / "x.png")],
                         env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)  # fmt: skip
    err = res.stderr.strip()
    assert res.returncode == 1 and not (tmp_path / "x.png").exists()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "no OpenGL 3.3 context" in err and "apt-get install" in err and "libegl1" in err


@pytest.mark.window
def test_f_frames_the_pose_after_zooming_out(xvfb, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    env = display_env(xvfb)
    cmd = [sys.executable, "-m", "quatrig", "play", str(FIXTURE), "--window-size", "320x240", "--color", RED,
           "--quit-after", "90", "--paused"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def xdo(*args: str) -> None:
        subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", *args], env=env,
                       capture_output=True, timeout=10)  # fmt: skip

    def shot() -> Path:
        before = set(tmp_path.glob("quatrig-*.png"))
        deadline = time.time() + 20
        while time.time() < deadline:
            xdo("key", "s")
            time.sleep(0.4)
            new = sorted(set(tmp_path.glob("quatrig-*.png")) - before)
            if new:
                time.sleep(0.2)
                return new[0]
        raise AssertionError("pressing S did not save a screenshot")

    try:
        wait_for_window(env, proc)
        framed = _red_pixels(shot())
        xdo("mousemove", "--window", "%1", "160", "110", "click", "--repeat", "8", "--delay", "30", "5")  # wheel
        time.sleep(0.5)
        zoomed_out = _red_pixels(shot())
        assert zoomed_out < 0.7 * framed  # the wheel moved the camera away
        xdo("key", "f")
        time.sleep(0.4)
        refit = _red_pixels(shot())
        assert refit > 1.3 * zoomed_out  # F framed the pose again
        xdo("key", "Escape")
        proc.wait(15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.window
def test_k_and_b_keys_switch_skinning_and_bones(xvfb, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    env = display_env(xvfb)
    cmd = [sys.executable, "-m", "quatrig", "play", str(FIXTURE), "--body", "--window-size", "320x240", "--paused",
           "--quit-after", "90"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def key(name: str) -> None:
        subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", "key", name], env=env,
                       capture_output=True, timeout=10)  # fmt: skip

    def shot() -> np.ndarray:
        before = set(tmp_path.glob("quatrig-*.png"))
        deadline = time.time() + 20
        while time.time() < deadline:
            key("s")
            time.sleep(0.4)
            new = sorted(set(tmp_path.glob("quatrig-*.png")) - before)
            if new:
                time.sleep(0.2)
                return _scene_part(new[0])
        raise AssertionError("pressing S did not save a screenshot")

    try:
        wait_for_window(env, proc)
        for _ in range(8):  # to a pose with bent arms
            key("Right")
        time.sleep(0.3)
        dqs = shot()
        key("k")
        time.sleep(0.3)
        lbs = shot()
        assert not np.array_equal(dqs, lbs)  # K: DQS -> LBS
        key("k")
        time.sleep(0.3)
        assert np.array_equal(shot(), dqs)  # and back
        key("b")
        time.sleep(0.3)
        assert np.mean(np.any(shot() != dqs, -1)) > 0.002  # B: the bones over the body
        key("Escape")
        proc.wait(15)
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
