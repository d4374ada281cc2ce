"""Bad and hostile glTF: every problem is a FormatError with the JSON pointer, never a crash or a read outside."""

from __future__ import annotations

import builtins
import copy
import json
import os
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quatrig
from quatrig import FormatError, FrameClip, Skeleton
from quatrig.io.gltf import write
from quatrig.io.gltf.reader import read_bytes
from quatrig.quat import from_axis_angle
from support import peak_bytes


def _small_clip():
    sk = Skeleton(["root", "arm", "hand"], [-1, 0, 1], [[0, 1, 0], [0.3, 0, 0], [0.25, 0, 0]])
    rot = np.tile(sk.rest_rotations, (4, 1, 1))
    rot[:, 1] = from_axis_angle([0, 0, 1], np.linspace(0, 1, 4))
    tr = np.tile(sk.offsets, (4, 1, 1))
    tr[:, 0, 0] = np.linspace(0, 1, 4)
    return FrameClip(sk, rot, tr, fps=10, name="move")


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    write(_small_clip(), d / "s.glb")
    write(_small_clip(), d / "s.gltf")
    return d


def glb_parts(data: bytes):
    jlen = struct.unpack_from("<I", data, 12)[0]
    js = json.loads(data[20 : 20 + jlen])
    bin_chunk = data[20 + jlen + 8 :]
    return js, bin_chunk


def make_glb(js, bin_chunk) -> bytes:
    from quatrig.io.gltf._container import pack_glb

    return pack_glb(json.dumps(js).encode(), bin_chunk)


def expect(data, pointer=None, match=None, tmp_path=None, name="x.glb"):
    if tmp_path is not None:
        p = tmp_path / name
        p.write_bytes(data)
        call = lambda: quatrig.load(p)  # noqa: E731
    else:
        call = lambda: read_bytes(data)  # noqa: E731
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(FormatError) as info:
            call()
    if pointer is not None:
        assert info.value.pointer == pointer, str(info.value)
    if match is not None:
        assert match in str(info.value), str(info.value)
    return info.value


# ----------------------------------------------------------------------------- the container
def test_truncated_and_bad_headers(small_files):
    data = (small_files / "s.glb").read_bytes()
    for cut in (0, 5, 11, 12, 19, 100, len(data) - 1):
        expect(data[:cut])
    expect(b"glTF" + struct.pack("<II", 1, len(data) - 0) + data[12:], match="version")
    expect(b"gLTF" + data[4:], match="JSON")  # not GLB magic → parsed as JSON text
    bad_len = data[:8] + struct.pack("<I", len(data) + 100) + data[12:]
    expect(bad_len, match="truncated")
    short_len = data[:8] + struct.pack("<I", len(data) - 4) + data[12:]
    expect(short_len, match="length mismatch")
    chunk_len = data[:12] + struct.pack("<I", 10**9) + data[16:]
    expect(chunk_len, match="chunk 0 says")
    not_json = data[:16] + struct.pack("<I", 0x12345678) + data[20:]
    expect(not_json, match="first GLB chunk must be JSON")


def test_json_problems():
    expect(b"{", match="invalid JSON")
    expect(b"[1, 2]", match="top level")
    expect(b"\xff\xfe{}", match="UTF-8")
    expect(b"[" * 100_000 + b"]" * 100_000)
    expect(b'{"asset": {"version": "1.0"}}', pointer="/asset/version")
    expect(b'{"nodes": []}', match="asset")
    expect(b'{"asset": {"version": "2.0"}, "nodes": 5}', pointer="/nodes")
    expect(b'{"asset": {"version": "2.0"}, "nodes": [5]}', pointer="/nodes/0")


# ----------------------------------------------------------------------------- accessors, buffers
def _mutate(small_files, fn):
    js, b = glb_parts((small_files / "s.glb").read_bytes())
    fn(js, b)
    return make_glb(js, b), js


def _anim_accessors(js):
    s = js["animations"][0]["samplers"][0]
    return s["input"], s["output"]


def test_accessor_outside_its_buffer(small_files):
    def fn(js, b):
        _, out = _anim_accessors(js)
        js["accessors"][out]["byteOffset"] = 10**6
        fn.out = out

    data, _ = _mutate(small_files, fn)
    expect(data, pointer=f"/accessors/{fn.out}", match="accessor needs")


