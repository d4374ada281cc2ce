"""End Sites survive BVH → glTF → BVH: marked on the nodes we write, restored on reading, named leaves guessed."""

from __future__ import annotations

import json

import numpy as np
import pytest

import quatrig
from quatrig.cli.main import main
from quatrig.io import bvh, gltf
from support import CORPUS

TWO_ARMS = """HIERARCHY
ROOT hip
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT armL
  {
    OFFSET 20 40 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 30 0 0
    }
  }
  JOINT armR
  {
    OFFSET -20 40 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET -30 0 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 90 0 0 0 0 10 0 0 -10 0 0
1 90 0 5 0 0 20 0 0 -20 0 0
2 90 0 10 0 0 30 0 0 -30 0 0
"""


def _end_site_blocks(text: str) -> int:
    return sum(1 for line in text.splitlines() if line.strip() == "End Site")


def test_written_nodes_are_marked_and_read_back_as_end_sites(tmp_path):
    src = bvh.read(TWO_ARMS)
    assert src.skeleton.end_sites.sum() == 2
    gltf.write(src, tmp_path / "a.gltf", scale=0.01)
    doc = json.loads((tmp_path / "a.gltf").read_text())
    marked = {n["name"] for n in doc["nodes"] if n.get("extras", {}).get("quatrig", {}).get("end_site") is True}
    assert marked == {"armL_End", "armR_End"}
    back = gltf.read(tmp_path / "a.gltf")
    assert back.skeleton.names == src.skeleton.names
    np.testing.assert_array_equal(back.skeleton.end_sites, src.skeleton.end_sites)


def test_bvh_to_gltf_to_bvh_writes_end_sites_back(tmp_path):
    src = bvh.read(TWO_ARMS)
    gltf.write(src, tmp_path / "a.glb", scale=0.01)
    text = bvh.to_text(quatrig.load(tmp_path / "a.glb"), scale=100)
    assert _end_site_blocks(text) == 2
    assert "armL_End" not in text  # End Site blocks carry no name; reading names them <parent>_End again
    again = bvh.read(text)
    assert again.skeleton.names == src.skeleton.names
    np.testing.assert_array_equal(again.skeleton.end_sites, src.skeleton.end_sites)
    np.testing.assert_allclose(again.skeleton.offsets, src.skeleton.offsets, rtol=0, atol=1e-9)
    t = src.frame_times
    np.testing.assert_allclose(again.world_positions(t), src.world_positions(t), rtol=0, atol=1e-4)


BANDAI = CORPUS / "bvh" / "bandainamco_dataset-2_walk_elderly_004.bvh"


@pytest.mark.skipif(not BANDAI.is_file(), reason="corpus file not present")
def test_bandai_walk_round_trip_keeps_22_joints_and_5_end_sites(tmp_path, capsys):
    src = bvh.read(BANDAI)
    assert (int((~src.skeleton.end_sites).sum()), int(src.skeleton.end_sites.sum())) == (22, 5)
    assert main(["convert", str(BANDAI), str(tmp_path / "w.glb")]) == 0
    assert main(["convert", str(tmp_path / "w.glb"), str(tmp_path / "w.bvh")]) == 0
    assert capsys.readouterr().out.count("22 joints + 5 End Sites") == 2
    text = (tmp_path / "w.bvh").read_text()
    assert _end_site_blocks(text) == 5
    assert text.count("JOINT ") + text.count("ROOT ") == 22
    back = bvh.read(text)
    assert back.skeleton.names == src.skeleton.names
    np.testing.assert_array_equal(back.skeleton.end_sites, src.skeleton.end_sites)


def _foreign(tmp_path, rename: dict[str, str], animate: str | None = None):
    """A .gltf as another tool would write it: no quatrig extras anywhere, joints renamed, one leaf animated."""
    src = bvh.read(TWO_ARMS)
    gltf.write(src, tmp_path / "f.gltf", scale=0.01, mesh=False)
    doc = json.loads((tmp_path / "f.gltf").read_text())
    doc["asset"].pop("extras")
    doc["asset"]["generator"] = "elsewhere"
    for node in doc["nodes"]:
        node.pop("extras", None)
        node["name"] = rename.get(node["name"], node["name"])
    if animate is not None:  # key the leaf's rotation with the sampler of armL's rotation
        leaf = next(k for k, n in enumerate(doc["nodes"]) if n["name"] == animate)
        anim = doc["animations"][0]
        arm = next(c for c in anim["channels"] if c["target"]["path"] == "rotation")
        anim["channels"].append({"sampler": arm["sampler"], "target": {"node": leaf, "path": "rotation"}})
    (tmp_path / "f.gltf").write_text(json.dumps(doc))
    return tmp_path / "f.gltf"


