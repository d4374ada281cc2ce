"""``quatrig render``: files written, never overwritten without --force, exit codes 0/1/2."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from quatrig.cli.main import main
from support import corpus_files

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "render" / "arms.bvh"


@pytest.fixture(scope="module", autouse=True)
def _needs_gl():
    from quatrig.errors import RenderError
    from quatrig.render.context import create_offscreen_context

    try:
        create_offscreen_context().release()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")


def test_render_gif_and_refuse_overwrite(tmp_path, capsys):
    out = tmp_path / "a.gif"
    assert main(["render", str(FIXTURE), "-o", str(out), "--size", "160x120", "--frames", "0:6", "-q"]) == 0
    assert iio.imread(out, index=None).shape[:3] == (6, 120, 160)
    assert "wrote" in capsys.readouterr().out
    assert main(["render", str(FIXTURE), "-o", str(out), "--size", "160x120", "-q"]) == 1
    err = capsys.readouterr().err
    assert f"{out} exists; use --force to replace it" in err and len(err.strip().splitlines()) == 1
    assert main(["render", str(FIXTURE), "-o", str(out), "--size", "160x120", "--frames", "0:3", "-q", "-f"]) == 0
    assert iio.imread(out, index=None).shape[0] == 3


def test_render_one_frame_png_and_mp4(tmp_path):
    png = tmp_path / "shot.png"
    assert main(["render", str(FIXTURE), "--frame", "5", "-o", str(png), "--size", "200x100", "--camera", "front"]) == 0
    assert iio.imread(png).shape == (100, 200, 3)
    mp4 = tmp_path / "clip.mp4"
    assert main(["render", str(FIXTURE), "-o", str(mp4), "--size", "160x120", "--fps", "12", "-q", "--axes"]) == 0
    assert iio.imread(mp4).shape == (12, 120, 160, 3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["-o", "x.png", "--size", "big"], "--size: must look like 1280x720"),
        (["-o", "x.png", "--size", "1280*720"], "--size: must look like 1280x720"),
        (["-o", "x.png", "--size", "0x720"], "--size: width and height must be 16 to 8192"),
        (["-o", "x.gif", "--fps", "0"], "--fps: must be a positive number"),
        (["-o", "x.gif", "--fps", "nan"], "--fps: expected a finite number"),
        (["-o", "x.gif", "--samples", "-3"], "--samples: must be 0 (off), 2, 4, 8 or 16"),
        (["-o", "x.gif", "--samples", "3"], "--samples: must be 0 (off), 2, 4, 8 or 16"),
        (["-o", "x.gif", "--frames", "10-20"], "--frames: must look like A:B"),
        (["-o", "x.gif", "--frames", "20:10"], "--frames: A:B must have B > A"),
        (["-o", "x.png", "--frame", "-1"], "--frame: must be 0 or more"),
        (["-o", "x.png", "--frame", "two"], "--frame: expected a whole number"),
        (["-o", "x.png", "--camera", "sideways"], "--camera: must be one of front"),
        (["-o", "x.png", "--camera", "10,20,-5"], "--camera: must be one of front"),
        (["-o", "x.png", "--color", "mauve"], "--color: colour must be"),
        (["-o", "x.mp4", "--frame", "3"], "--frame N renders one still to a .png"),
        (["-o", "x.png", "--frame", "3", "--frames", "0:4"], "give --frame N or --frames A:B, not both"),
    ],
)
def test_bad_option_values_are_usage_errors(tmp_path, capsys, argv, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        main(["render", str(FIXTURE), *argv])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: quatrig render") and message in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize(
    "argv, message",
    [
        (["-o", "x.avi"], "must end in"),
        (["-o", "x.png", "--frame", "999"], "--frame must be within 0..11 (12 frames at 12 fps)"),
        (["-o", "x.gif", "--frames", "500:"], "--frames must start within 0..11"),
        (["-o", "x.png", "--color", "red", "--color", "blue"], "2 --color for 1 figure"),
        (["-o", "x.png", "--animation", "Walk"], "--animation chooses among the animations of a glTF file"),
        (["-o", "nofolder/x.png"], "nofolder: no such folder"),
    ],
)
def test_user_errors_are_one_line_exit_1(tmp_path, capsys, argv, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(FIXTURE), *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_three_colours_for_two_files(tmp_path, capsys):
    argv = ["render", str(FIXTURE), str(FIXTURE), "-o", str(tmp_path / "x.png")]
    assert main([*argv, "--color", "red", "--color", "blue", "--color", "green"]) == 1
    assert "3 --color for 2 figures" in capsys.readouterr().err


def test_bad_values_exit_2_as_a_process_without_traceback(tmp_path):
    import subprocess
    import sys

    for extra in (["--size", "0x720"], ["--camera", "nowhere"], ["--frames", "1-2"]):
        r = subprocess.run([sys.executable, "-m", "quatrig", "render", str(FIXTURE), "-o", str(tmp_path / "x.png"),
                            *extra], capture_output=True, text=True, timeout=60)  # fmt: skip
        assert r.returncode == 2 and "Traceback" not in r.stderr and "usage:" in r.stderr, r.stderr


def test_missing_file_and_usage(tmp_path, capsys):
    assert main(["render", str(tmp_path / "none.bvh"), "-o", str(tmp_path / "x.png")]) == 1
    with pytest.raises(SystemExit) as e:
        main(["render", str(FIXTURE)])  # -o is required
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["render", "--help"])
    assert e.value.code == 0


def _figure_rows_cols(png: Path) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns holding figure pixels (the default blue: blue well above red) of a render."""
    img = iio.imread(png)[..., :3].astype(int)
    fig = img[..., 2] - img[..., 0] > 60
    return np.nonzero(fig.any(axis=1))[0], np.nonzero(fig.any(axis=0))[0]