def test_buffer_view_outside_buffer(small_files):
    def fn(js, b):
        _, out = _anim_accessors(js)
        fn.bv = js["accessors"][out]["bufferView"]
        js["bufferViews"][fn.bv]["byteLength"] = 10**7

    data, _ = _mutate(small_files, fn)
    expect(data, pointer=f"/bufferViews/{fn.bv}", match="outside buffer")


def test_buffer_bigger_than_bin_chunk(small_files):
    data, _ = _mutate(small_files, lambda js, b: js["buffers"][0].update(byteLength=10**9))
    expect(data, pointer="/buffers/0", match="BIN chunk")


def test_count_mismatch_between_input_and_output(small_files):
    def fn(js, b):
        inp, out = _anim_accessors(js)
        js["accessors"][out]["count"] -= 1

    data, _ = _mutate(small_files, fn)
    expect(data, pointer="/animations/0/samplers/0", match="output has")


def test_cubic_needs_three_outputs_per_key(small_files):
    data, _ = _mutate(small_files, lambda js, b: js["animations"][0]["samplers"][0].update(interpolation="CUBICSPLINE"))
    expect(data, pointer="/animations/0/samplers/0", match="needs")


def test_times_not_increasing(small_files):
    def fn(js, b):
        inp, _ = _anim_accessors(js)
        acc = js["accessors"][inp]
        off = js["bufferViews"][acc["bufferView"]].get("byteOffset", 0)
        t = np.frombuffer(b, "<f4", acc["count"], off).copy()
        t[2] = t[1]
        b[off : off + 4 * len(t)] = t.tobytes()
        fn.inp = inp

    js, b = glb_parts((small_files / "s.glb").read_bytes())
    b = bytearray(b)
    fn(js, b)
    expect(make_glb(js, bytes(b)), pointer=f"/accessors/{fn.inp}", match="increase strictly")


def test_indices_out_of_range(small_files):
    cases = [
        (lambda js: js["nodes"][0]["children"].append(999), "/nodes/0/children/1"),
        (lambda js: js["animations"][0]["channels"][0].update(sampler=50), "/animations/0/channels/0/sampler"),
        (
            lambda js: js["animations"][0]["channels"][0]["target"].update(node=-1),
            "/animations/0/channels/0/target/node",
        ),
        (lambda js: js["animations"][0]["samplers"][0].update(input=10**6), "/animations/0/samplers/0/input"),
        (lambda js: js["skins"][0]["joints"].append(77), "/skins/0/joints/3"),
        (lambda js: js["accessors"][0].update(bufferView=99), "/accessors/0/bufferView"),
        (lambda js: js["bufferViews"][0].update(buffer=3), "/bufferViews/0/buffer"),
        (lambda js: js["nodes"][3].update(mesh=4), "/nodes/3/mesh"),
        (lambda js: js["skins"][0].update(inverseBindMatrices="x"), "/skins/0/inverseBindMatrices"),
    ]
    for fn, pointer in cases:
        data, _ = _mutate(small_files, lambda js, b, fn=fn: fn(js))
        expect(data, pointer=pointer)


def test_joint_index_and_vertex_index_out_of_range(small_files):
    def joints(js, b):
        prim = js["meshes"][0]["primitives"][0]
        acc = js["accessors"][prim["attributes"]["JOINTS_0"]]
        off = js["bufferViews"][acc["bufferView"]].get("byteOffset", 0)
        b[off] = 200

    js, b = glb_parts((small_files / "s.glb").read_bytes())
    b = bytearray(b)
    joints(js, b)
    expect(make_glb(js, bytes(b)), pointer="/meshes/0/primitives/0/attributes/JOINTS_0", match="JOINTS_0 values")

    js, b = glb_parts((small_files / "s.glb").read_bytes())
    b = bytearray(b)
    prim = js["meshes"][0]["primitives"][0]
    acc = js["accessors"][prim["indices"]]
    off = js["bufferViews"][acc["bufferView"]].get("byteOffset", 0)
    b[off : off + 2] = struct.pack("<H", 65000)
    expect(make_glb(js, bytes(b)), pointer=f"/accessors/{prim['indices']}", match="out of range")


def test_cycles_and_two_parents(small_files):
    data, _ = _mutate(small_files, lambda js, b: js["nodes"][2].setdefault("children", []).append(0))
    expect(data, match="cycle")
    data, _ = _mutate(small_files, lambda js, b: js["nodes"][0]["children"].append(2))
    expect(data, pointer="/nodes/1/children/0", match="two parents (nodes 0 and 1)")
    data, _ = _mutate(small_files, lambda js, b: js["nodes"][1].update(children=[1]))
    expect(data, pointer="/nodes/1/children/0", match="itself")


