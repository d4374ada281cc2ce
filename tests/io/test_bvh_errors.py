"""Bad BVH input: one FormatError naming file, line, column, expected and found — never anything else."""

from __future__ import annotations

import re
import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import quatrig
from quatrig import FormatError
from quatrig.io import bvh
from support import corpus_files

GOOD = """HIERARCHY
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
Frames: 2
Frame Time: 0.5
0 100 0 0 0 0 0 0 0
10 100 0 90 0 0 0 90 0
"""


def bad(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new, 1)


# (text, line, column or None, words the message must contain)
CASES = {
    "unknown keyword": (bad("    OFFSET 0 -10 0", "    OFSET 0 -10 0"), 8, 5, ["unknown keyword", "'OFSET'", "OFFSET"]),
    "missing close brace": (bad("    }\n  }\n}", "    }\n  }"), 15, 1, ["missing brace", "'}'", "'MOTION'", "hip"]),
    "missing open brace": (bad("ROOT hip\n{", "ROOT hip"), 3, 3, ["expected '{'", "'OFFSET'"]),
    "extra close brace": (bad("}\nMOTION", "}\n}\nMOTION"), 16, 1, ["expected 'ROOT' or 'MOTION'", "'}'"]),
    "bad channel name": (bad("Zrotation Xrotation Yrotation\n", "Zrotation Xrot Yrotation\n"), 5, 54,
                         ["bad channel name", "'Xrot'", "Xrotation"]),
    "too few channel names": (bad("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"),
                              10, 5, ["wrong channel count", "CHANNELS 4", "3 channel names", "'End'"]),
    "too many channel names": (bad("CHANNELS 3 Zrotation", "CHANNELS 2 Zrotation"),
                               9, 36, ["wrong channel count", "CHANNELS 2", "'Yrotation'"]),
    "channel count not a number": (bad("CHANNELS 3 Z", "CHANNELS x Z"), 9, 14, ["channel count", "'x'"]),
    "channel count too big": (bad("CHANNELS 3 Z", "CHANNELS 9 Z"), 9, 14, ["0 to 6", "9"]),
    "duplicate channel": (bad("Zrotation Xrotation Yrotation\n", "Zrotation Zrotation Yrotation\n"), 5, 54,
                          ["Zrotation listed twice"]),
    "offset not a number": (bad("OFFSET 0 -10 0", "OFFSET 0 -1O 0"), 8, 14, ["3 numbers after OFFSET", "'-1O'"]),
    "offset nan": (bad("OFFSET 0 -10 0", "OFFSET 0 nan 0"), 8, 14, ["finite", "'nan'"]),
    "motion value not a number": (bad("10 100 0 90", "10 100 O 90"), 20, 8, ["expected a number", "'O'", "frame 2",
                                                                             "value 3 of 9"]),
    "motion nan": (bad("10 100 0 90", "10 100 NaN 90"), 20, 8, ["finite number", "'NaN'"]),
    "motion inf": (bad("10 100 0 90", "10 100 -inf 90"), 20, 8, ["finite number", "'-inf'"]),
    "motion overflow": (bad("10 100 0 90", "10 100 1e999 90"), 20, 8, ["finite number", "'1e999'", "overflows"]),
    "truncated": (bad("Frames: 2", "Frames: 3"), 20, 23, ["truncated", "27 values", "found 18", "2 complete frames",
                                                           "strict=False"]),
    "more values": (bad("0 90 0\n", "0 90 0 7\n"), 20, 24, ["more values than declared", "18 values", "'7'"]),
    "Frames: 0 with data": (bad("Frames: 2", "Frames: 0"), 19, 1, ["more values than declared", "'Frames: 0'",
                                                                   "found '0'"]),
    "negative frames": (bad("Frames: 2", "Frames: -2"), 17, 9, ["0 or more", "-2"]),
    "frames not integer": (bad("Frames: 2", "Frames: 2.5"), 17, 9, ["whole number", "'2.5'"]),
    "absurd frames": (bad("Frames: 2", "Frames: 99999999999999999999"), 17, 9, ["absurd frame count"]),
    "zero frame time": (bad("Frame Time: 0.5", "Frame Time: 0"), 18, 13, ["absurd frame time", "found 0"]),
    "negative frame time": (bad("Frame Time: 0.5", "Frame Time: -0.5"), 18, 13, ["absurd frame time"]),
    "huge frame time": (bad("Frame Time: 0.5", "Frame Time: 1e9"), 18, 13, ["absurd frame time"]),
    "frame time not number": (bad("Frame Time: 0.5", "Frame Time: fast"), 18, 13, ["frame time", "'fast'"]),
    "missing Frames": (bad("Frames: 2\n", ""), 17, 1, ["'Frames:'", "'Frame'"]),
    "lower-case keyword": (bad("ROOT hip", "root hip"), 2, 1, ["expected 'ROOT'", "'root'"]),
    "lower-case OFFSET": (bad("    OFFSET 0 -10 0", "    offset 0 -10 0"), 8, 5, ["keyword 'offset'", "OFFSET"]),
    "comment line": (bad("HIERARCHY\n", "HIERARCHY\n# exported by hand\n"), 2, 1, ["expected 'ROOT'", "'#'"]),
    "no HIERARCHY": (bad("HIERARCHY\n", ""), 1, 1, ["'HIERARCHY'", "'ROOT'"]),
    "no ROOT": ("HIERARCHY\nMOTION\n", 2, 1, ["'ROOT'", "'MOTION'"]),
    "JOINT outside": (bad("ROOT hip", "JOINT hip"), 2, 1, ["outside any joint"]),
    "ROOT inside": (bad("  JOINT knee", "  ROOT knee"), 6, 3, ["found 'ROOT'"]),
    "joint name missing": (bad("JOINT knee", "JOINT"), 6, 8, ["joint name", "end of line"]),
    "End without Site": (bad("End Site", "End Sight"), 10, 9, ["'Site'", "'Sight'"]),
    "joint inside End Site": (bad("      OFFSET 0 -8 0", "      JOINT toe"), 12, 7, ["End Site has no children"]),
    "channels in End Site": (bad("      OFFSET 0 -8 0", "      OFFSET 0 -8 0 CHANNELS 1 Xrotation"), 12, 30,
                             ["End Site takes no channels"]),
    "missing OFFSET": (bad("      OFFSET 0 -8 0\n", ""), 12, 5, ["expected 'OFFSET'", "End Site of 'knee'"]),
    "second OFFSET": (bad("    OFFSET 0 -10 0", "    OFFSET 0 -10 0 OFFSET 1 1 1"), 8, 20, ["second OFFSET"]),
    "end of file in hierarchy": (GOOD[: GOOD.index("    End Site")], 10, 1, ["missing brace", "end of file", "knee"]),
    "no MOTION": (GOOD[: GOOD.index("MOTION")], 16, 1, ["'MOTION'", "end of file"]),
    "duplicate joint name": (bad("JOINT knee", "JOINT hip"), 6, 3, ["duplicate joint name 'hip'", "line 2"]),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_malformed_case(case):
    text, line, column, words = CASES[case]
    with pytest.raises(FormatError) as info:
        bvh.read(text)
    err = info.value
    msg = str(err)
    assert err.path == "<string>"
    assert (err.line, err.column) == (line, column), msg
    assert msg.startswith(f"<string>:{line}" + (f":{column}:" if column else ":"))
    for w in words:
        assert w in msg, (w, msg)


def test_error_names_the_file(tmp_path):
    p = tmp_path / "walk.bvh"
    p.write_text(CASES["bad channel name"][0])
    with pytest.raises(FormatError, match=r"walk\.bvh:5:54: bad channel name"):
        quatrig.load(p)  # (the root's CHANNELS line)


def test_line_numbers_with_crlf_and_lone_cr():
    for nl in ("\r\n", "\r"):
        with pytest.raises(FormatError) as info:
            bvh.read(CASES["motion nan"][0].replace("\n", nl))
        assert (info.value.line, info.value.column) == (20, 8)


def test_truncated_loads_complete_frames_when_not_strict():
    text = bad("Frames: 2", "Frames: 5")[:-6]  # frame 2 cut in the middle
    with pytest.raises(FormatError, match="1 complete frame;"):
        bvh.read(text)
    with pytest.warns(UserWarning, match="truncated"):
        clip = bvh.read(text, strict=False)
    assert len(clip) == 1 and clip.metadata["bvh"]["frames_declared"] == 5


def test_more_values_ignored_when_not_strict():
    text = bad("0 90 0\n", "0 90 0 7 8\n")
    with pytest.warns(UserWarning, match="more values"):
        clip = bvh.read(text, strict=False)
    assert len(clip) == 2


def test_truncated_points_after_the_last_value(monkeypatch):
    # a frame cut mid-line, trailing blank lines: the error is where the values stop, not past the end
    text = GOOD.replace("Frames: 2", "Frames: 3")[: GOOD.index("90 0 0 0 90 0") + 2] + "\n\n\n"
    for min_bytes in (1 << 30, 0):  # Python and numba token paths
        monkeypatch.setattr(bvh._numbers, "NUMBA_MIN_BYTES", min_bytes)
        with pytest.raises(FormatError, match="1 complete frame;") as info:
            bvh.read(text)
        assert (info.value.line, info.value.column) == (20, 12)
    with pytest.raises(FormatError) as info:
        bvh.read(GOOD[: GOOD.index("0 100 0")])  # no values at all: just after the frame time
    assert (info.value.line, info.value.column) == (18, 16)


def test_frames_zero_with_data_warns_when_not_strict():
    text = bad("Frames: 2", "Frames: 0")
    with pytest.warns(UserWarning, match="more values than declared"):
        clip = bvh.read(text, strict=False)
    assert len(clip) == 1 and clip.metadata["bvh"]["frames_read"] == 0  # the rest pose
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert (
            bvh.read(
                bad(
                    "Frames: 2\nFrame Time: 0.5\n0 100 0 0 0 0 0 0 0\n10 100 0 90 0 0 0 90 0\n",
                    "Frames: 0\nFrame Time: 0.5\n  \r\n",
                )
            ).metadata["bvh"]["frames_read"]
            == 0
        )


def test_huge_frame_count_does_not_allocate():
    text = bad("Frames: 2", "Frames: 1000000000000")
    assert len(text) < 1024
    tracemalloc.start()
    try:
        with pytest.raises(FormatError, match="truncated.*2 complete frames"):
            bvh.read(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            clip = bvh.read(text, strict=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(clip) == 2
    assert peak < 5_000_000


def test_huge_frame_count_large_block_numba_path(monkeypatch):
    from quatrig.io.bvh import _numbers

    monkeypatch.setattr(_numbers, "NUMBA_MIN_BYTES", 0)
    monkeypatch.setattr(_numbers, "PARALLEL_MIN_BYTES", 0)
    text = bad("Frames: 2", "Frames: 1000000000000")
    with pytest.raises(FormatError, match="truncated.*2 complete frames"):
        bvh.read(text)


def test_no_channels_absurd_frames():
    text = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 1000000000\nFrame Time: 0.1\n"
    with pytest.raises(FormatError, match="absurd frame count"):
        bvh.read(text)


def test_not_strict_without_motion_gives_rest_pose():
    clip = bvh.read(GOOD[: GOOD.index("MOTION")], strict=False)
    assert len(clip) == 1
    np.testing.assert_array_equal(clip.translations[0, 1], [0, -10, 0])


# ----------------------------------------------------------------------------- fuzz

_FIXTURES = ["simple.bvh", "odd_channels.bvh", "two_roots_whitespace.bvh"]


def _seeds() -> list[bytes]:
    from support import FIXTURES

    seeds = [(FIXTURES / "bvh" / f).read_bytes() for f in _FIXTURES] + [GOOD.encode()]
    for f in corpus_files("bvh"):
        data = f.read_bytes()
        head, _, rest = data.partition(b"Frame Time:")
        lines = rest.splitlines(keepends=True)
        head = re.sub(rb"Frames:\s*\d+", b"Frames: 3", head)
        seeds.append(head + b"Frame Time:" + b"".join(lines[:4]))  # the hierarchy and 3 frames
    return seeds


SEEDS = _seeds()
_SNIPPETS = [b"{", b"}", b"ROOT", b"JOINT", b"End Site", b"OFFSET", b"CHANNELS", b"MOTION", b"Frames:", b"-",
             b"Frame Time:", b"nan", b"1e999", b"\r", b"\n", b"\t", b" ", b"\x00", b"\xff", b"7", b".", b"e",
             b"Xrotation", b"Yposition", b"999999999999", b"-1", b"0"]  # fmt: skip


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(SEEDS)))
    rnd = draw(st.randoms(use_true_random=False))
    for _ in range(rnd.randint(1, 4)):
        kind = rnd.randrange(4)
        motion = data.find(b"MOTION")
        lo = motion if motion >= 0 and rnd.random() < 0.4 else 0  # the motion block gets its share
        pos = rnd.randint(lo, len(data))
        if kind == 0:  # delete a span
            del data[pos : pos + rnd.randint(1, 40)]
        elif kind == 1:  # insert a keyword, number or odd byte
            data[pos:pos] = rnd.choice(_SNIPPETS)
        elif kind == 2 and data:  # change a byte
            data[min(pos, len(data) - 1)] = rnd.randrange(256)
        else:  # duplicate a span
            data[pos:pos] = data[pos : pos + rnd.randint(1, 80)]
    return bytes(data)


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated(), st.booleans(), st.booleans())
def test_fuzz_only_format_error(data, strict, numba_path):
    """Mutated real and fixture files: a clip or a FormatError with a place, nothing else (both scanner paths)."""
    from quatrig.io.bvh import _channels, _numbers

    saved = _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES, _channels.NUMBA_MIN_JOINT_FRAMES
    if numba_path:
        _numbers.NUMBA_MIN_BYTES = _numbers.PARALLEL_MIN_BYTES = _channels.NUMBA_MIN_JOINT_FRAMES = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            clip = bvh.read(data, strict=strict)
        except FormatError as exc:
            event(exc.message.split(":")[0][:30])
            assert exc.path == "<bytes>" and exc.line is not None and exc.line >= 1
            return
        finally:
            _numbers.NUMBA_MIN_BYTES, _numbers.PARALLEL_MIN_BYTES, _channels.NUMBA_MIN_JOINT_FRAMES = saved
    event("read")
    assert np.all(np.isfinite(clip.rotations)) and np.all(np.isfinite(clip.translations))
    assert len(clip) >= 1
    clip.world_positions()