@pytest.mark.parametrize(
    "name, frame",
    [("fixture", 6), ("bandainamco_dataset-2_wave-left-hand_active_011.bvh", 10)],
)
def test_framing_leaves_a_margin_round_the_joint_spheres(tmp_path, name, frame):
    if name == "fixture":
        src = FIXTURE
    else:
        files = list(corpus_files("bvh", name))
        if not files:
            pytest.skip(f"corpus {name} not present")
        src = files[0]
    png = tmp_path / "f.png"
    assert main(["render", str(src), "--frame", str(frame), "-o", str(png), "--size", "320x180"]) == 0
    rows, cols = _figure_rows_cols(png)
    assert len(rows) > 40  # the figure is there, at a useful size
    gap = 0.02 * 180  # at least ~2 % of the height clear above the raised hand and below the feet
    assert rows.min() >= gap and rows.max() <= 179 - gap, (rows.min(), rows.max())
    assert cols.min() >= gap and cols.max() <= 319 - gap


def test_animation_all_renders_every_glTF_animation_side_by_side(tmp_path, capsys):
    import quatrig
    from quatrig.figures import humanoid

    sk = humanoid()
    rot = np.tile(sk.rest_rotations, (11, 1, 1))
    clips = [quatrig.FrameClip(sk, rot, fps=10, name="A"), quatrig.FrameClip(sk, rot[:6], fps=10, name="B")]
    glb = quatrig.save(clips, tmp_path / "two.glb")
    one, both = tmp_path / "one.png", tmp_path / "both.png"
    assert main(["render", str(glb), "-o", str(one), "--size", "320x180", "--animation", "B"]) == 0
    assert main(["render", str(glb), "-o", str(both), "--size", "320x180", "--animation", "all"]) == 0

    def orange_cols(png):  # the second character's palette colour: red well above blue
        img = iio.imread(png)[..., :3].astype(int)
        return np.nonzero((img[..., 0] - img[..., 2] > 60).any(axis=0))[0]

    _, blue = _figure_rows_cols(both)
    assert len(orange_cols(one)) == 0 and len(_figure_rows_cols(one)[1]) > 10  # one figure, the first colour
    assert len(orange_cols(both)) > 10 and orange_cols(both).min() > blue.max()  # a second one, to its right
    assert main(["render", str(glb), "-o", str(tmp_path / "x.png"), "--animation", "C"]) == 1
    assert "no animation named 'C'" in capsys.readouterr().err


def _figure_pixels(path: Path, ref: Path) -> int:
    a, b = iio.imread(path)[..., :3].astype(int), iio.imread(ref)[..., :3].astype(int)
    return int(np.sum(np.abs(a - b).max(-1) > 8))


def test_body_and_bones_on_a_bvh(tmp_path, capsys):
    """--body puts the generated body on a file without a mesh; --bones draws the skeleton over it."""
    outs = {}
    for name, extra in (("bones", []), ("body", ["--body"]), ("both", ["--body", "--bones"]),
                        ("lbs", ["--body", "--skin", "lbs"])):  # fmt: skip
        outs[name] = tmp_path / f"{name}.png"
        argv = ["render", str(FIXTURE), "--frame", "8", "--size", "240x180", "-q", "-o", str(outs[name]), *extra]
        assert main(argv) == 0
    assert "wrote" in capsys.readouterr().out
    assert _figure_pixels(outs["body"], outs["bones"]) > 200  # a body, not the octahedral bones
    assert _figure_pixels(outs["both"], outs["body"]) > 50  # the bones drawn over it
    assert _figure_pixels(outs["lbs"], outs["body"]) > 0  # LBS is not DQS where the arms bend


def test_skin_option_is_checked(capsys):
    with pytest.raises(SystemExit) as e:
        main(["render", str(FIXTURE), "-o", "x.png", "--skin", "cubic"])
    assert e.value.code == 2 and "--skin" in capsys.readouterr().err


def test_gltf_meshes_by_default_and_no_mesh(tmp_path):
    files = corpus_files("gltf", "CesiumMan.glb")
    if not files:
        pytest.skip("CesiumMan.glb is not in the corpus")
    mesh, bones = tmp_path / "mesh.png", tmp_path / "bones.png"
    assert main(["render", str(files[0]), "--size", "240x180", "-q", "-o", str(mesh)]) == 0
    assert main(["render", str(files[0]), "--size", "240x180", "-q", "--no-mesh", "-o", str(bones)]) == 0
    assert _figure_pixels(mesh, bones) > 500


def test_a_short_clip_ends_on_its_last_pose_at_any_output_rate(tmp_path, capsys):
    """A 2-frame clip at 30 fps drawn at 25 fps: 2 frames (the first pose, then the last), not the first alone."""
    import quatrig
    from quatrig import FrameClip
    from quatrig.figures import humanoid
    from quatrig.quat import from_axis_angle, mul

    sk = humanoid()
    rot = np.tile(sk.rest_rotations, (2, 1, 1))
    arm = sk.index("LeftUpperArm")
    rot[1, arm] = mul(rot[1, arm], from_axis_angle([0.0, 0.0, 1.0], 1.2))
    quatrig.save(FrameClip(sk, rot, fps=30), tmp_path / "two.bvh")
    for fps in ("25", "30", "60"):
        out = tmp_path / f"two_{fps}.gif"
        assert main(["render", str(tmp_path / "two.bvh"), "-o", str(out), "--fps", fps, "--size", "64x36"]) == 0
        n = {"25": 2, "30": 2, "60": 3}[fps]
        assert f"{n} frames" in capsys.readouterr().out
        frames = iio.imread(out, index=None)
        assert len(frames) == n and not np.array_equal(frames[0], frames[-1])
