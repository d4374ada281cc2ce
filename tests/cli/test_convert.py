"""``quatrig convert``: BVH ⇄ glTF round trips, options, and never replacing OUT without --force."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import quatrig
from quatrig import FrameClip
from quatrig.cli.main import main
from quatrig.figures import humanoid
from quatrig.quat import from_axis_angle
from support import corpus_files


def _clip(scale=1.0, frames=30):
    sk = humanoid()
    sk = sk.replace(offsets=sk.offsets * scale)
    rot = np.tile(sk.rest_rotations, (frames, 1, 1))
    ang = np.linspace(0, 1.5, frames)
    rot[:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], ang)
    rot[:, sk.index("Spine")] = from_axis_angle([0, 1, 0], 0.3 * ang)
    tr = np.tile(sk.offsets, (frames, 1, 1))
    tr[:, 0, 2] += np.linspace(0, 1, frames) * scale
    return FrameClip(sk, rot, tr, fps=30, name="wave")


def _rel_err(a, b):
    return np.abs(a - b).max() / max(np.ptp(b.reshape(-1, 3), axis=0).max(), 1e-12)


def test_glb_written_by_us_converts_to_gltf_and_back(tmp_path, capsys):
    clip = _clip()
    quatrig.save(clip, tmp_path / "a.glb")
    assert main(["convert", str(tmp_path / "a.glb"), str(tmp_path / "b.gltf")]) == 0
    out = capsys.readouterr().out
    assert "scale: 1" in out and "wrote" in out
    back = quatrig.load(tmp_path / "b.gltf")
    t = clip.frame_times
    assert _rel_err(back.world_positions(t), clip.world_positions(t)) <= 1e-5


def test_bvh_to_gltf_round_trip_in_centimetres(tmp_path, capsys):
    clip = _clip(scale=100.0)
    quatrig.save(clip, tmp_path / "cm.bvh")
    src = quatrig.load(tmp_path / "cm.bvh")
    assert main(["convert", str(tmp_path / "cm.bvh"), str(tmp_path / "cm.glb")]) == 0
    out = capsys.readouterr().out
    assert "scale: 0.01" in out and "cm" in out
    back = quatrig.load(tmp_path / "cm.glb")
    t = src.frame_times
    assert _rel_err(back.world_positions(t), src.world_positions(t) * 0.01) <= 1e-5


BVH = corpus_files("bvh", "*.bvh")
PICK = [p for p in BVH if p.name in ("bvh11_cmu_131_01.bvh", "bvhtoolbox_walk01.bvh", "games105_lab1_walk60.bvh",
                                      "bvhpython_test_freebvh.bvh", "fairmotion_sinusoidal.bvh")]  # fmt: skip


@pytest.mark.parametrize("path", PICK, ids=[p.name for p in PICK])
def test_corpus_bvh_to_gltf_same_world_positions(tmp_path, path, capsys):
    src = quatrig.load(path)
    assert main(["convert", str(path), str(tmp_path / "x.glb")]) == 0
    out = capsys.readouterr().out
    s = float(out.split("scale: ")[1].split()[0])
    back = quatrig.load(tmp_path / "x.glb")
    assert back.skeleton.names == src.skeleton.names
    t = src.frame_times
    assert _rel_err(back.world_positions(t), src.world_positions(t) * s) <= 1e-5


def test_gltf_to_bvh_and_back(tmp_path, corpus_dir, capsys):
    fox = corpus_dir / "gltf" / "Fox.glb"
    assert main(["convert", str(fox), str(tmp_path / "walk.bvh"), "--animation", "Walk", "--fps", "60"]) == 0
    assert "units unchanged" in capsys.readouterr().out
    walk = quatrig.load(fox, animation="Walk")
    assert "Frame Time: 0.01666666667\n" in (tmp_path / "walk.bvh").read_text()  # 10 significant digits
    back = quatrig.load(tmp_path / "walk.bvh")
    assert back.fps == pytest.approx(60, rel=1e-9)
    t = back.frame_times
    assert _rel_err(back.world_positions(t), walk.world_positions(t)) <= 1e-4  # BVH: 6 decimals in degrees


def _offset_lines(text):
    return [line.split()[1:] for line in text.splitlines() if line.strip().startswith("OFFSET")]


def test_gltf_from_a_cm_bvh_converts_back_to_cm(tmp_path, capsys):
    quatrig.save(_clip(scale=100.0), tmp_path / "cm.bvh")
    assert main(["convert", str(tmp_path / "cm.bvh"), str(tmp_path / "cm.glb")]) == 0
    capsys.readouterr()
    assert main(["convert", str(tmp_path / "cm.glb"), str(tmp_path / "back.bvh")]) == 0
    out = capsys.readouterr().out
    assert ("scale: 100 — back to the source's cm (from the file's quatrig extras); --scale 1 keeps metres"
            in out), out  # fmt: skip
    src, back = quatrig.load(tmp_path / "cm.bvh"), quatrig.load(tmp_path / "back.bvh")
    assert _offset_lines((tmp_path / "back.bvh").read_text()) == _offset_lines((tmp_path / "cm.bvh").read_text())
    t = src.frame_times
    assert _rel_err(back.world_positions(t), src.world_positions(t)) <= 1e-5
    assert main(["convert", str(tmp_path / "cm.glb"), str(tmp_path / "m.bvh"), "--scale", "1"]) == 0
    assert "scale: 1 — scale 1 given" in capsys.readouterr().out
    metres = quatrig.load(tmp_path / "m.bvh")
    assert _rel_err(metres.world_positions(t), src.world_positions(t) * 0.01) <= 1e-5


def test_gltf_from_elsewhere_to_bvh_hints_at_cm(tmp_path, capsys):
    quatrig.save(_clip(), tmp_path / "m.glb")  # a clip made in metres: no source units to restore
    assert main(["convert", str(tmp_path / "m.glb"), str(tmp_path / "m.bvh")]) == 0
    out = capsys.readouterr().out
    assert "scale: 1 — units unchanged (metres); BVH files are often in cm: --scale 100" in out


def test_never_overwrites_without_force(tmp_path, capsys):
    quatrig.save(_clip(frames=3), tmp_path / "a.glb")
    (tmp_path / "out.gltf").write_text("mine")
    assert main(["convert", str(tmp_path / "a.glb"), str(tmp_path / "out.gltf")]) == 1
    err = capsys.readouterr().err
    assert f"{tmp_path / 'out.gltf'} exists; use --force to replace it" in err
    assert (tmp_path / "out.gltf").read_text() == "mine"
    assert main(["convert", str(tmp_path / "a.glb"), str(tmp_path / "out.gltf"), "--force"]) == 0
    assert quatrig.load(tmp_path / "out.gltf").skeleton.names == humanoid().names


def test_short_force_option_replaces_too(tmp_path, capsys):
    quatrig.save(_clip(frames=3), tmp_path / "a.glb")
    (tmp_path / "out.bvh").write_text("mine")
    assert main(["convert", str(tmp_path / "a.glb"), str(tmp_path / "out.bvh"), "-f"]) == 0
    assert quatrig.load(tmp_path / "out.bvh").skeleton.names == humanoid().names


def test_options_animation_scale_mesh_fps(tmp_path, corpus_dir, capsys):
    fox = corpus_dir / "gltf" / "Fox.glb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["convert", str(fox), str(tmp_path / "all.gltf"), "--animation", "all", "--no-mesh",
                     "--scale", "0.5", "--fps", "24"]) == 0  # fmt: skip
    assert "scale: 0.5" in capsys.readouterr().out
    clips = quatrig.load(tmp_path / "all.gltf", animation="all")
    assert [c.name for c in clips] == ["Survey", "Walk", "Run"]
    assert clips[0].metadata["gltf"]["meshes"] == []
    keys = clips[1].rotation_tracks[next(iter(clips[1].rotation_tracks))]
    assert np.allclose(np.diff(keys.times), 1 / 24, atol=1e-5)
    orig = quatrig.load(fox, animation="Walk")
    assert _rel_err(clips[1].world_positions([0.25]), orig.world_positions([0.25]) * 0.5) < 1e-3


def test_user_errors_exit_1_with_one_line(tmp_path, corpus_dir, capsys):
    fox = corpus_dir / "gltf" / "Fox.glb"
    assert main(["convert", str(fox), str(tmp_path / "x.bvh"), "--animation", "all"]) == 1
    assert "choose one with --animation" in capsys.readouterr().err
    assert main(["convert", str(fox), str(tmp_path / "x.glb"), "--animation", "Dance"]) == 1
    assert "Survey, Walk, Run" in capsys.readouterr().err
    assert main(["convert", str(fox), str(tmp_path / "x.glb"), "--scale", "-2"]) == 1
    assert main(["convert", str(tmp_path / "nope.bvh"), str(tmp_path / "x.glb")]) == 1
    assert main(["convert", str(fox), str(tmp_path / "x.obj")]) == 1
    assert "supported" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_first_of_several_animations_is_said(tmp_path, corpus_dir, capsys):
    fox = corpus_dir / "gltf" / "Fox.glb"
    assert main(["convert", str(fox), str(tmp_path / "fox.bvh")]) == 0
    out = capsys.readouterr().out
    assert "(animation 'Survey', 1 of 3; --animation NAME|INDEX|all to choose)" in out
    assert main(["convert", str(fox), str(tmp_path / "run.bvh"), "--animation", "2"]) == 0
    assert "(animation 'Run', 3 of 3)" in capsys.readouterr().out


def test_animation_argument_prefers_an_exact_name_to_an_index(tmp_path, capsys):
    sk = humanoid()
    rest = np.tile(sk.rest_rotations, (3, 1, 1))
    clips = [FrameClip(sk, rest, fps=10 * (k + 1), name=n) for k, n in enumerate(["intro", "2", "outro"])]
    quatrig.save(clips, tmp_path / "three.glb")
    for arg, want in [("2", "2"), ("0", "intro"), ("-1", "outro"), ("outro", "outro")]:
        out = tmp_path / f"pick{arg}.bvh"
        assert main(["convert", str(tmp_path / "three.glb"), str(out), "--animation", arg]) == 0
        assert f"clip(s) ('{want}')" in capsys.readouterr().out, arg
    assert quatrig.load(tmp_path / "three.glb", animation="2").name == "2"  # the reader API agrees
    assert quatrig.load(tmp_path / "three.glb", animation=2).name == "outro"
    assert main(["convert", str(tmp_path / "three.glb"), str(tmp_path / "x.bvh"), "--animation", "7"]) == 1
    assert "outside 0..2" in capsys.readouterr().err


def test_loading_shows_progress_when_asked(tmp_path, monkeypatch, capsys):
    quatrig.save(_clip(scale=100.0), tmp_path / "cm.bvh")
    monkeypatch.setenv("QUATRIG_PROGRESS", "1")
    assert main(["convert", str(tmp_path / "cm.bvh"), str(tmp_path / "cm.glb")]) == 0
    err = capsys.readouterr().err
    assert "loading cm.bvh" in err and "done in" in err
    monkeypatch.setenv("QUATRIG_PROGRESS", "0")
    assert main(["convert", str(tmp_path / "cm.bvh"), str(tmp_path / "cm2.glb")]) == 0
    assert "loading" not in capsys.readouterr().err


@pytest.mark.parametrize("name", ["out.glb", "out.bvh", "noext"])
def test_a_folder_as_output_is_refused_even_with_force(capsys, tmp_path, fixtures_dir, name):
    """convert, export-html and save() name the folder and leave it (and what it holds) alone."""
    src = fixtures_dir / "bvh" / "simple.bvh"
    folder = tmp_path / name
    folder.mkdir()
    (folder / "keep.txt").write_text("mine")
    for argv in (["convert", str(src), str(folder), "--force"],
                 ["export-html", str(src), "-o", str(folder), "--force"]):  # fmt: skip
        assert main(argv) == 1
        err = capsys.readouterr().err.strip()
        assert err.endswith(f"{folder} is a folder; give a file name") and "\n" not in err, err
    with pytest.raises(quatrig.QuatrigError, match="is a folder; give a file name"):
        quatrig.save(quatrig.load(src), folder, overwrite=True)
    assert (folder / "keep.txt").read_text() == "mine" and sorted(p.name for p in folder.iterdir()) == ["keep.txt"]


def test_loading_a_folder_says_it_is_a_folder(tmp_path):
    (tmp_path / "takes").mkdir()
    (tmp_path / "takes.bvh").mkdir()
    for p in (tmp_path / "takes", tmp_path / "takes.bvh"):
        with pytest.raises(quatrig.QuatrigError, match=r"is a folder, not a file$"):
            quatrig.load(p)


@pytest.mark.parametrize("value", ["-3", "0", "nan", "x"])
def test_a_bad_fps_is_a_usage_error_as_in_render_and_batch(capsys, tmp_path, fixtures_dir, value):
    with pytest.raises(SystemExit) as e:
        main(["convert", str(fixtures_dir / "bvh" / "simple.bvh"), str(tmp_path / "x.glb"), "--fps", value])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "quatrig convert: error: argument --fps: " in err and repr(value) in err, err