def test_foreign_named_unanimated_leaves_are_end_sites(tmp_path):
    path = _foreign(tmp_path, {"armL_End": "HandTop_end", "armR_End": "HandEnd"})
    sk = gltf.read(path).skeleton
    assert [n for n, e in zip(sk.names, sk.end_sites, strict=True) if e] == ["HandTop_end", "HandEnd"]
    assert _end_site_blocks(bvh.to_text(gltf.read(path))) == 2
    assert not gltf.read(path, end_sites="marked").skeleton.end_sites.any()
    assert not gltf.read(path, end_sites="none").skeleton.end_sites.any()


def test_foreign_leaves_that_move_or_are_named_otherwise_stay_joints(tmp_path):
    path = _foreign(tmp_path, {"armL_End": "Legend", "armR_End": "Hand_End"}, animate="Hand_End")
    clip = gltf.read(path)
    assert not clip.skeleton.end_sites.any()
    text = bvh.to_text(clip)
    assert _end_site_blocks(text) == 0 and "JOINT Hand_End" in text and "JOINT Legend" in text


def test_file_we_wrote_is_not_guessed_from_names(tmp_path):
    """Our files say which joints are End Sites: an unmarked leaf named *_End stays a joint."""
    src = bvh.read(TWO_ARMS)
    sk = src.skeleton.replace(end_sites=np.zeros(len(src.skeleton), dtype=bool))
    clip = quatrig.FrameClip(sk, src.rotations, src.translations, fps=src.fps)
    gltf.write(clip, tmp_path / "a.glb")
    assert not gltf.read(tmp_path / "a.glb").skeleton.end_sites.any()


def test_end_sites_option_is_checked(tmp_path):
    gltf.write(bvh.read(TWO_ARMS), tmp_path / "a.glb")
    with pytest.raises(quatrig.QuatrigError, match="end_sites must be one of"):
        gltf.read(tmp_path / "a.glb", end_sites="yes")


def _channels_by_joint(text: str) -> dict[str, list[str]]:
    out, name = {}, None
    for line in text.splitlines():
        words = line.split()
        if words and words[0] in ("ROOT", "JOINT"):
            name = words[1]
        elif words and words[0] == "CHANNELS":
            out[name] = words[2:]
    return out


def test_unanimated_joints_keep_their_rotation_channels(tmp_path):
    """BVH convention (and Blender): every joint but an End Site has 3 rotation channels, moving or not."""
    src = bvh.read(TWO_ARMS)
    still = src.rotations.copy()
    still[:, src.skeleton.index("armR")] = [1, 0, 0, 0]  # armR never moves: glTF gets no channel for it
    gltf.write(quatrig.FrameClip(src.skeleton, still, src.translations, fps=10), tmp_path / "a.glb", scale=0.01)
    clip = gltf.read(tmp_path / "a.glb")
    assert "armR" not in {clip.skeleton.names[j] for j in clip.rotation_tracks}
    chans = _channels_by_joint(bvh.to_text(clip, scale=100))
    assert set(chans) == {"hip", "armL", "armR"}
    for name, ch in chans.items():
        assert sorted(c for c in ch if c.endswith("rotation")) == ["Xrotation", "Yrotation", "Zrotation"], name


@pytest.mark.skipif(not BANDAI.is_file(), reason="corpus file not present")
def test_bandai_walk_round_trip_keeps_every_rotation_channel(tmp_path, capsys):
    """The 132 channels (22 × 6) come back as they were (the glTF's source_channels). Without them, as from a
    glTF another tool wrote: 72, position channels only where positions move, 3 rotations everywhere."""
    original = _channels_by_joint(BANDAI.read_text())
    assert main(["convert", str(BANDAI), str(tmp_path / "w.glb")]) == 0
    assert main(["convert", str(tmp_path / "w.glb"), str(tmp_path / "w.bvh")]) == 0
    assert _channels_by_joint((tmp_path / "w.bvh").read_text()) == original
    assert main(["convert", str(BANDAI), str(tmp_path / "w.gltf")]) == 0
    doc = json.loads((tmp_path / "w.gltf").read_text())
    del doc["asset"]["extras"]["quatrig"]["source_channels"]
    (tmp_path / "w.gltf").write_text(json.dumps(doc))
    assert main(["convert", str(tmp_path / "w.gltf"), str(tmp_path / "w2.bvh")]) == 0
    written = _channels_by_joint((tmp_path / "w2.bvh").read_text())
    assert set(written) == set(original)
    for name, ch in original.items():
        if any(c.endswith("rotation") for c in ch):
            assert sum(c.endswith("rotation") for c in written[name]) == 3, name
    assert sum(len(ch) for ch in written.values()) == 72  # root locator and hips 6, the other 20 joints 3
