"""BVH → glTF → BVH keeps every joint's channels (their order and which there are): the glTF quatrig writes
from a BVH records them in ``asset.extras.quatrig.source_channels``, and the BVH writer lists them again."""

from __future__ import annotations

import json

import numpy as np
import pytest

import quatrig
from quatrig.cli.main import main
from quatrig.io import bvh
from quatrig.io.gltf import write as write_gltf

MIXED = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    JOINT Head
    {
      OFFSET 0 12 1
      CHANNELS 6 Xposition Yposition Zposition Xrotation Zrotation Yrotation
      End Site
      {
        OFFSET 0 5 0
      }
    }
  }
  JOINT Knee
  {
    OFFSET 4 -20 0
    CHANNELS 1 Xrotation
    End Site
    {
      OFFSET 0 -20 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 90 2 10 20 30 5 -40 60 0.5 12 1.2 70 -20 10 30
2 91 3 -30 60 -80 15 50 -70 0.2 12.5 1 -60 35 20 -45
3 92 2.5 170 -10 45 -120 30 100 0.1 11.8 0.8 10 80 -30 90
"""


def _quat_close(a, b, atol=1e-5):
    dot = np.abs(np.sum(a * b, axis=-1))
    np.testing.assert_allclose(dot, 1.0, atol=atol)


@pytest.fixture
def source(tmp_path):
    p = tmp_path / "mixed.bvh"
    p.write_text(MIXED)
    return p


def test_channels_come_back_after_a_glb(source, tmp_path):
    clip = quatrig.load(source)
    chans = clip.metadata["bvh"]["channels"]
    write_gltf(clip, tmp_path / "mixed.glb", mesh=False)
    from quatrig.io.gltf._container import unpack_glb

    asset = json.loads(unpack_glb((tmp_path / "mixed.glb").read_bytes(), "mixed.glb")[0])["asset"]
    recorded = asset["extras"]["quatrig"]["source_channels"]
    sk = clip.skeleton
    assert recorded == [[n, list(c)] for n, c, end in zip(sk.names, chans, sk.end_sites, strict=True) if not end]
    back = quatrig.load(tmp_path / "mixed.glb")
    text = bvh.to_text(back, layout="keep", scale=1 / back.metadata["gltf"]["quatrig"]["source_scale"])
    again = bvh.read(text)
    assert again.metadata["bvh"]["channels"] == chans  # the orders, the hinge's one channel, the positions
    _quat_close(again.rotations, clip.rotations)
    np.testing.assert_allclose(again.translations, clip.translations, atol=1e-4)


def test_convert_writes_the_source_orders_by_default(source, tmp_path):
    assert main(["convert", str(source), str(tmp_path / "m.glb")]) == 0
    assert main(["convert", str(tmp_path / "m.glb"), str(tmp_path / "m.bvh")]) == 0
    again = quatrig.load(tmp_path / "m.bvh")
    got = again.metadata["bvh"]["channels"]
    # layout 'blender' (the default) completes the hinge to 3 rotations, the source's order first
    assert [tuple(c) for c in got[:3]] == [
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
        ("Yrotation", "Xrotation", "Zrotation"),
        ("Xposition", "Yposition", "Zposition", "Xrotation", "Zrotation", "Yrotation"),
    ]
    assert got[again.skeleton.index("Knee")][0] == "Xrotation"
    _quat_close(again.rotations, quatrig.load(source).rotations)
    # a rotation order asked for still wins
    x = bvh.read(bvh.to_text(quatrig.load(tmp_path / "m.glb"), rotation_order="XYZ")).metadata["bvh"]["channels"]
    assert tuple(x[1]) == ("Xrotation", "Yrotation", "Zrotation")


def test_a_gltf_from_elsewhere_or_with_bad_channels_gets_the_default_order(source, tmp_path):
    clip = quatrig.load(source)
    write_gltf(clip, tmp_path / "m.gltf", mesh=False)
    doc = json.loads((tmp_path / "m.gltf").read_text())
    as_written = bvh.read(bvh.to_text(quatrig.load(tmp_path / "m.gltf"))).metadata["bvh"]["channels"]
    assert tuple(as_written[1]) == ("Yrotation", "Xrotation", "Zrotation")  # the source's, from the extras
    good = doc["asset"]["extras"]["quatrig"]["source_channels"]
    bads = (
        [["Hips", ["Qrotation"]]] + good[1:],  # not a channel name
        "ZXY",
        {"Hips": ["Xrotation"]},
        [["Hips", "ZXY"]] + good[1:],
        [["Spine", ["Xrotation"]]],  # the other joints missing
        good + [good[0]],  # a joint twice
        [[1, []]] + good[1:],
        [["Hips"]] + good[1:],
        [good[0]] * 100_000,  # more pairs than joints
    )
    for bad in bads:
        doc["asset"]["extras"]["quatrig"]["source_channels"] = bad
        (tmp_path / "bad.gltf").write_text(json.dumps(doc))
        back = quatrig.load(tmp_path / "bad.gltf")
        chans = bvh.read(bvh.to_text(back)).metadata["bvh"]["channels"]
        assert tuple(chans[1]) == ("Zrotation", "Xrotation", "Yrotation"), str(bad)[:80]  # ZXY, the default
    del doc["asset"]["extras"]["quatrig"]["source"]  # not from a BVH: its channels are not used
    doc["asset"]["extras"]["quatrig"]["source_channels"] = [["Hips", ["Xrotation"]]] + good[1:]
    (tmp_path / "other.gltf").write_text(json.dumps(doc))
    chans = bvh.read(bvh.to_text(quatrig.load(tmp_path / "other.gltf"))).metadata["bvh"]["channels"]
    assert tuple(chans[0][3:]) == ("Zrotation", "Xrotation", "Yrotation")


def test_clips_with_different_channels_record_none(source, tmp_path):
    a = quatrig.load(source)
    b = bvh.read(MIXED.replace("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Zrotation Xrotation Yrotation"))
    write_gltf([a, b], tmp_path / "two.glb", mesh=False)
    from quatrig.io.gltf._container import unpack_glb

    asset = json.loads(unpack_glb((tmp_path / "two.glb").read_bytes(), "two.glb")[0])["asset"]
    assert "source_channels" not in asset["extras"]["quatrig"] and asset["extras"]["quatrig"]["source"] == "bvh"


def test_a_joint_without_channels_keeps_none(tmp_path):
    """``CHANNELS 0`` on a joint (fixed, not an End Site) is listed with no channels, and comes back so."""
    text = MIXED.replace("CHANNELS 1 Xrotation", "CHANNELS 0").replace(" 10 30\n", " 10\n").replace(
        " 20 -45\n", " 20\n").replace(" -30 90\n", " -30\n")  # fmt: skip
    clip = bvh.read(text)
    knee = clip.skeleton.index("Knee")
    assert clip.metadata["bvh"]["channels"][knee] == () and not clip.skeleton.end_sites[knee]
    write_gltf(clip, tmp_path / "fixed.glb", mesh=False)
    back = quatrig.load(tmp_path / "fixed.glb")
    again = bvh.read(bvh.to_text(back, layout="keep", scale=1 / back.metadata["gltf"]["quatrig"]["source_scale"]))
    assert [tuple(c) for c in again.metadata["bvh"]["channels"]] == [tuple(c) for c in clip.metadata["bvh"]["channels"]]
