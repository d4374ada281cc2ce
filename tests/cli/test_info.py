"""``quatrig info``: readable summaries of BVH and other files, through main() and once as a process."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import quatrig
from quatrig.cli.main import main
from support import corpus_files


def run_info(capsys, *args) -> tuple[int, str, str]:
    code = main(["info", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_bvh_summary_and_tree(capsys, fixtures_dir):
    code, out, _ = run_info(capsys, fixtures_dir / "bvh" / "odd_channels.bvh")
    assert code == 0
    assert "joints      5 + 2 End Sites; root pelvis" in out
    assert "duration    0.0800 s (first to last of 3 frames at 25 fps)" in out
    assert out.split("extent")[1].splitlines()[0].endswith("; file units)")
    assert "channels    11 per frame" in out
    assert "frames      3" in out and "fps         25 (frame time 0.04)" in out
    assert "duration    0.0800 s" in out
    tree = out.split("joints:")[1].splitlines()
    assert tree[1].split() == ["pelvis", "rot", "Z", "pos", "X", "rot", "Y", "pos", "Y", "rot", "X", "pos", "Z",
                               "offset", "1", "2", "3"]  # fmt: skip
    assert tree[2].split()[:4] == ["├─", "slider", "pos", "Y"]
    assert tree[4].split()[:4] == ["│", "└─", "hinge_End", "End"]
    assert "no channels" in tree[5] and "rot XY" in tree[6]


def test_extent_is_the_world_bounding_box(capsys, fixtures_dir):
    path = fixtures_dir / "bvh" / "simple.bvh"
    code, out, _ = run_info(capsys, "--json", path)
    info = json.loads(out)
    pos = quatrig.load(path).world_positions().reshape(-1, 3)
    assert info["extent"]["min"] == pos.min(0).tolist() and info["extent"]["max"] == pos.max(0).tolist()
    assert info["extent"]["min"] == [0.0, 82.0, -8.0] and info["extent"]["max"] == [20.0, 100.0, 0.0]
    assert (info["frames"], info["fps"], info["duration"], info["channels"]) == (2, 2.0, 0.5, 9)
    assert info["names"] == ["hip", "knee", "knee_End"]
    code, out, _ = run_info(capsys, "--json", "--no-tree", path)
    assert "names" not in json.loads(out)


def test_no_tree(capsys, fixtures_dir):
    _, out, _ = run_info(capsys, "--no-tree", fixtures_dir / "bvh" / "simple.bvh")
    assert "joints:" not in out and "extent" in out


def test_generic_clip_without_bvh_metadata(capsys, tmp_path, rng):
    """A file written from a keyframe clip: info uses the generic attributes (and BVH extras once written)."""
    sk = quatrig.Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 0, 0]])
    clip = quatrig.KeyframeClip(sk, {"b": quatrig.Track([0, 1], quatrig.quat.random((2,), rng))})
    p = quatrig.save(clip, tmp_path / "k.bvh")
    _, out, _ = run_info(capsys, p)
    assert "frames      31" in out and "duration    1.0000 s (first to last of 31 frames at 30 fps)" in out


@pytest.mark.skipif(not corpus_files("gltf"), reason="third-party corpus absent")
def test_gltf_file(capsys, corpus_dir):
    code, out, _ = run_info(capsys, corpus_dir / "gltf" / "Fox.glb")
    assert code == 0 and "KeyframeClip" in out and "key times" in out and "_rootJoint" in out


def test_errors_are_one_line(capsys, tmp_path):
    p = tmp_path / "bad.bvh"
    p.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0 x\n}\n")
    code, out, err = run_info(capsys, p)
    assert code == 1 and out == ""
    assert err.strip().count("\n") == 0 and "bad.bvh:4:13: expected 3 numbers after OFFSET" in err
    code, _, err = run_info(capsys, tmp_path / "missing.bvh")
    assert code == 1 and "no such file" in err


def test_subprocess(fixtures_dir):
    res = subprocess.run(
        [sys.executable, "-m", "quatrig", "info", str(fixtures_dir / "bvh" / "two_roots_whitespace.bvh")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert "roots A, B" in res.stdout and "A_End2" in res.stdout
    assert np.isclose(float(res.stdout.split("fps")[1].split()[0]), 1 / 0.0083333, rtol=1e-5)


def test_singular_end_site(capsys, fixtures_dir):
    _, out, _ = run_info(capsys, "--no-tree", fixtures_dir / "bvh" / "simple.bvh")
    assert "joints      2 + 1 End Site; root hip" in out


TRUNCATED = """HIERARCHY
ROOT hip
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
}
MOTION
Frames: 4
Frame Time: 0.5
0 100 0 0 0 0 0 0 0
10 100 0 90 0 0 0 90 0
10 100 0 90
"""


def test_truncated_file_shows_header_and_lenient_loads(capsys, tmp_path):
    p = tmp_path / "cut.bvh"
    p.write_text(TRUNCATED)
    code, out, err = run_info(capsys, p)
    assert code == 1 and "truncated motion" in err and err.strip().count("\n") == 0
    assert "truncated: 2 of 4 frames complete; use --lenient" in out
    assert "frames      4 declared, 2 complete" in out and "channels    9 per frame" in out
    tree = out.split("joints:")[1].splitlines()
    assert tree[1].split()[:2] == ["hip", "pos"] and tree[2].split()[:2] == ["└─", "knee"]
    assert tree[3].split() == ["└─", "knee_End", "End", "Site"]
    assert "strict=False" not in err and "(2 complete frames; use --lenient to load them)" in err
    code, out, err = run_info(capsys, "--lenient", p)
    assert code == 0 and "frames      2 (the header says 4)" in out
    assert "warning:" in err and "2 complete frames loaded" in err


def test_truncated_file_elsewhere_points_to_lenient(capsys, tmp_path):
    p = tmp_path / "cut.bvh"
    p.write_text(TRUNCATED)
    assert main(["plot", str(p), "-o", str(tmp_path / "x.png")]) == 1
    err = capsys.readouterr().err
    assert "use --lenient to load them" in err and "strict=False" not in err
    assert main(["plot", str(p), "-o", str(tmp_path / "x.png"), "--lenient", "--kind", "pose", "--dpi", "30"]) == 0


def test_folder_is_not_a_file(capsys, tmp_path):
    code, out, err = run_info(capsys, tmp_path)
    assert code == 1 and out == "" and err.strip() == f"quatrig info: error: {tmp_path} is a folder, not a file"


def _two_animations(tmp_path):
    from quatrig.figures import humanoid

    sk = humanoid()
    rot = np.tile(sk.rest_rotations, (11, 1, 1))
    rot[:, sk.index("LeftUpperArm")] = quatrig.quat.from_axis_angle([0, 0, 1], np.linspace(0, 1.0, 11))
    clips = [quatrig.FrameClip(sk, rot, fps=10, name="Wave"), quatrig.FrameClip(sk, rot[:6], fps=10, name="Short")]
    return quatrig.save(clips, tmp_path / "two.glb")


def test_gltf_lists_every_animation(capsys, tmp_path):
    p = _two_animations(tmp_path)
    code, out, _ = run_info(capsys, "--no-tree", p)
    assert code == 0
    lines = out.splitlines()
    assert lines[1].startswith("  animations  2; described below: 'Wave'")
    assert lines[2].split()[:4] == ["0", "Wave", "1.0000", "s"] and lines[3].split()[:4] == [
        "1",
        "Short",
        "0.5000",
        "s",
    ]
    assert "clip        KeyframeClip 'Wave'" in out and "duration    1.0000 s" in out
    for sel in ("Short", "1"):
        code, out, _ = run_info(capsys, "--no-tree", "--animation", sel, p)
        assert code == 0 and "clip        KeyframeClip 'Short'" in out and "duration    0.5000 s" in out
    code, out, _ = run_info(capsys, "--no-tree", "--animation", "all", p)
    assert code == 0 and "clip 0:" in out and "clip 1:" in out
    code, _, err = run_info(capsys, "--animation", "Jump", p)
    assert code == 1 and "no animation 'Jump'; available: 0 Wave, 1 Short" in err


def test_gltf_json_has_animations(capsys, tmp_path):
    p = _two_animations(tmp_path)
    code, out, _ = run_info(capsys, "--json", "--no-tree", p)
    info = json.loads(out)
    assert [(a["index"], a["name"]) for a in info["animations"]] == [(0, "Wave"), (1, "Short")]
    assert np.allclose([a["duration"] for a in info["animations"]], [1.0, 0.5])
    assert all(a["channels"] >= 1 for a in info["animations"]) and info["name"] == "Wave"


@pytest.mark.skipif(not corpus_files("gltf", "Fox.glb"), reason="third-party corpus absent")
def test_fox_animations(capsys, corpus_dir):
    code, out, _ = run_info(capsys, "--json", "--no-tree", corpus_dir / "gltf" / "Fox.glb")
    rows = json.loads(out)["animations"]
    assert [r["name"] for r in rows] == ["Survey", "Walk", "Run"] and all(r["channels"] == 21 for r in rows)


def test_animation_option_on_a_bvh(capsys, fixtures_dir):
    p = fixtures_dir / "bvh" / "simple.bvh"
    for ok in ("0", "all"):
        assert run_info(capsys, "--no-tree", "--animation", ok, p)[0] == 0
    code, _, err = run_info(capsys, "--animation", "Walk", p)
    assert code == 1 and "holds one clip" in err and "glTF" in err


def test_a_zarr_folder_that_is_no_dataset(capsys, tmp_path):
    (tmp_path / "fake.zarr").mkdir()
    code, out, err = run_info(capsys, tmp_path / "fake.zarr")
    assert code == 1 and out == ""
    assert err.strip() == (f"quatrig info: error: {tmp_path / 'fake.zarr'}: not a quatrig dataset (no manifest.json); "
                           "build one with quatrig batch")  # fmt: skip
