"""``quatrig retarget``: writes the result, shows the map, reads mapping files, refuses non-humans."""

from __future__ import annotations

import quatrig
from quatrig.anim import demos
from quatrig.cli.main import main


def _wave(tmp_path):
    path = tmp_path / "wave.bvh"
    quatrig.save(demos.wave(20), path)
    return path


def test_retarget_writes_a_clip_on_the_target(tmp_path, capsys):
    src = _wave(tmp_path)
    out = tmp_path / "wave_mixamo.bvh"
    assert main(["retarget", str(src), "--to", "mixamo", "-o", str(out), "--show-map"]) == 0
    cap = capsys.readouterr()
    assert "mixamorig:LeftArm" in cap.out and "← LeftUpperArm" in cap.out and "root: mixamorig:Hips" in cap.out
    assert "20 of 20 target slots matched" in cap.err
    clip = quatrig.load(out)
    assert clip.skeleton.names[0] == "mixamorig:Hips" and len(clip) == len(quatrig.load(src))
    assert main(["retarget", str(src), "--to", "mixamo", "-o", str(out)]) == 1  # never overwritten
    assert "exists; use --force" in capsys.readouterr().err


def test_retarget_with_a_mapping_file(tmp_path, capsys):
    src = _wave(tmp_path)
    m = tmp_path / "map.toml"
    m.write_text('auto = true\n[map]\nmixamorig:LeftToeBase = ""\n"mixamorig:Head" = "Neck"\n')
    out = tmp_path / "o.bvh"
    # a bare key cannot hold ':' in TOML: the syntax error names the line
    assert main(["retarget", str(src), "--to", "mixamo", "-o", str(out), "--map", str(m)]) == 1
    assert "map.toml:3" in capsys.readouterr().err
    m.write_text('auto = true\n[map]\n"mixamorig:LeftToeBase" = ""\n"mixamorig:Head" = "Neck"\n')
    assert main(["retarget", str(src), "--to", "mixamo", "-o", str(out), "--map", str(m), "--show-map"]) == 0
    text = capsys.readouterr().out
    assert "mixamorig:Head               ← Neck  [file]" in text and "mixamorig:LeftToeBase        ←" not in text
    m.write_text('[map]\n"mixamorig:Head" = "Nek"\n')
    assert main(["retarget", str(src), "--to", "mixamo", "-o", str(out), "--map", str(m), "-f"]) == 1
    err = capsys.readouterr().err
    assert "map.toml:2: map.mixamorig:Head: no joint 'Nek' in the source skeleton" in err


def test_retarget_refuses_what_is_not_human(tmp_path, capsys):
    src = _wave(tmp_path)
    assert main(["retarget", str(src), "--to", "nothing-here", "-o", str(tmp_path / "x.bvh")]) == 1
    assert "not a built-in figure" in capsys.readouterr().err
    assert main(["retarget", str(src), "--to", "humanoid"]) == 1
    assert "give -o OUT" in capsys.readouterr().err


def test_save_map_writes_a_file_that_maps_the_same(tmp_path, capsys):
    from quatrig.retarget import read_mapping, resolve_mapping
    from quatrig.retarget.figures import scheme_skeleton

    src = _wave(tmp_path)
    path = tmp_path / "auto.toml"
    assert main(["retarget", str(src), "--to", "bandai-namco", "--save-map", str(path)]) == 0
    text = path.read_text()
    assert "auto = false" in text and 'UpperArm_L = "LeftUpperArm"  # left_upper_arm' in text
    a, b = quatrig.load(src).skeleton, scheme_skeleton("bandai-namco")
    auto = resolve_mapping(a, b, "auto").names()
    assert read_mapping(path, a, b).names() == auto
    assert main(["retarget", str(src), "--to", "bandai-namco", "--save-map", str(path)]) == 1  # exists


def test_no_stance_keeps_the_scaled_source_path(tmp_path, capsys):
    """--no-stance is retarget(stance=False); the default corrects the root while a foot is planted."""
    import numpy as np
    import pytest

    from quatrig.figures import humanoid
    from support import CORPUS

    src = CORPUS / "bvh" / "games105_lab1_walk60.bvh"
    if not src.exists():
        pytest.skip(f"corpus file {src} absent")
    clip = quatrig.load(src)
    for flag, stance in (([], True), (["--no-stance"], False)):
        out = tmp_path / f"walk_{stance}.bvh"
        assert main(["retarget", str(src), "--to", "humanoid", "-o", str(out), *flag]) == 0
        want = quatrig.retarget(clip, humanoid(), stance=stance, verbose=False).translations[:, 0]
        np.testing.assert_allclose(quatrig.load(out).translations[:, 0], want, atol=1e-5)
    a, b = (quatrig.load(tmp_path / f"walk_{s}.bvh").translations[:, 0] for s in (True, False))
    assert np.abs(a - b).max() > 1e-3  # the correction is at work on a real walk
