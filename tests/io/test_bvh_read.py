"""BVH reading: Blender's semantics, checked by hand and against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quatrig
from quatrig.io import bvh
from support import same_rotation


def scipy_local(values_deg, axes: str) -> np.ndarray:
    """(F, 4) wxyz of the product of rotations about ``axes`` (listed order), via scipy."""
    if not axes:
        return np.tile([1.0, 0, 0, 0], (len(values_deg), 1))
    r = Rotation.from_euler(axes.upper(), values_deg, degrees=True)
    xyzw = r.as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)


def test_simple_by_hand(fixtures_dir):
    clip = bvh.read(fixtures_dir / "bvh" / "simple.bvh")
    assert clip.names == ("hip", "knee", "knee_End")
    assert clip.skeleton.end_sites.tolist() == [False, False, True]
    assert clip.fps == 2.0 and len(clip) == 2
    pos = clip.world_positions()
    np.testing.assert_allclose(pos[0], [[0, 100, 0], [0, 90, 0], [0, 82, 0]], atol=1e-12)
    # hip Rz(90) turns the knee offset (0,-10,0) into (10,0,0); knee Rx(90) turns (0,-8,0) into (0,0,-8)
    np.testing.assert_allclose(pos[1], [[10, 100, 0], [20, 100, 0], [20, 100, -8]], atol=1e-12)


def test_text_and_bytes_input(fixtures_dir):
    path = fixtures_dir / "bvh" / "simple.bvh"
    a = bvh.read(path)
    b = bvh.read(path.read_text())
    c = bvh.read(path.read_bytes())
    d = quatrig.load(path)
    for other in (b, c, d):
        assert other.skeleton == a.skeleton
        np.testing.assert_array_equal(other.rotations, a.rotations)
    assert a.name == "simple" and b.name == ""


def test_str_path_starting_with_hierarchy_is_a_path(fixtures_dir, tmp_path, monkeypatch):
    src = fixtures_dir / "bvh" / "simple.bvh"
    (tmp_path / "HIERARCHY_walk.bvh").write_bytes(src.read_bytes())
    monkeypatch.chdir(tmp_path)
    clip = bvh.read("HIERARCHY_walk.bvh")
    assert clip.name == "HIERARCHY_walk" and clip.metadata["bvh"]["path"] == "HIERARCHY_walk.bvh"
    assert bvh.read_header("HIERARCHY_walk.bvh").names[:2] == ["hip", "knee"]
    # one-line text is still text; a missing file that does not look like BVH is "no such file"
    one_line = " ".join(src.read_text().split())
    assert bvh.read(one_line).skeleton == clip.skeleton
    with pytest.raises(quatrig.QuatrigError, match="HIERARCHY_run.bvh: no such file"):
        bvh.read("HIERARCHY_run.bvh")


def test_odd_channels_against_scipy(fixtures_dir):
    """Any channel order, 0/1/2 rotation channels, position channels on a child, missing components = 0."""
    path = fixtures_dir / "bvh" / "odd_channels.bvh"
    clip = bvh.read(path)
    meta = clip.metadata["bvh"]
    assert sk_names(clip) == ("pelvis", "slider", "hinge", "hinge_End", "fixed", "twoaxis", "twoaxis_End")
    assert clip.skeleton.parents.tolist() == [-1, 0, 1, 2, 0, 4, 5]
    assert meta["rotation_orders"] == ["ZYX", "X", "Z", "", "", "XY", ""]
    rows = np.loadtxt(path, skiprows=path.read_text().splitlines().index("MOTION") + 3, ndmin=2)
    # pelvis: Zrot Xpos Yrot Ypos Xrot Zpos → R = Rz Ry Rx, t = (c1, c3, c5) replacing OFFSET (1, 2, 3)
    assert same_rotation(clip.rotations[:, 0], scipy_local(rows[:, [0, 2, 4]], "ZYX"))
    np.testing.assert_array_equal(clip.translations[:, 0], rows[:, [1, 3, 5]])
    # slider: Yposition only → translation (0, y, 0), the OFFSET (0, 10, 0) is replaced; Xrotation alone
    np.testing.assert_array_equal(clip.translations[:, 1], np.stack([0 * rows[:, 6], rows[:, 6], 0 * rows[:, 6]], 1))
    assert same_rotation(clip.rotations[:, 1], scipy_local(rows[:, [7]], "X"))
    assert same_rotation(clip.rotations[:, 2], scipy_local(rows[:, [8]], "Z"))
    # fixed: no channels → identity, OFFSET kept
    assert same_rotation(clip.rotations[:, 4], scipy_local(rows[:, :0], ""))
    np.testing.assert_array_equal(clip.translations[:, 4], np.tile([4.0, 0, 0], (3, 1)))
    assert same_rotation(clip.rotations[:, 5], scipy_local(rows[:, [9, 10]], "XY"))
    # world position of the hinge's End Site by hand-chained scipy rotations
    r0 = Rotation.from_euler("ZYX", rows[:, [0, 2, 4]], degrees=True)
    r1 = r0 * Rotation.from_euler("X", rows[:, [7]], degrees=True)
    r2 = r1 * Rotation.from_euler("Z", rows[:, [8]], degrees=True)
    p1 = rows[:, [1, 3, 5]] + r0.apply(np.stack([0 * rows[:, 6], rows[:, 6], 0 * rows[:, 6]], 1))
    p3 = p1 + r1.apply([0, 5, 0]) + r2.apply([0, 3, 0])
    np.testing.assert_allclose(clip.world_positions()[:, 3], p3, atol=1e-12)


def sk_names(clip):
    return clip.skeleton.names


def test_two_roots_whitespace_and_end_site_names(fixtures_dir):
    clip = bvh.read(fixtures_dir / "bvh" / "two_roots_whitespace.bvh")
    sk = clip.skeleton
    # the End Site of A would be "A_End", but a real joint has that name
    assert sk.names == ("A", "A_End2", "B", "A_End", "A_End_End")
    assert sk.roots == [0, 2]
    assert sk.end_sites.tolist() == [False, True, False, False, True]
    assert abs(clip.fps - 1 / 0.0083333) < 1e-9
    assert clip.metadata["bvh"]["frame_time_text"] == ".0083333"
    t = clip.translations
    assert t[1, 0, 0] == 15.0 and t[1, 0, 1] == float("-9.23872e-007") and t[1, 0, 2] == float("5.1072e-06")
    assert np.signbit(clip.metadata["bvh"]["frame_time"]) == 0
    np.testing.assert_array_equal(t[2, 0], [-10.0, 0.25, 3.0])
    # B: Xrot Zrot Yrot = 40 50 60 in frame 3
    assert same_rotation(clip.rotations[2, 2], scipy_local([[40, 50, 60]], "XZY")[0])
    assert same_rotation(clip.rotations[2, 3], scipy_local([[70, 80, 90]], "ZYX")[0])
    np.testing.assert_array_equal(t[:, 2], np.tile([5.0, 0, 0], (3, 1)))  # B has no position channels


def test_negative_zero_and_exponents_exact():
    text = (
        "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\nMOTION\nFrames: 2\n"
        "Frame Time: 1\n-0 .0083333 5.1072e-06\n-9.23872e-007 0.016666666666666666 1e22\n"
    )
    t = bvh.read(text).translations[:, 0]
    assert np.signbit(t[0, 0]) and t[0, 0] == 0
    tokens = "-0 .0083333 5.1072e-06 -9.23872e-007 0.016666666666666666 1e22".split()
    assert t.ravel().tolist() == [float(s) for s in tokens]


def test_every_order_matches_scipy(rng):
    orders = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
    body = []
    for k, o in enumerate(orders):
        body.append(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 3 " + " ".join(a + "rotation" for a in o) + "\n")
    text = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\n" + "".join(body) + "}\n" * (len(orders) + 1)
    angles = rng.uniform(-180, 180, (7, 3 * len(orders)))
    text += "MOTION\nFrames: 7\nFrame Time: 0.1\n" + "\n".join(" ".join(repr(float(v)) for v in row) for row in angles)
    clip = bvh.read(text)
    for k, o in enumerate(orders):
        assert same_rotation(clip.rotations[:, k + 1], scipy_local(angles[:, 3 * k : 3 * k + 3], o), atol=1e-12)
        assert same_rotation(clip.rotations[:, k + 1], quatrig.quat.from_euler(angles[:, 3 * k : 3 * k + 3], o, True))


def test_deep_hierarchy_without_recursion():
    n = 5000
    text = "HIERARCHY\n" + "".join(
        f"{'ROOT' if k == 0 else 'JOINT'} j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n" for k in range(n)
    )
    text += "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * n + "MOTION\nFrames: 1\nFrame Time: 0.1\n" + "0 " * n
    clip = bvh.read(text)
    assert len(clip.skeleton) == n + 1
    assert clip.world_positions()[0, -1, 1] == pytest.approx(n + 1)


def test_joint_names_with_colon_and_spaces():
    text = (
        "HIERARCHY\nROOT mixamorig:Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        "JOINT Left Up Leg {\nOFFSET 1 0 0\nCHANNELS 3 zrotation XROTATION Yrotation\n}\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0\n"
    )
    clip = bvh.read(text)
    assert clip.names == ("mixamorig:Hips", "Left Up Leg")
    assert clip.metadata["bvh"]["channels"][1] == ("Zrotation", "Xrotation", "Yrotation")


def test_frames_zero_gives_rest_pose():
    text = "HIERARCHY\nROOT r\n{\nOFFSET 1 2 3\n"
    text += "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    text += "}\n"
    clip = bvh.read(text + "MOTION\nFrames: 0\nFrame Time: 0\n")
    assert len(clip) == 1
    np.testing.assert_array_equal(clip.translations[0, 0], [1, 2, 3])
    assert clip.metadata["bvh"]["frames_declared"] == 0


def test_scale_option(fixtures_dir):
    a = bvh.read(fixtures_dir / "bvh" / "simple.bvh")
    b = bvh.read(fixtures_dir / "bvh" / "simple.bvh", scale=0.01)
    np.testing.assert_allclose(b.world_positions(), a.world_positions() * 0.01, atol=1e-12)


def test_numpy_and_numba_paths_agree(monkeypatch, fixtures_dir, corpus_dir):
    """The plain-Python scanner and numpy pose path give bit-identical clips."""
    from quatrig.io.bvh import _channels, _numbers

    path = corpus_dir / "bvh" / "bvh11_cmu_131_01.bvh"  # mixed orders and line endings
    monkeypatch.setattr(_numbers, "NUMBA_MIN_BYTES", 0)
    monkeypatch.setattr(_numbers, "PARALLEL_MIN_BYTES", 1 << 16)
    monkeypatch.setattr(_channels, "NUMBA_MIN_JOINT_FRAMES", 0)
    fast = bvh.read(path)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    slow = bvh.read(path)
    np.testing.assert_array_equal(fast.translations, slow.translations)
    np.testing.assert_allclose(fast.rotations, slow.rotations, rtol=0, atol=1e-15)


def test_pose_kernel_matches_numpy_for_any_angle(monkeypatch, rng):
    """The numba pose kernel (polynomial sin/cos, libm past 1e6°) equals the numpy path for every magnitude."""
    from quatrig.io.bvh import _channels

    mags = 10.0 ** rng.integers(-3, 10, (400, 1))
    vals = rng.uniform(-1, 1, (400, 9)) * mags
    special = [180.0, -180.0, 90.0, 270.0, 0.0, -0.0, 1e6, -1e6, 360.0 * 1e4, 45.0, 720.0, 1e300]
    vals[: len(special), 3] = special
    root = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    lay = _channels.layout_of([root, ("Yrotation", "Xrotation", "Zrotation")])
    off = np.zeros((2, 3))
    monkeypatch.setattr(_channels, "NUMBA_MIN_JOINT_FRAMES", 0)
    fast = _channels.values_to_pose(vals, lay, off)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    slow = _channels.values_to_pose(vals, lay, off)
    np.testing.assert_allclose(fast[0], slow[0], rtol=0, atol=2e-15)
    np.testing.assert_array_equal(fast[1], slow[1])
    assert same_rotation(fast[0][:, 1], scipy_local(vals[:, 6:9], "YXZ"), atol=1e-12)


def test_format_modules_reachable_from_the_package():
    import subprocess
    import sys

    code = "import quatrig; quatrig.io.bvh.read; quatrig.io.gltf.read; quatrig.io.timeline.read"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