def test_bad_values(small_files):
    cases = [
        (lambda js: js["nodes"][1].update(rotation=[0, 0, 0, 0]), "/nodes/1/rotation"),
        (lambda js: js["nodes"][1].update(translation=[0, "a", 0]), "/nodes/1/translation"),
        (lambda js: js["nodes"][1].update(scale=[-1, 1, 1]), "/nodes/1/scale"),
        (lambda js: js["nodes"][1].update(matrix=[0] * 16), "/nodes/1/matrix"),
        (lambda js: js["accessors"][0].update(componentType=1), "/accessors/0/componentType"),
        (lambda js: js["accessors"][0].update(count=0), "/accessors/0/count"),
        (lambda js: js["accessors"][0].update(type="VEC7"), "/accessors/0/type"),
        (lambda js: js["animations"][0]["samplers"][0].update(interpolation="BOUNCE"),
         "/animations/0/samplers/0/interpolation"),
        (lambda js: js["bufferViews"][0].update(byteStride=3), "/bufferViews/0/byteStride"),
    ]  # fmt: skip
    n_channels = len(glb_parts((small_files / "s.glb").read_bytes())[0]["animations"][0]["channels"])
    cases.append(
        (
            lambda js: js["animations"][0]["channels"].append(js["animations"][0]["channels"][0]),
            f"/animations/0/channels/{n_channels}/target",
        )
    )
    for fn, pointer in cases:
        data, _ = _mutate(small_files, lambda js, b, fn=fn: fn(js))
        expect(data, pointer=pointer)


def test_implicit_accessor_huge_count_is_refused(small_files):
    def fn(js, b):
        _, out = _anim_accessors(js)
        del js["accessors"][out]["bufferView"]
        js["accessors"][out]["count"] = 10**12
        fn.out = out

    data, _ = _mutate(small_files, fn)
    expect(data, pointer=f"/accessors/{fn.out}", match="refusing")


# ----------------------------------------------------------------------------- URIs
@pytest.mark.parametrize(
    ("uri", "match"),
    [
        ("../../etc/passwd", "outside"),
        ("sub/../../outside.bin", "outside"),
        ("/etc/passwd", "absolute"),
        ("%2Fetc%2Fpasswd", "absolute"),
        ("..%2F..%2Fetc%2Fpasswd", "outside"),
        ("file:///etc/passwd", "scheme"),
        ("http://example.com/x.bin", "scheme"),
        ("C:/Windows/x.bin", "scheme"),
        ("data:application/octet-stream,notbase64", "base64"),
        ("data:application/octet-stream;base64,@@@@", "base64"),
        ("missing.bin", "not found"),
    ],
)
def test_uris_never_read_outside_the_folder(small_files, tmp_path, uri, match, monkeypatch):
    js = json.loads((small_files / "s.gltf").read_text())
    js["buffers"][0]["uri"] = uri
    inner = tmp_path / "inner"
    inner.mkdir()
    (tmp_path / "outside.bin").write_bytes(b"\0" * 10**5)
    p = inner / "x.gltf"
    p.write_text(json.dumps(js))
    opened = []
    real_open = builtins.open

    def spy(file, *a, **k):
        opened.append(Path(file).resolve())
        return real_open(file, *a, **k)

    monkeypatch.setattr(builtins, "open", spy)
    with pytest.raises(FormatError) as info:
        quatrig.load(p)
    monkeypatch.undo()
    assert info.value.pointer == "/buffers/0/uri" or info.value.pointer == "/buffers/0", str(info.value)
    assert match in str(info.value)
    assert all(f.is_relative_to(inner.resolve()) for f in opened), opened


def test_symlink_out_of_the_folder_is_refused(small_files, tmp_path):
    js = json.loads((small_files / "s.gltf").read_text())
    inner = tmp_path / "inner"
    inner.mkdir()
    (inner / "link.bin").symlink_to(small_files / "s.bin")
    js["buffers"][0]["uri"] = "link.bin"
    (inner / "x.gltf").write_text(json.dumps(js))
    with pytest.raises(FormatError, match="outside"):
        quatrig.load(inner / "x.gltf")


def test_bin_shorter_than_byte_length(small_files, tmp_path):
    js = json.loads((small_files / "s.gltf").read_text())
    (tmp_path / "short.bin").write_bytes(b"\0" * 16)
    js["buffers"][0]["uri"] = "short.bin"
    (tmp_path / "x.gltf").write_text(json.dumps(js))
    with pytest.raises(FormatError, match="has 16 bytes") as info:
        quatrig.load(tmp_path / "x.gltf")
    assert info.value.pointer == "/buffers/0/uri"


