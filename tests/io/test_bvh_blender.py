"""What we write, Blender's own BVH importer reads back to the same joint positions.

Needs the ``blender`` command (Debian: ``apt-get install --no-install-recommends blender``);
skipped without it.  Blender imports each file in background mode with no axis conversion and
dumps the world positions of every bone head (= joint) and tail (= End Site) at every frame.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import quatrig
from quatrig import KeyframeClip, Track
from quatrig.io import bvh
from quatrig.quat import random
from support import CORPUS

BLENDER = shutil.which("blender")
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "bvh"
pytestmark = pytest.mark.skipif(BLENDER is None, reason="blender is not installed")

DUMP = r"""
import builtins, json, sys
import bpy
import io_anim_bvh.import_bvh as _ib
# Blender 3.4's importer opens files with mode 'rU', which Python 3.11 refuses
_ib.open = lambda f, mode="r", *a, **k: builtins.open(f, mode.replace("U", ""), *a, **k)
argv = sys.argv[sys.argv.index("--") + 1 :]
for src, dst in zip(argv[::2], argv[1::2]):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=src, axis_forward="Y", axis_up="Z", global_scale=1.0, frame_start=1,
                            use_fps_scale=False, update_scene_fps=False, update_scene_duration=True,
                            rotate_mode="NATIVE")
    obj = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
    f0, f1 = [int(round(x)) for x in obj.animation_data.action.frame_range]
    out = {"names": [b.name for b in obj.pose.bones], "heads": [], "tails": []}
    for f in range(f0, f1 + 1):
        bpy.context.scene.frame_set(f)
        out["heads"].append([list(obj.matrix_world @ b.head) for b in obj.pose.bones])
        out["tails"].append([list(obj.matrix_world @ b.tail) for b in obj.pose.bones])
    json.dump(out, open(dst, "w"))
"""


def blender_positions(tmp_path, files):
    script = tmp_path / "dump.py"
    script.write_text(DUMP)
    args = []
    for k, f in enumerate(files):
        args += [str(f), str(tmp_path / f"dump{k}.json")]
    res = subprocess.run([BLENDER, "-b", "--factory-startup", "--python", str(script), "--", *args],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return [json.loads((tmp_path / f"dump{k}.json").read_text()) for k in range(len(files))]


def clips_to_check():
    clips = {}
    for name, frames in [
        ("bvh11_cmu_131_01.bvh", slice(0, 120)),
        ("bandainamco_dataset-1_dash_normal_001.bvh", slice(0, 120)),
        ("games105_lab1_walk60.bvh", slice(0, 120)),
        ("fairmotion_cmu_01_01.bvh", slice(1980, 2060)),  # near gimbal lock: the Euler filter at work
        ("bvhtoolbox_walk01.bvh", slice(0, 60)),
    ]:
        p = CORPUS / "bvh" / name
        if p.exists():
            clips[name] = bvh.read(p).frames(frames)
    # 1- and 2-rotation-channel joints, position channels on a child: the default layout pads them for Blender
    clips["odd_channels"] = bvh.read(FIXTURES / "odd_channels.bvh")
    rng = np.random.default_rng(7)
    sk = quatrig.Skeleton(["root", "spine", "head", "tip"], [-1, 0, 1, 2],
                          [[0, 1, 0], [0, 0.3, 0], [0, 0.25, 0.05], [0, 0.1, 0]],
                          rest_rotations=random((4,), rng), end_sites=[False, False, False, True])  # fmt: skip
    t = np.array([0.0, 0.5, 1.0])
    clips["keyframes"] = KeyframeClip(
        sk,
        {"spine": Track(t, random((3,), rng)), "root": Track(t, random((3,), rng))},
        {"root": Track(t, rng.normal(size=(3, 3))), "head": Track(t, rng.normal(size=(3, 3)))},
    ).to_frames()
    return clips


def test_blender_reads_what_we_write(tmp_path):
    clips = clips_to_check()
    files = []
    for k, clip in enumerate(clips.values()):
        files.append(bvh.write(clip, tmp_path / f"c{k}.bvh"))
    dumps = blender_positions(tmp_path, files)
    for (name, clip), d in zip(clips.items(), dumps, strict=True):
        ours = clip.world_positions()
        sk = clip.skeleton
        heads, tails = np.array(d["heads"]), np.array(d["tails"])
        assert heads.shape[0] == len(clip), name
        size = max(1.0, float(np.abs(ours).max()))
        tol = 2e-6 * size + 1e-6  # Blender works in float32
        for k, bone in enumerate(d["names"]):
            j = sk.index(bone)
            np.testing.assert_allclose(heads[:, k], ours[:, j], rtol=0, atol=tol, err_msg=f"{name}: {bone}")
            ends = [c for c in sk.children(j) if sk.end_sites[c]]
            if ends:  # Blender puts the bone's tail on its End Site
                np.testing.assert_allclose(tails[:, k], ours[:, ends[0]], rtol=0, atol=tol, err_msg=name)
        assert len(d["names"]) == int((~sk.end_sites).sum())