def test_a_file_under_another_format_s_extension_says_what_it_is(tmp_path, fixtures_dir):
    """A BVH named .glb/.gltf, a GLB or glTF JSON named .bvh: the reader's error, then what the file is and
    the extension to give it; binary and UTF-16 text are named as such, not printed."""
    import struct

    bvh = (fixtures_dir / "bvh" / "simple.bvh").read_bytes()
    doc = b'{"asset": {"version": "2.0"}, "scenes": []}'
    glb = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(doc)) + struct.pack("<I4s", len(doc), b"JSON") + doc
    cases = [("walk.glb", bvh, "(it is a BVH file: rename it to .bvh)"),
             ("walk.gltf", bvh, "(it is a BVH file: rename it to .bvh)"),
             ("model.bvh", glb, "found binary data (starting 'glTF'…) (it is a binary glTF file: rename it to .glb)"),
             ("model2.bvh", doc, "(it is a glTF JSON file: rename it to .gltf)"),
             ("u16.bvh", bvh.decode().encode("utf-16"), "found UTF-16 text (save the file as UTF-8 or ASCII)"),
             ("noise.bvh", bytes(range(256)), "found binary data")]  # fmt: skip
    for name, data, tail in cases:
        (tmp_path / name).write_bytes(data)
        with pytest.raises(FormatError) as e:
            quatrig.load(tmp_path / name)
        msg = str(e.value)
        assert msg.startswith(f"{tmp_path / name}:1:") and msg.endswith(tail), msg
        assert "\\x" not in msg and "\ufffd" not in msg, msg
