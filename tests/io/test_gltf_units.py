"""Scale inference: the unit of every corpus BVH file, from the figure's height (not a locator, not the arm span)."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig import Skeleton
from quatrig.figures import humanoid
from quatrig.io.gltf import infer_scale
from support import corpus_files

#: the unit each corpus file is written in (heights checked by hand: joints from toe to head)
EXPECTED = {
    "bandainamco_dataset-1_bow_normal_001.bvh": "cm",  # ≈ 148 cm standing (rest pose lies flat along x)
    "bandainamco_dataset-1_dance-short_normal_001.bvh": "cm",
    "bandainamco_dataset-1_dash_normal_001.bvh": "cm",
    "bandainamco_dataset-2_walk_elderly_004.bvh": "cm",  # root locator 4.3 m from the hips
    "bandainamco_dataset-2_wave-left-hand_active_011.bvh": "cm",
    "bvh11_cmu_131_01.bvh": "cmu",  # H ≈ 24 (1/0.45 inch)
    "bvh11_cmu_131_03.bvh": "cmu",
    "bvh11_cmu_scaled_131_01.bvh": "m",  # ≈ 1.37
    "bvhanim_test_mocapbank.bvh": "cm",  # ≈ 167
    "bvhpython_test_mocapbank_crlf.bvh": "cm",
    "bvhtoolbox_test_mocapbank.bvh": "cm",
    "bvhpython_test_freebvh.bvh": "cm",  # Mixamo, ≈ 178 high, 194 across the arms
    "bvhtoolbox_walk01.bvh": "cm",  # ≈ 185
    "dme_blender_rendering_example.bvh": "cmu",  # ≈ 24
    "dme_rest_1frame.bvh": "cmu",
    "dme_xia_angry_13_000.bvh": "cmu",
    "fairmotion_cmu_01_01.bvh": "cmu",  # ≈ 26
    "fairmotion_pfnn_hierarchy.bvh": "m",  # ≈ 1.35
    "games105_lab1_walk60.bvh": "m",  # ≈ 1.57
    "games105_lab2_run_forward.bvh": "m",
    "games105_lab2_walk_forward_100fps.bvh": "m",
    "games105_labS_mixamo_motion.bvh": "cm",  # ≈ 180
    "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh": "in",  # ≈ 60
}
FILES = [p for p in corpus_files("bvh", "*.bvh") if p.name in EXPECTED]


def _own_height(clip) -> float:
    """Vertical extent of the joints but a static single-child root: max(rest, median over 16 frames)."""
    sk = clip.skeleton
    skip = set()
    for r in sk.roots:
        rot = clip.rotations[:, r]
        if (len(sk.children(r)) == 1 and np.all(np.abs(np.abs(rot @ sk.rest_rotations[r]) - 1) < 1e-9)
                and np.allclose(clip.translations[:, r], sk.offsets[r])):  # fmt: skip
            skip.add(r)
    body = [j for j in range(len(sk)) if j not in skip]
    rest = np.ptp(sk.fk().positions[body, 1])
    frames = np.linspace(0, len(clip) - 1, 16).round().astype(int)
    pos = clip.fk(clip.frame_times[frames]).positions[:, body, 1]
    return max(rest, float(np.median(np.ptp(pos, axis=1))))


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_corpus_unit_and_reported_height(path):
    clip = quatrig.load(path)
    choice = infer_scale(clip)
    assert choice.unit == EXPECTED[path.name], choice.reason
    h = _own_height(clip)
    assert abs(choice.height - h) <= 0.05 * h, (choice.height, h)
    assert f"{choice.height:.4g} units high" in choice.reason
    assert 1.0 <= choice.height * choice.scale <= 2.1  # a human's height in metres


def test_corpus_table_covers_every_figure_file():
    names = {p.name for p in corpus_files("bvh", "*.bvh")}
    if not names:
        pytest.skip("corpus absent")
    toys = {"bvhanim_test_simple.bvh", "fairmotion_sinusoidal.bvh", "fairmotion_sinusoidal_2.bvh"}
    assert names - toys <= set(EXPECTED)


def test_height_is_vertical_not_the_arm_span():
    sk = humanoid()  # T-pose, metres
    wide = sk.replace(offsets=sk.offsets * [3.0, 1.0, 1.0])  # arms 3 × wider: 5 m across, still 1.71 m high
    choice = infer_scale(wide.replace(offsets=wide.offsets * 100))
    assert choice.unit == "cm" and abs(choice.height - 171) < 1, choice
    assert "171 units high" in choice.reason


def test_locator_root_far_away_is_left_out():
    sk = humanoid()
    offsets = [[0, 0, 0], sk.offsets[0] + [0, 0, -40.0], *sk.offsets[1:]]  # root 40 units from the hips
    loc = Skeleton(["root", *sk.names], [-1, *(sk.parents + 1)], offsets)
    choice = infer_scale(loc)
    assert choice.unit == "m" and abs(choice.height - 1.71) < 0.01
    assert "without the locator root root" in choice.reason


def test_lying_figure_uses_its_largest_extent():
    sk = Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 0, 90.0], [0, 0, 80.0]])
    choice = infer_scale(sk)
    assert choice.unit == "cm" and choice.height == 170.0 and "not upright" in choice.reason


def _asset_quatrig(path):
    import json

    from quatrig.io.gltf._container import unpack_glb

    return json.loads(unpack_glb(path.read_bytes(), str(path))[0])["asset"]["extras"]["quatrig"]


def _cm_bvh_clip():
    sk = humanoid()
    text = quatrig.io.bvh.to_text(quatrig.FrameClip(sk, np.tile(sk.rest_rotations, (3, 1, 1)), fps=30), scale=100)
    return quatrig.io.bvh.read(text)


def test_source_scale_is_recorded_for_bvh_clips(tmp_path):
    from quatrig.io.gltf import write

    write(_cm_bvh_clip(), tmp_path / "cm.glb", mesh=False)
    ours = _asset_quatrig(tmp_path / "cm.glb")
    assert ours["source"] == "bvh" and ours["source_scale"] == 0.01 and ours["source_unit"] == "cm"
    write(_cm_bvh_clip(), tmp_path / "given.glb", mesh=False, scale=0.0254)
    assert _asset_quatrig(tmp_path / "given.glb")["source_unit"] == "in"  # a given scale that is a known unit
    clip = quatrig.load(tmp_path / "cm.glb")
    assert clip.metadata["gltf"]["quatrig"]["source_scale"] == 0.01
    write(clip, tmp_path / "again.glb", mesh=False)  # glTF → glTF (scale 1) keeps what the source was
    assert _asset_quatrig(tmp_path / "again.glb")["source_scale"] == 0.01


def test_no_source_scale_for_clips_not_from_bvh(tmp_path):
    from quatrig.io.gltf import write

    sk = humanoid()
    write(quatrig.FrameClip(sk, np.tile(sk.rest_rotations, (3, 1, 1))), tmp_path / "m.glb", mesh=False)
    ours = _asset_quatrig(tmp_path / "m.glb")
    assert "source_scale" not in ours and "source" not in ours and ours["scale"] == 1.0
    clip = quatrig.load(tmp_path / "m.glb")
    write(clip, tmp_path / "again.glb", mesh=False, scale=2.0)  # rescaled: what the source was no longer holds
    assert "source_scale" not in _asset_quatrig(tmp_path / "again.glb")