def test_data_uri_buffers_are_legal(small_files, tmp_path):
    import base64

    js = json.loads((small_files / "s.gltf").read_text())
    raw = (small_files / "s.bin").read_bytes()
    js["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(raw).decode()
    (tmp_path / "x.gltf").write_text(json.dumps(js))
    clip = quatrig.load(tmp_path / "x.gltf")
    assert np.allclose(clip.world_positions([0.1]), _small_clip().world_positions([0.1]), atol=1e-6)


def test_error_message_names_file_and_pointer(small_files, tmp_path):
    data, _ = _mutate(small_files, lambda js, b: js["accessors"][3].update(count=10**6))
    err = expect(data, tmp_path=tmp_path, name="bad.glb")
    assert str(err).startswith(str(tmp_path / "bad.glb") + " at /")


# ----------------------------------------------------------------------------- fuzz
SEEDS = {}


def _seed_files():
    if not SEEDS:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            write(_small_clip(), Path(d) / "s.glb")
            SEEDS["glb"] = (Path(d) / "s.glb").read_bytes()
            js, b = glb_parts(SEEDS["glb"])
            SEEDS["json"] = js
            SEEDS["bin"] = b
    return SEEDS


def _read_or_format_error(data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            read_bytes(data)
        except FormatError as exc:
            assert "internal error" not in str(exc), str(exc)


@settings(
    max_examples=int(os.environ.get("QUATRIG_FUZZ", 250)), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    edits=st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(0, 255)), min_size=1, max_size=8),
    cut=st.none() | st.integers(0, 1 << 20),
)
def test_fuzz_bytes(edits, cut):
    data = bytearray(_seed_files()["glb"])
    for pos, val in edits:
        data[pos % len(data)] = val
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    _read_or_format_error(bytes(data))


_values = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.integers(-(2**40), 2**40),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=4),
                    st.lists(st.integers(-2, 40), max_size=5),
                    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))  # fmt: skip


def _paths(obj, prefix=()):
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, prefix + (i,))
    return out


