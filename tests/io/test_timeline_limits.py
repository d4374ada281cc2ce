"""Timeline files are untrusted: absurd sizes, times and types get a FormatError naming the key and its line."""

import numpy as np
import pytest

import quatrig
from quatrig.anim import Move, Timeline
from quatrig.errors import FormatError, QuatrigError
from quatrig.figures import humanoid
from quatrig.io.timeline import toml_key_lines

HEAD = "\n".join(['[skeleton]', 'figure = "humanoid"', "[[move]]", 'bone = "Head"', "start = 0", "duration = 1",
                  "axis = [0, 0, 1]", "angle = 3", ""])  # fmt: skip

LIMITS = [
    ('fps = 1e9\nduration = 100\n[skeleton]\nfigure = "humanoid"\n', 1, "fps"),
    ('fps = 1000\nduration = 100000\n[skeleton]\nfigure = "humanoid"\n', 2, "duration"),
    ('duration = 1e300\n[skeleton]\nfigure = "humanoid"\n', 1, "duration"),
    (HEAD + "repeat = 1000000000\n", 9, "move[0].repeat"),
    ("fps = 1000\n" + HEAD + "repeat = 90000\n", 10, "move[0].repeat"),  # 9e4 s × 1000 fps: too many frames
    (HEAD.replace("start = 0", "start = 1e300").replace("duration = 1\n", "duration = 1e300\n"), 5, "move[0].start"),
    (HEAD.replace("start = 0", "start = -1e300"), 5, "move[0].start"),
    (HEAD.replace("duration = 1\n", "duration = 1e9\n"), 6, "move[0].duration"),
    ("fps = 1000\n" + HEAD.replace("duration = 1\n", "duration = 100000\n"), 7, "move[0].duration"),
    (HEAD + "relative = 0\n", 9, "move[0].relative"),
    (HEAD + "relative = 1\n", 9, "move[0].relative"),
    (HEAD + "repeat = true\n", 9, "move[0].repeat"),
]


@pytest.mark.parametrize("text,line,key", LIMITS)
def test_limits_name_key_and_line(tmp_path, text, line, key):
    p = tmp_path / "big.toml"
    p.write_text(text)
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert e.value.line == line, str(e.value)
    assert key in str(e.value)


def test_within_limits_loads(tmp_path):
    p = tmp_path / "ok.toml"
    p.write_text("fps = 1000\n" + HEAD + "repeat = 3\nalternate = true\n")
    clip = quatrig.load(p)
    assert clip.fps == 1000 and len(clip) == 3001


def test_api_limits():
    sk = humanoid()
    with pytest.raises(QuatrigError, match="repeat"):
        Move("Head", 0, 1, [1, 0, 0, 0], repeat=10**9)
    with pytest.raises(QuatrigError, match="start"):
        Move("Head", 1e300, 1, [1, 0, 0, 0])
    tl = Timeline(sk, duration=1e5, fps=1000)
    with pytest.raises(QuatrigError, match="frames"):
        tl.to_clip()


def test_deep_nesting_is_a_format_error(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(FormatError):
        quatrig.load(p)


LINES = [
    # a """ string that contains a header is text, not a header
    ('description = """\n[[move]]\n"""\n' + HEAD.replace("angle = 3", 'angle = "x"'), 11, "move[0].angle"),
    ("description = '''\n[[move]]\n'''\n" + HEAD.replace("angle = 3", 'angle = "x"'), 11, "move[0].angle"),
    ('description = "a \\" [[move]]"\n' + HEAD.replace("angle = 3", 'angle = "x"'), 9, "move[0].angle"),
    # two inline tables on one line
    ('move = [\n {bone="Head", start=0, duration=1, axis=[0,0,1], angle=3}, {bone="Head", start=0, duration=1, '
     'axis=[0,0,1], angle="x"},\n]\n[skeleton]\nfigure = "humanoid"\n', 2, "move[1].angle"),
    ('move = [{bone="Head", start=0, duration=1, axis=[0,0,1], angle=3},\n\n {bone="Heed"}]\n'
     '[skeleton]\nfigure = "humanoid"\n', 3, "move[1].bone"),
    # a comment with a quote and a bracket
    ('[skeleton]\nfigure = "humanoid"\n[[move]]\nbone = "Head"  # the "head" [sic\nstart = 0\nduration = 1\n'
     'axis = [0, 0, 1]\nangle = "x"\n', 8, "move[0].angle"),
    # multi-line array value, then the bad key
    (HEAD.replace("axis = [0, 0, 1]", "axis = [\n  0,\n  0,\n  1,\n]").replace("angle = 3", 'angle = "x"'), 12,
     "move[0].angle"),
    ('[skeleton]\nfigure = "humanoid"\n[initial]\n"Head" = {axis=[0,0,1], angle="x"}\n', 4, "initial.Head.angle"),
    ('initial.Head.axis = [0, 0, 1]\n\ninitial.Head.angle = "x"\n[skeleton]\nfigure = "humanoid"\n', 3,
     "initial.Head.angle"),
]  # fmt: skip


@pytest.mark.parametrize("text,line,key", LINES)
def test_lines_robust(tmp_path, text, line, key):
    p = tmp_path / "lines.toml"
    p.write_text(text)
    with pytest.raises(FormatError) as e:
        quatrig.load(p)
    assert e.value.line == line, str(e.value)
    assert key in str(e.value)


def test_key_lines_scanner_details():
    text = 'a = "x # y"  # c\n[t]\nb.c = [[1, 2], [3,\n 4]]\n[[u]]\nv = {w = {x = 1}}\n[[u]]\nv = 2\n'
    lines = toml_key_lines(text)
    assert lines[("a",)] == 1 and lines[("t", "b", "c")] == 3 and lines[("t", "b", "c", 1, 1)] == 4
    assert lines[("u", 0, "v", "w", "x")] == 6 and lines[("u", 1, "v")] == 8
    assert np.all([isinstance(v, int) for v in lines.values()])


def test_file_size_limit(tmp_path):
    from quatrig.io import timeline as io_timeline

    p = tmp_path / "huge.toml"
    with open(p, "wb") as f:
        f.write(b'[skeleton]\nfigure = "humanoid"\n')
        f.write(b"# " + b"x" * (io_timeline._MAX_BYTES + 10) + b"\n")
    with pytest.raises(FormatError, match="small timeline"):
        quatrig.load(p)
