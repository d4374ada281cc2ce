"""The 26 third-party BVH files: all read; world positions of some match an independent scipy FK."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quatrig.io import bvh
from support import corpus_files

FILES = corpus_files("bvh")
needs_corpus = pytest.mark.skipif(not FILES, reason="third-party corpus absent")


def independent_fk(path) -> tuple[list[str], np.ndarray]:
    """World positions (F, J, 3) by a separate line-based parser and scipy rotations.

    Joint order with End Sites as in the file; per joint, scipy ``from_euler``
    with the file's rotation channel order (intrinsic, degrees); position
    channels replace the OFFSET, missing components 0.
    """
    text = path.read_text()
    lines = text.splitlines()
    motion = next(i for i, ln in enumerate(lines) if ln.strip() == "MOTION")
    names, parents, offsets, chans = [], [], [], []
    stack: list[int] = []
    last = -1
    for ln in lines[:motion]:
        w = ln.split()
        if not w:
            continue
        if w[0] in ("ROOT", "JOINT") or w[0] == "End":
            names.append(" ".join(w[1:]))
            parents.append(stack[-1] if stack else -1)
            offsets.append(np.zeros(3))
            chans.append([])
            last = len(names) - 1
        elif w[0] == "{":
            stack.append(last)
        elif w[0] == "}":
            stack.pop()
        elif w[0] == "OFFSET":
            offsets[stack[-1]] = np.array([float(x) for x in w[1:4]])
        elif w[0] == "CHANNELS":
            chans[stack[-1]] = w[2:]
    frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
    vals = np.array(" ".join(lines[motion + 3 :]).split(), dtype=float).reshape(frames, -1)
    nj = len(names)
    world_r: list[Rotation] = [None] * nj  # type: ignore[list-item]
    world_p = np.zeros((frames, nj, 3))
    col = 0
    for j in range(nj):
        rot_axes = "".join(c[0] for c in chans[j] if c.lower().endswith("rotation"))
        rot_cols = [col + k for k, c in enumerate(chans[j]) if c.lower().endswith("rotation")]
        pos = {c[0]: col + k for k, c in enumerate(chans[j]) if c.lower().endswith("position")}
        col += len(chans[j])
        if rot_axes:
            local = Rotation.from_euler(rot_axes, vals[:, rot_cols], degrees=True)
        else:
            local = Rotation.identity(frames)
        if pos:
            t = np.stack([vals[:, pos[a]] if a in pos else np.zeros(frames) for a in "XYZ"], axis=1)
        else:
            t = np.tile(offsets[j], (frames, 1))
        p = parents[j]
        if p < 0:
            world_r[j] = local
            world_p[:, j] = t
        else:
            world_r[j] = world_r[p] * local
            world_p[:, j] = world_p[:, p] + world_r[p].apply(t)
    return names, world_p


@needs_corpus
@pytest.mark.parametrize("path", FILES, ids=[f.name for f in FILES])
def test_corpus_file_reads(path):
    clip = bvh.read(path)
    text = path.read_text()
    frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
    assert len(clip) == frames
    n_joints = len(re.findall(r"^\s*(?:ROOT|JOINT)\s", text, re.M))
    n_ends = len(re.findall(r"^\s*End Site", text, re.M))
    assert len(clip.skeleton) == n_joints + n_ends and int(clip.skeleton.end_sites.sum()) == n_ends
    assert len(set(clip.names)) == len(clip.names)
    first_frame = text.split("Frame Time:")[1].split("\n")[1]
    assert sum(len(c) for c in clip.metadata["bvh"]["channels"]) == len(first_frame.split())
    assert np.all(np.isfinite(clip.world_positions()))


FK_FILES = [
    "bvh11_cmu_131_01.bvh",  # mixed orders ZYX / ZXY, mixed line endings
    "bandainamco_dataset-1_dash_normal_001.bvh",  # position channels on every joint, exponents
    "fairmotion_sinusoidal.bvh",  # XYZ, leaf without End Site
    "bvhtoolbox_walk01.bvh",  # 3-digit exponents
    "games105_labS_mixamo_motion.bvh",  # 65 joints, XYZ
    "bvhpython_test_mocapbank_crlf.bvh",  # CRLF, tab after 'Frames:'
]


@needs_corpus
@pytest.mark.parametrize("name", FK_FILES)
def test_corpus_world_positions_match_scipy(corpus_dir, name):
    path = corpus_dir / "bvh" / name
    clip = bvh.read(path)
    names, expected = independent_fk(path)
    assert len(names) == len(clip.names)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(clip.world_positions(), expected, rtol=0, atol=1e-9 * scale)


@needs_corpus
def test_mocapbank_whitespace_variants_identical(corpus_dir):
    names = ["bvhpython_test_mocapbank_crlf.bvh", "bvhtoolbox_test_mocapbank.bvh", "bvhanim_test_mocapbank.bvh"]
    clips = [bvh.read(corpus_dir / "bvh" / n) for n in names]
    for c in clips[1:]:
        assert c.skeleton == clips[0].skeleton
        np.testing.assert_array_equal(c.rotations, clips[0].rotations)
        np.testing.assert_array_equal(c.translations, clips[0].translations)


def motion_block(text: str, width: int) -> np.ndarray:
    """Channel values (F, C), parsed independently of the reader (split on whitespace)."""
    return np.array(text.split("Frame Time:")[1].split(None, 1)[1].split(), dtype=float).reshape(-1, width)


#: |written - original| allowed for values printed with 6 decimals: half a unit of the last digit, plus the
#: error of recomputing angles from quaternions (~1e-12 degrees).
PRINTED = 0.5e-6 + 1e-9


@needs_corpus
@pytest.mark.parametrize("path", FILES, ids=[f.name for f in FILES])
def test_corpus_rewrite_is_continuous_and_keeps_values(path):
    """Rewritten angles jump no more than the file's own; continuous or canonical joints keep the file's values."""
    clip = bvh.read(path)
    chans = clip.metadata["bvh"]["channels"]
    width = sum(len(ch) for ch in chans)
    original = motion_block(path.read_bytes().decode("latin-1"), width)
    written = motion_block(bvh.to_text(clip), width)
    assert written.shape == original.shape
    col, checked = 0, 0
    for j, ch in enumerate(chans):
        cols = np.arange(col, col + len(ch))
        col += len(ch)
        if not len(cols):
            continue
        rot = cols[[c.endswith("rotation") for c in ch]]
        pos = cols[[c.endswith("position") for c in ch]]
        np.testing.assert_allclose(written[:, pos], original[:, pos], rtol=0, atol=PRINTED)
        if len(rot) == 0 or len(original) < 2:
            np.testing.assert_allclose(written[:, rot], original[:, rot], rtol=0, atol=PRINTED)
            continue
        jump_orig = np.abs(np.diff(original[:, rot], axis=0)).max()
        jump_written = np.abs(np.diff(written[:, rot], axis=0)).max()
        assert jump_written <= jump_orig + 2 * PRINTED, (clip.names[j], jump_written, jump_orig)
        o = original[:, rot]
        in_euler_ranges = len(rot) == 3 and np.abs(o[:, [0, 2]]).max() <= 180 and np.abs(o[:, 1]).max() <= 90
        if jump_orig < 90 or in_euler_ranges:  # continuous, or in to_euler's (unique) ranges: the file's values back
            np.testing.assert_allclose(written[:, rot], o, rtol=0, atol=PRINTED, err_msg=clip.names[j])
            checked += 1
    assert checked >= 0.9 * sum(1 for ch in chans if ch) or len(original) < 2


@needs_corpus
@pytest.mark.parametrize("name", ["bvh11_cmu_131_01.bvh", "bandainamco_dataset-1_dash_normal_001.bvh",
                                  "fairmotion_sinusoidal.bvh", "dme_rest_1frame.bvh"])  # fmt: skip
def test_corpus_round_trip(corpus_dir, name):
    a = bvh.read(corpus_dir / "bvh" / name)
    b = bvh.read(bvh.to_text(a))
    assert b.skeleton == a.skeleton
    assert b.metadata["bvh"]["channels"] == a.metadata["bvh"]["channels"]
    assert b.metadata["bvh"]["frame_time_text"] == a.metadata["bvh"]["frame_time_text"]
    # values printed with 6 decimals move each angle ≤ 0.5e-6° and each position ≤ 0.5e-6: a joint at depth d
    # moves at most d · (3 angles · 0.5e-6° · 2 · reach + √3 · 0.5e-6), reach = the farthest joint from the origin
    pa, pb = a.world_positions(), b.world_positions()
    depth = int(a.skeleton.depth.max()) + 1
    reach = float(np.linalg.norm(pa, axis=-1).max())
    tol = depth * (3 * np.radians(0.5e-6) * 2 * reach + np.sqrt(3) * 0.5e-6)
    np.testing.assert_allclose(pb, pa, rtol=0, atol=tol)
