"""BVH writing: round trips keep skeleton, layout and values; any clip can be written."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig import KeyframeClip, Track
from quatrig.anim import FrameClip
from quatrig.io import bvh
from quatrig.quat import from_axis_angle, from_euler, random
from support import same_rotation


def angle_error(a, b) -> float:
    d = np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1)
    return float(np.max(2 * np.arccos(d)))


def assert_same_motion(a: FrameClip, b: FrameClip, precision: int = 6) -> None:
    """Same skeleton and the same local transforms to the printed precision (degrees / units)."""
    assert a.skeleton == b.skeleton
    assert len(a) == len(b) and a.fps == pytest.approx(b.fps, rel=1e-9)  # a computed frame time: 10 digits
    tol = 10.0**-precision
    moving = ~a.skeleton.end_sites  # an End Site has no channels: its rotation moves nothing
    err = angle_error(a.rotations[:, moving], b.rotations[:, moving])
    assert np.degrees(err) < 4 * tol  # three angles each off by ≤ tol/2
    np.testing.assert_allclose(a.translations, b.translations, rtol=0, atol=tol)


def test_round_trip_fixtures(fixtures_dir, tmp_path):
    for name in ("simple.bvh", "odd_channels.bvh", "two_roots_whitespace.bvh"):
        a = bvh.read(fixtures_dir / "bvh" / name)
        out = bvh.write(a, tmp_path / name, layout="keep")
        b = bvh.read(out)
        assert b.metadata["bvh"]["channels"] == a.metadata["bvh"]["channels"], name
        assert b.metadata["bvh"]["frame_time_text"] == a.metadata["bvh"]["frame_time_text"]
        assert_same_motion(a, b)
        # writing again gives the same text: the format is a fixed point
        assert bvh.to_text(b, layout="keep") == out.read_text()
        # the default (Blender-safe) layout: same motion, 0 or 3 rotation channels, positions only as 3 + 3
        c = bvh.read(bvh.write(a, tmp_path / f"blender_{name}"))
        assert_same_motion(a, c)
        for ch_a, ch_c in zip(a.metadata["bvh"]["channels"], c.metadata["bvh"]["channels"], strict=True):
            n_rot = sum(x.endswith("rotation") for x in ch_c)
            n_pos = len(ch_c) - n_rot
            assert n_rot in (0, 3) and n_pos in (0, 3) and (n_pos == 0 or n_rot == 3), ch_c
            assert [x for x in ch_c if x in ch_a] == list(ch_a)  # the stored channels, in order, kept
            ra = sum(x.endswith("rotation") for x in ch_a)
            safe = ra in (0, 3) and (len(ch_a) == ra or (len(ch_a) == 6 and ra == 3))
            assert (tuple(ch_c) == tuple(ch_a)) == safe, ch_a  # only what Blender cannot read is changed


def test_blender_safe_padding_keeps_file_values(fixtures_dir):
    a = bvh.read(fixtures_dir / "bvh" / "odd_channels.bvh")
    keep, safe = bvh.to_text(a, layout="keep"), bvh.to_text(a)
    ka, sa = bvh.read(keep).metadata["bvh"]["channels"], bvh.read(safe).metadata["bvh"]["channels"]
    kv, sv = motion_block(keep), motion_block(safe)
    kc = [(j, c) for j, ch in enumerate(ka) for c in ch]
    sc = [(j, c) for j, ch in enumerate(sa) for c in ch]
    for k, key in enumerate(sc):
        expected = kv[:, kc.index(key)] if key in kc else 0.0  # an added channel holds 0
        np.testing.assert_allclose(sv[:, k], expected, atol=1e-6, err_msg=str(key))
    with pytest.raises(quatrig.QuatrigError, match="layout must be"):
        bvh.to_text(a, layout="exact")


def test_save_refuses_to_overwrite(fixtures_dir, tmp_path):
    clip = bvh.read(fixtures_dir / "bvh" / "simple.bvh")
    p = quatrig.save(clip, tmp_path / "a.bvh")
    with pytest.raises(quatrig.QuatrigError, match="exists"):
        quatrig.save(clip, p)
    quatrig.save(clip, p, overwrite=True, precision=3)
    assert "0.500" not in p.read_text().split("MOTION")[0]
    assert [f.name for f in tmp_path.iterdir()] == ["a.bvh"]  # no temporary left behind


def test_rotation_order_override(fixtures_dir):
    a = bvh.read(fixtures_dir / "bvh" / "odd_channels.bvh")
    b = bvh.read(bvh.to_text(a, rotation_order="XYZ", layout="keep"))
    chans = b.metadata["bvh"]["channels"]
    for c, end in zip(chans, b.skeleton.end_sites, strict=True):
        assert [x for x in c if x.endswith("rotation")] == ([] if end else ["Xrotation", "Yrotation", "Zrotation"])
    # position channels stay as they were; rotations go where the first rotation channel was
    assert chans[0] == ("Xrotation", "Yrotation", "Zrotation", "Xposition", "Yposition", "Zposition")
    assert chans[1] == ("Yposition", "Xrotation", "Yrotation", "Zrotation")
    assert_same_motion(a, b)
    with pytest.raises(quatrig.QuatrigError, match="rotation_order"):
        bvh.to_text(a, rotation_order="zxy")


def test_precision_controls_digits(fixtures_dir):
    a = bvh.read(fixtures_dir / "bvh" / "odd_channels.bvh")
    text = bvh.to_text(a, precision=2)
    last = text.strip().splitlines()[-1].split()
    assert all(len(v.split(".")[1]) == 2 for v in last)
    assert_same_motion(a, bvh.read(text), precision=2)


def test_keyframe_clip_with_rest_rotations(rng):
    """A glTF-like clip: rest rotations, keyframes, a moving child translation."""
    sk = quatrig.Skeleton(
        ["root", "spine", "head", "tip"],
        [-1, 0, 1, 2],
        [[0, 1, 0], [0, 0.3, 0], [0, 0.25, 0.05], [0, 0.1, 0]],
        rest_rotations=random((4,), rng),
        end_sites=[False, False, False, True],
    )
    t = np.array([0.0, 0.5, 1.0])
    clip = KeyframeClip(
        sk,
        {"spine": Track(t, random((3,), rng)), "root": Track(t, random((3,), rng))},
        {"root": Track(t, rng.normal(size=(3, 3))), "head": Track(t, rng.normal(size=(3, 3)))},
    )
    back = bvh.read(bvh.to_text(clip))
    frames = clip.to_frames()
    # the End Site comes back under the name BVH readers give it
    assert back.names == sk.names[:3] + ("head_End",) and len(back) == len(frames) == 31
    chans = back.metadata["bvh"]["channels"]
    assert chans[0][:3] == ("Xposition", "Yposition", "Zposition") and len(chans[0]) == 6
    assert len(chans[2]) == 6  # the head's translation varies: position channels added
    assert len(chans[1]) == 3 and chans[3] == ()
    # same world positions (the BVH rest pose has no rest rotations, the motion carries them)
    np.testing.assert_allclose(back.world_positions(), frames.world_positions(), atol=5e-6)


def test_default_layout_for_plain_frame_clip(rng):
    sk = quatrig.figures.humanoid()
    rot = random((5, len(sk)), rng)
    clip = FrameClip(sk, rot, fps=24)
    layout = bvh.channel_layout(clip)
    assert layout[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    for j in range(1, len(sk)):
        assert layout[j] == (() if sk.end_sites[j] else ("Zrotation", "Xrotation", "Yrotation"))
    text = bvh.to_text(clip)
    assert "Frame Time: 0.04166666667\n" in text  # 10 significant digits, not 0.041666666666666664
    back = bvh.read(text)
    assert back.fps == pytest.approx(24.0, rel=1e-9)  # ≤ 5e-10 from 10 digits
    assert_same_motion(clip, back)


def test_two_channel_joint_that_no_longer_fits_gets_three(fixtures_dir):
    a = bvh.read(fixtures_dir / "bvh" / "odd_channels.bvh")
    rot = a.rotations.copy()
    rot[:, 5] = from_axis_angle([0, 0, 1], [0.1, 0.2, 0.3])  # twoaxis had Xrotation Yrotation only
    b = FrameClip(a.skeleton, rot, a.translations, a.fps, metadata=a.metadata)
    layout = bvh.channel_layout(b, layout="keep")
    assert layout[5] == ("Xrotation", "Yrotation", "Zrotation")
    assert layout[1] == ("Yposition", "Xrotation")  # unchanged where it fits
    assert_same_motion(b, bvh.read(bvh.to_text(b, layout="keep")))


def test_partial_position_channels_completed_when_needed(fixtures_dir):
    a = bvh.read(fixtures_dir / "bvh" / "odd_channels.bvh")
    trans = a.translations.copy()
    trans[:, 1, 2] = 1.5  # slider had Yposition only
    b = FrameClip(a.skeleton, a.rotations, trans, a.fps, metadata=a.metadata)
    assert bvh.channel_layout(b, layout="keep")[1] == ("Yposition", "Xrotation", "Xposition", "Zposition")
    assert_same_motion(b, bvh.read(bvh.to_text(b, layout="keep")))


def motion_block(text: str) -> np.ndarray:
    """Channel values (F, C) of BVH text, parsed independently of the reader."""
    lines = text.split("Frame Time:")[1].splitlines()[1:]
    return np.array([line.split() for line in lines if line.strip()], dtype=float)


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "YZX", "ZYX"])
def test_angles_continuous_through_gimbal_lock(order):
    # all three angles sweep; the middle one crosses +90 and -90 (where to_euler's canonical branch flips)
    t = np.linspace(0, 2 * np.pi, 400)
    truth = np.stack([170 * np.sin(t) + 30 * t, 130 * np.sin(2 * t + 0.3), 250 * np.cos(t) - 240], axis=1)
    assert np.abs(np.diff(truth, axis=0)).max() < 20 and truth[:, 1].max() > 120 and truth[:, 1].min() < -120
    sk = quatrig.Skeleton(["r"], [-1], [[0, 0, 0]])
    clip = FrameClip(sk, from_euler(truth[:, None], order, degrees=True), fps=10)
    text = bvh.to_text(clip, rotation_order=order)
    written = motion_block(text)[:, 3:]
    # the first frame is canonical, so the filter gives back exactly the angles the motion was made of
    np.testing.assert_allclose(written, truth, rtol=0, atol=0.5e-6 + 1e-9)
    assert same_rotation(bvh.read(text).rotations, clip.rotations, atol=1e-8)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"])
def test_euler_alternate_is_the_same_rotation(order, rng):
    from scipy.spatial.transform import Rotation

    from quatrig.io.bvh._channels import euler_alternate, euler_filter

    e = rng.uniform(-180, 180, (100, 3))
    alt = euler_alternate(e, order)
    assert not np.allclose(alt, e)
    a, b = Rotation.from_euler(order, e, degrees=True), Rotation.from_euler(order, alt, degrees=True)
    assert np.allclose((a.inv() * b).magnitude(), 0, atol=1e-12)
    # the filter keeps the rotations whatever it picks
    f = euler_filter(np.where(rng.random((100, 1)) < 0.5, e, alt), order)
    assert np.allclose((a.inv() * Rotation.from_euler(order, f, degrees=True)).magnitude(), 0, atol=1e-9)


def test_angles_unwrapped_over_time():
    sk = quatrig.Skeleton(["r"], [-1], [[0, 0, 0]])
    ang = np.zeros((50, 1, 3))
    ang[:, 0, 0] = np.linspace(0, 720, 50)
    ang[:, 0, 1] = np.linspace(0, 150, 50)  # through gimbal lock at 90
    ang[:, 0, 2] = np.linspace(0, -500, 50)
    clip = FrameClip(sk, from_euler(ang, "ZXY", degrees=True), fps=10)
    back = bvh.read(bvh.to_text(clip))
    written = motion_block(bvh.to_text(clip))[:, 3:]
    assert np.all(np.abs(np.diff(written, axis=0)) < 20)
    np.testing.assert_allclose(written, ang[:, 0], atol=1e-6)
    assert same_rotation(back.rotations, clip.rotations, atol=1e-10)


def test_dfs_order_for_bfs_skeletons():
    # parents-first but breadth-first: BVH needs depth-first
    sk = quatrig.Skeleton(["r", "a", "b", "a1", "b1"], [-1, 0, 0, 1, 2], np.eye(5, 3))
    clip = FrameClip(sk, np.tile([1.0, 0, 0, 0], (2, 5, 1)))
    back = bvh.read(bvh.to_text(clip))
    assert back.names == ("r", "a", "a1", "b", "b1")
    np.testing.assert_allclose(back.world_positions()[:, [0, 1, 3, 2, 4]], clip.world_positions(), atol=1e-12)


def test_names_are_sanitized():
    sk = quatrig.Skeleton(["my\tjoint", "", "x"], [-1, 0, 1], np.ones((3, 3)))
    back = bvh.read(bvh.to_text(FrameClip(sk, np.tile([1.0, 0, 0, 0], (1, 3, 1)))))
    assert back.names == ("my joint", "joint1", "x")


def test_write_rejects_non_clip(tmp_path):
    with pytest.raises(quatrig.QuatrigError, match="expected a clip"):
        bvh.write("nope", tmp_path / "x.bvh")


@pytest.mark.parametrize("name", ["Fox.glb", "CesiumMan.glb"])
def test_gltf_clip_to_bvh_keeps_world_positions(corpus_dir, name):
    """A real glTF clip (rest rotations, keyframes) written as BVH: same world positions at every frame."""
    path = corpus_dir / "gltf" / name
    if not path.exists():
        pytest.skip(f"{name} not in the corpus")
    clip = quatrig.load(path)
    frames = clip.to_frames()
    back = bvh.read(bvh.to_text(clip, precision=8))
    assert len(back) == len(frames)
    keep = [back.names.index(n) for n in frames.names if n in back.names]
    ours = [j for j, n in enumerate(frames.names) if n in back.names]
    assert len(keep) >= len(frames.names) - int(frames.skeleton.end_sites.sum())
    size = max(1.0, float(np.abs(frames.world_positions()).max()))
    np.testing.assert_allclose(back.world_positions()[:, keep], frames.world_positions()[:, ours], atol=1e-6 * size)


def test_write_into_missing_folder_names_the_target(tmp_path, fixtures_dir):
    clip = bvh.read(fixtures_dir / "bvh" / "simple.bvh")
    target = tmp_path / "no" / "such" / "walk.bvh"
    with pytest.raises(quatrig.QuatrigError, match=r"walk\.bvh: cannot write .*folder .*such does not exist") as info:
        bvh.write(clip, target)
    assert ".tmp" not in str(info.value) and not isinstance(info.value, FileNotFoundError)
    (tmp_path / "file").write_text("x")
    with pytest.raises(quatrig.QuatrigError, match="is not a folder"):
        bvh.write(clip, tmp_path / "file" / "walk.bvh")


def chain(n: int) -> FrameClip:
    sk = quatrig.Skeleton([f"j{k}" for k in range(n)], list(range(-1, n - 1)), np.tile([0.0, 1.0, 0.0], (n, 1)))
    return FrameClip(sk, from_euler(np.full((1, n, 3), 1.0), "ZXY", degrees=True))


def test_deep_chain_text_is_linear_in_joints():
    small, deep = bvh.to_text(chain(1000)), bvh.to_text(chain(10_000))
    head = deep[: deep.index("MOTION")]
    assert len(head) < 10_000 * 300  # 5 lines of at most MAX_INDENT + 1 tabs and a few words per joint
    assert len(deep) < 10.5 * len(small)
    assert max(len(line) - len(line.lstrip("\t")) for line in head.splitlines()) <= bvh._write.MAX_INDENT + 1
    back = bvh.read(deep)
    assert back.skeleton.parents.tolist() == list(range(-1, 9_999))


def _offset_lines(text: str) -> list[str]:
    return [line.split("OFFSET")[1].strip() for line in text.splitlines() if "OFFSET" in line]


def test_scaled_offsets_and_frame_time_have_no_float_noise():
    """cm → m × 0.01 makes 0.9148950000000001 and -1.0808400000000001e-06: written as 0.914895 and -0.00000108084."""
    sk = quatrig.Skeleton(["root", "hips", "foot"], [-1, 0, 1],
                          [[0, 0, 0], [4.5925, 91.4895, -427.239], [-22.2915, -0.000108084, 0]])  # fmt: skip
    clip = FrameClip(sk, np.tile(sk.rest_rotations, (2, 1, 1)), fps=30)
    text = bvh.to_text(clip, scale=0.01)
    assert _offset_lines(text) == ["0.0 0.0 0.0", "0.045925 0.914895 -4.27239", "-0.222915 -0.00000108084 0.0"]
    frame_time = text.split("Frame Time:")[1].split()[0]
    assert frame_time == "0.03333333333"  # ≤ 10 significant digits
    back = bvh.read(text)
    np.testing.assert_allclose(back.skeleton.offsets, sk.offsets * 0.01, rtol=1e-12, atol=0)
    assert back.fps == pytest.approx(30, rel=1e-9)
    # back to cm: the original decimals, not 91.48950000000001
    assert _offset_lines(bvh.to_text(back, scale=100))[1:] == ["4.5925 91.4895 -427.239", "-22.2915 -0.000108084 0.0"]


def test_offsets_read_from_text_stay_exact():
    """A file's own offsets (up to 15 significant digits) are written back digit for digit."""
    text = ("HIERARCHY\nROOT a\n{\n\tOFFSET 0.123456789012345 -1234.56789012 0.000001\n\tCHANNELS 3 Zrotation "
            "Xrotation Yrotation\n\tEnd Site\n\t{\n\t\tOFFSET 1e-7 33.3333333333333 -0.1\n\t}\n}\n"
            "MOTION\nFrames: 1\nFrame Time: 0.0333333\n0 0 0\n")  # fmt: skip
    clip = bvh.read(text)
    out = bvh.to_text(clip)
    assert _offset_lines(out) == ["0.123456789012345 -1234.56789012 0.000001", "0.0000001 33.3333333333333 -0.1"]
    assert "Frame Time: 0.0333333\n" in out
    assert bvh.read(out).skeleton == clip.skeleton
