"""The window's I key: IK targets appear, dragging a hand's target with the mouse moves the arm (Xvfb)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time

import imageio.v3 as iio
import numpy as np
import pytest

from quatrig.figures import humanoid
from support import display_env, red_mask, wait_for_window

STILL = """fps = 30
duration = 60
[skeleton]
figure = "humanoid"
"""
RED = "#ff1010"
W, H = 400, 300


def test_target_drag_logic_without_a_window():
    from quatrig.anim import FrameClip
    from quatrig.render.ik_targets import TargetDrag, effectors
    from quatrig.render.scene import Scene

    sk = humanoid()
    clip = FrameClip(sk, sk.rest_pose((10,)).rotations, fps=10)
    scene = Scene([clip])
    names = [sk.names[j] for j in effectors(sk)]
    assert names == ["LeftHand", "RightHand", "LeftFoot", "RightFoot"]
    drag = TargetDrag(scene)
    assert drag.toggle(0.0) and len(scene.labels) == 4
    cam = scene.default_camera(W / H)
    hand = sk.world_positions()[sk.index("LeftHand")]
    x, y = cam.project(hand, W, H)
    assert drag.pick(cam, x + 3, y - 2, W, H)
    assert drag.active == (0, sk.index("LeftHand"))
    drag.drag(cam, x - 40, y - 60, W, H)
    moved = drag.targets[drag.active]
    assert np.allclose(cam.project(moved, W, H), [x - 40, y - 60], atol=1e-6)
    drag.release()
    rot, pos = scene.characters[0].raw_at([0.0])
    assert np.linalg.norm(pos[0, sk.index("LeftHand")] - moved) < 1e-6  # the arm follows, within limits
    assert sk.limits.violations(sk.inverse_fk(rot[0]).rotations).max() < 1e-7
    assert not drag.toggle(0.0) and scene.labels == []
    _, pos = scene.characters[0].raw_at([0.0])
    assert np.allclose(pos[0], sk.world_positions())  # off again: the clip's own pose


@pytest.mark.window
def test_i_key_and_mouse_drag_move_the_arm(xvfb, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool)")
    from quatrig import load
    from quatrig.render.output import as_scene

    still = tmp_path / "still.toml"
    still.write_text(STILL)
    env = display_env(xvfb)
    cmd = [sys.executable, "-m", "quatrig", "play", str(still), "--window-size", f"{W}x{H}", "--color", RED,
           "--quit-after", "120"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def xdo(*args: str) -> None:
        subprocess.run(["xdotool", "search", "--name", "quatrig", "windowfocus", *args], env=env,
                       capture_output=True, timeout=10)  # fmt: skip

    def shot() -> np.ndarray:
        before = set(tmp_path.glob("quatrig-*.png"))
        deadline = time.time() + 20
        while time.time() < deadline:
            xdo("key", "s")
            time.sleep(0.5)
            new = sorted(set(tmp_path.glob("quatrig-*.png")) - before)
            if new:
                time.sleep(0.3)
                return iio.imread(new[0])
        raise AssertionError("pressing S did not save a screenshot")

    clip = load(still)
    cam = as_scene(clip).default_camera(W / H)
    sk = clip.skeleton
    hand = cam.project(sk.world_positions()[sk.index("LeftHand")], W, H)
    goal = hand + [-35.0, -70.0]  # up and toward the body, on screen
    try:
        wait_for_window(env, proc, settle=1.0)
        wid = subprocess.run(["xdotool", "search", "--name", "quatrig"], env=env, capture_output=True,
                             text=True).stdout.split()[0]  # fmt: skip
        before = shot()
        xdo("key", "i")
        time.sleep(0.5)
        gx, gy = (int(round(v)) for v in goal)
        hx, hy = (int(round(v)) for v in hand)
        for args in (("mousemove", "--window", wid, str(hx), str(hy)), ("mousedown", "1"),
                     ("mousemove", "--window", wid, str((hx + gx) // 2), str((hy + gy) // 2)),
                     ("mousemove", "--window", wid, str(gx), str(gy)), ("mouseup", "1")):  # fmt: skip
            subprocess.run(["xdotool", *args], env=env, capture_output=True, timeout=10)
            time.sleep(0.4)
        after = shot()
        red0, red1 = red_mask(before), red_mask(after)
        near = np.zeros_like(red0)
        near[max(gy - 12, 0) : gy + 12, max(gx - 12, 0) : gx + 12] = True
        assert red1[near].sum() > red0[near].sum() + 10, "the arm did not follow the dragged target"
        xdo("key", "Escape")
        proc.wait(15)
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