@settings(
    max_examples=int(os.environ.get("QUATRIG_FUZZ", 300)), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(picks=st.lists(st.tuples(st.integers(0, 10**6), _values, st.booleans()), min_size=1, max_size=4))
def test_fuzz_json(picks):
    seeds = _seed_files()
    js = copy.deepcopy(seeds["json"])
    for pick, value, delete in picks:
        paths = _paths(js)[1:]
        if not paths:
            break
        path = paths[pick % len(paths)]
        parent = js
        for k in path[:-1]:
            parent = parent[k]
        if delete and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = value
    try:
        text = json.dumps(js).encode()
    except (ValueError, TypeError):
        return
    _read_or_format_error(make_glb_raw(text, seeds["bin"]))


def make_glb_raw(text: bytes, bin_chunk: bytes) -> bytes:
    from quatrig.io.gltf._container import pack_glb

    return pack_glb(text, bin_chunk)


# ----------------------------------------------------------------------------- many objects
def test_long_node_chain_loads_in_linear_work():
    """20,000 nodes in one chain: each top-level array is checked once (it was once per lookup: quadratic)."""
    from quatrig.io.gltf._document import Document
    from quatrig.io.gltf.reader import _Reader

    n = 20_000
    nodes = [{"name": f"j{i}", "translation": [0, 0.01, 0], **({"children": [i + 1]} if i + 1 < n else {})}
             for i in range(n)]  # fmt: skip
    js = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": nodes}
    doc = Document(js, None, None, "chain.gltf")
    clip = _Reader(doc, {}).run()
    assert len(clip.skeleton) == n
    assert doc.array_checks <= 8  # nodes, scenes, skins, animations, meshes, … once each
    assert np.allclose(clip.skeleton.fk().positions[-1], [0, 0.01 * n, 0])


# ----------------------------------------------------------------------------- allocation bounds
def _implicit_position(small_files, count, gl_type="VEC3", sparse=False):
    def fn(js, b):
        prim = js["meshes"][0]["primitives"][0]
        ai = len(js["accessors"])
        js["accessors"].append({"componentType": 5126, "count": count, "type": gl_type})
        for k in ("NORMAL", "JOINTS_0", "WEIGHTS_0"):
            del prim["attributes"][k]
        del prim["indices"]
        prim["attributes"]["POSITION"] = ai
        if sparse:
            js["accessors"][ai]["sparse"] = {"count": 1, "indices": {"bufferView": 0, "componentType": 5121},
                                             "values": {"bufferView": 0}}  # fmt: skip
        fn.ai = ai

    data, _ = _mutate(small_files, fn)
    return data, fn.ai


@pytest.mark.parametrize(("count", "gl_type"), [(4_000_000, "MAT4"), (4_000_000, "VEC3"), (10**9, "VEC3")])
def test_tiny_file_cannot_force_a_large_allocation(small_files, count, gl_type):
    """A 1 kB file with a bufferView-less accessor of millions of elements: refused or a zero-cost view."""
    data, ai = _implicit_position(small_files, count, gl_type)
    assert len(data) < 20_000
    assert peak_bytes(lambda: read_bytes(data)) < 8 << 20
    if gl_type == "MAT4":
        expect(data, pointer=f"/accessors/{ai}/type", match="POSITION must be a VEC3")
    elif count * 3 * 8 > 64 << 20:
        expect(data, pointer=f"/accessors/{ai}", match="refusing")


def test_bufferview_less_accessor_is_a_zero_view(small_files):
    data, _ = _implicit_position(small_files, 2_000_000)  # 48 MB as float64, not allocated
    peak = []
    clip = []
    peak.append(peak_bytes(lambda: clip.append(read_bytes(data))))
    assert peak[0] < 8 << 20
    pos = clip[0].metadata["gltf"]["meshes"][0]["primitives"][0]["positions"]
    assert pos.shape == (2_000_000, 3) and not pos.any() and not pos.flags.writeable


def test_aliasing_accessors_cannot_multiply_a_file(small_files):
    """1000 accessors over the same 1 MB: each would be materialized (3 GB in all); the total is bounded."""
    js, b = glb_parts((small_files / "s.glb").read_bytes())
    start = len(b)
    b = b + bytes(1 << 20)
    js["buffers"][0]["byteLength"] = len(b)
    js["bufferViews"].append({"buffer": 0, "byteOffset": start, "byteLength": 1 << 20})
    bv = len(js["bufferViews"]) - 1
    prims = []
    for _ in range(1000):
        js["accessors"].append({"bufferView": bv, "componentType": 5126, "count": (1 << 20) // 12, "type": "VEC3"})
        prims.append({"attributes": {"POSITION": len(js["accessors"]) - 1}})
    js["meshes"].append({"primitives": prims})
    js["nodes"].append({"mesh": len(js["meshes"]) - 1})
    js["scenes"][0]["nodes"].append(len(js["nodes"]) - 1)
    data = make_glb(js, b)
    assert peak_bytes(lambda: read_bytes(data)) < 200 << 20
    expect(data, match="refusing to allocate")


# ----------------------------------------------------------------------------- attribute component types
@pytest.mark.parametrize(
    ("key", "change", "ok"),
    [
        ("JOINTS_0", {"componentType": 5126}, False),  # float joints (glTF: unsigned byte/short only)
        ("JOINTS_0", {"normalized": True}, False),
        ("JOINTS_0", {"componentType": 5122}, False),  # signed short
        ("WEIGHTS_0", {"componentType": 5121}, False),  # unsigned byte, not normalized
        ("WEIGHTS_0", {"componentType": 5121, "normalized": True}, True),
        ("WEIGHTS_0", {"componentType": 5123, "normalized": True}, True),
    ],
)
def test_joints_and_weights_component_types(small_files, key, change, ok):
    """Checked before reading, with the accessor's componentType pointer (float joints were an internal error)."""

    def fn(js, b):
        ai = js["meshes"][0]["primitives"][0]["attributes"][key]
        js["accessors"][ai].update(change)  # smaller components: the same count still fits in its bufferView
        fn.ai = ai

    data, _ = _mutate(small_files, fn)
    if ok:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            clip = read_bytes(data)
        w = clip.metadata["gltf"]["meshes"][0]["primitives"][0]["weights"]
        assert w.dtype == np.float64 and w.min() >= 0 and w.max() <= 1
    else:
        err = expect(data, pointer=f"/accessors/{fn.ai}/componentType", match=f"{key} must be")
        assert "internal error" not in str(err)


def test_mesh_name_must_be_a_string(small_files):
    data, _ = _mutate(small_files, lambda js, b: js["meshes"][0].update(name=7))
    expect(data, pointer="/meshes/0/name", match="expected a str")
