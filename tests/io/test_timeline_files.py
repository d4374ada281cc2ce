"""Timeline files: examples/wave.toml equals the built-in demo; JSON; errors name the key and the line."""

import json
from pathlib import Path

import numpy as np
import pytest

import quatrig
from quatrig.anim.demos import WAVE, wave
from quatrig.errors import FormatError

ROOT = Path(__file__).resolve().parents[2]


def test_wave_toml_equals_demo():
    clip = quatrig.load(ROOT / "examples" / "wave.toml")
    demo = wave()
    assert clip.fps == demo.fps and len(clip) == len(demo)
    assert np.allclose(clip.rotations, demo.rotations, atol=1e-12)
    assert quatrig.load(ROOT / "examples" / "wave.toml", as_timeline=True).end == 8.0


def test_json_same_as_toml(tmp_path):
    p = tmp_path / "wave.json"
    p.write_text(json.dumps(WAVE, indent=1))
    assert np.allclose(quatrig.load(p).rotations, wave().rotations, atol=1e-12)
    assert len(quatrig.load(p, fps=10)) == 81


def test_bones_skeleton_in_seed_terms(tmp_path):
    p = tmp_path / "arm.toml"
    p.write_text(
        """
name = "arm"
fps = 10
[[skeleton.bones]]
name = "upper"
direction = [1, 0, 0]
length = 0.3
[[skeleton.bones]]
name = "lower"
parent = "upper"
direction = [1, 0, 0]
length = 0.25
[initial]
upper = { axis = [0, 0, 1], angle = -10 }
[[move]]
bone = "lower"
start = 0.5
duration = 1
axis = [0, 0, 1]
angle = 90
easing = "linear"
"""
    )
    clip = quatrig.load(p)
    assert clip.skeleton.names == ("upper", "lower", "lower_End")
    tip = clip.world_positions()[-1, 2]
    c, s = np.cos(np.radians(-10)), np.sin(np.radians(-10))
    elbow = 0.3 * np.array([c, s, 0])
    lower = 0.25 * np.array([np.cos(np.radians(80)), np.sin(np.radians(80)), 0])
    assert np.allclose(tip, elbow + lower)
    assert np.allclose(clip.world_positions()[0, 2], 0.55 * np.array([c, s, 0]))


BAD_TOML = [
    (
        '[skeleton]\nfigure = "humanoid"\n[[move]]\nbone = "Head"\nstart = 0\nduration = 1\naxis = [0, 0, 1]\n'
        'angle = "ninety"\n',
        8,
        "move[0].angle",
    ),
    (
        '[skeleton]\nfigure = "humanoid"\n[[move]]\nbone = "Head"\nstart = 0\nduration = 1\nangle = 3\n'
        'axis = [1, 0, 0]\n[[move]]\nbone = "Tail"\n',
        10,
        "move[1].bone",
    ),
    ('[skeleton]\nfigure = "robot"\n', 2, "skeleton.figure"),
    ('[skeleton]\nfigure = "humanoid"\n[[move]]\nbone = "Head"\nstart = 0\nduration = -1\n', 6, "move[0].duration"),
    ('fps = 30\nspeed = 2\n[skeleton]\nfigure = "humanoid"\n', 2, "speed"),
    (
        '[skeleton]\nfigure = "humanoid"\n[[move]]\nbone = "Head"\nstart = 0\nduration = 1\neuler = [1, 2]\n',
        7,
        "move[0].euler",
    ),
    ('[skeleton]\nfigure = "humanoid"\n[[move]]\nbone = "Head"\nstart = 0\nduration = 1\n', 3, "move[0]"),
    (
        '[skeleton]\nbones = [\n  {name = "a", direction = [0, 1, 0], length = 1},\n'
        '  {name = "b", parent = "zz", direction = [0, 1, 0], length = 1},\n]\n',
        4,
        "skeleton.bones[1].parent",
    ),
    ('name = "x"\nfps = = 3\n', 2, "TOML syntax"),
]


@pytest.mark.parametrize("text,line,key", BAD_TOML)
def test_malformed_toml_names_key_and_line(tmp_path, text, line, key):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert e.value.line == line, str(e.value)
    assert key in str(e.value) and str(p) in str(e.value)


def test_malformed_json_has_pointer_and_line(tmp_path):
    good = {"bone": "Head", "start": 0, "duration": 1, "angle": 3, "axis": [0, 0, 1]}
    data = {"skeleton": {"figure": "humanoid"}, "move": [good, {"bone": "Head", "start": "late"}]}
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data, indent=2))
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert e.value.pointer == "/move/1/start"
    assert p.read_text().splitlines()[e.value.line - 1].strip().startswith('"start": "late"')
    p.write_text('{"skeleton": {"figure": "humanoid"},\n "move": [}')
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert e.value.line == 2


def test_not_utf8(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(b'name = "a"\n\xff\xfe\n')
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert e.value.line == 2
