"""Hostile glTF meshes: every problem with skinned primitives, skins, materials or images is a FormatError
with the JSON pointer of the bad value, and nothing large is allocated for what a header claims."""

from __future__ import annotations

import io
import json
import struct
import warnings

import numpy as np
import pytest

from quatrig import FormatError, FrameClip
from quatrig.io.gltf import write
from quatrig.io.gltf._container import pack_glb
from quatrig.io.gltf.reader import read_bytes
from quatrig.mesh import Material, limb
from support import peak_bytes


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A small GLB with a textured two-joint skinned limb (JOINTS_0 … JOINTS_1: 8 influences)."""
    sk, m = limb(sides=6, rings=4)
    rng = np.random.default_rng(0)
    m = m.replace(joints=np.concatenate([m.joints, np.zeros((m.n_vertices, 6), int)], axis=1),
                  weights=np.concatenate([m.weights, np.zeros((m.n_vertices, 6))], axis=1),
                  uvs=rng.random((m.n_vertices, 2)),
                  material=Material(texture=rng.integers(0, 255, (4, 4, 4), dtype=np.uint8)))  # fmt: skip
    d = tmp_path_factory.mktemp("hm")
    write(FrameClip(sk, np.tile(sk.rest_rotations, (3, 1, 1)), meshes=[m]), d / "m.glb")
    return (d / "m.glb").read_bytes()


def parts(data):
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20 : 20 + n]), bytearray(data[20 + n + 8 :])


def mutate(data, fn):
    js, b = parts(data)
    fn(js, b)
    return pack_glb(json.dumps(js).encode(), bytes(b))


def expect(data, pointer=None, match=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(FormatError) as info:
            read_bytes(data)
    if pointer is not None:
        assert info.value.pointer == pointer, str(info.value)
    if match is not None:
        assert match in str(info.value), str(info.value)
    return info.value


def attr(js, key):
    return js["meshes"][0]["primitives"][0]["attributes"][key]


def offset(js, ai):
    a = js["accessors"][ai]
    return js["bufferViews"][a["bufferView"]].get("byteOffset", 0) + a.get("byteOffset", 0)


PRIM = "/meshes/0/primitives/0"


def test_the_base_file_reads(base):
    from quatrig.io.gltf.reader import read_bytes as rb

    clip = rb(base)
    assert clip.meshes[0].n_influences == 8 and clip.meshes[0].material.texture.shape == (4, 4, 4)


def test_out_of_range_joint_index_in_the_second_set(base):
    def fn(js, b):
        b[offset(js, attr(js, "JOINTS_1"))] = 9  # skin has 2 joints

    expect(mutate(base, fn), pointer=f"{PRIM}/attributes/JOINTS_1", match="JOINTS_1 values must lie in 0..1")


def test_nan_and_negative_weights(base):
    def nan(js, b):
        struct.pack_into("<f", b, offset(js, attr(js, "WEIGHTS_0")), float("nan"))

    js, _ = parts(base)
    expect(mutate(base, nan), pointer=f"/accessors/{attr(js, 'WEIGHTS_0')}", match="NaN")

    def neg(js, b):
        struct.pack_into("<f", b, offset(js, attr(js, "WEIGHTS_1")), -0.5)

    expect(mutate(base, neg), pointer=f"/accessors/{attr(js, 'WEIGHTS_1')}", match="must be ≥ 0")


@pytest.mark.parametrize(
    ("key", "change", "where", "match"),
    [
        ("TEXCOORD_0", {"type": "VEC3"}, "type", "TEXCOORD_0 must be a VEC2"),
        ("JOINTS_1", {"componentType": 5126}, "componentType", "JOINTS_1 must be unsigned byte"),
        ("WEIGHTS_1", {"componentType": 5125}, "componentType", "WEIGHTS_1 must be float"),
        ("WEIGHTS_0", {"type": "SCALAR"}, "type", "WEIGHTS_0 must be a VEC4"),
    ],
)
def test_wrong_accessor_types(base, key, change, where, match):
    js, _ = parts(base)
    ai = attr(js, key)
    expect(mutate(base, lambda js, b: js["accessors"][ai].update(change)), pointer=f"/accessors/{ai}/{where}",
           match=match)  # fmt: skip


def test_wrong_counts_and_unpaired_sets(base):
    js, _ = parts(base)
    ai = attr(js, "NORMAL")
    expect(mutate(base, lambda js, b: js["accessors"][ai].update(count=3)), pointer=f"{PRIM}/attributes/NORMAL",
           match="NORMAL has 3 elements but POSITION has")  # fmt: skip
    expect(mutate(base, lambda js, b: js["meshes"][0]["primitives"][0]["attributes"].pop("JOINTS_1")),
           pointer=f"{PRIM}/attributes", match="must come in pairs")  # fmt: skip

    def renumber(js, b):
        a = js["meshes"][0]["primitives"][0]["attributes"]
        a["JOINTS_2"], a["WEIGHTS_2"] = a.pop("JOINTS_1"), a.pop("WEIGHTS_1")

    expect(mutate(base, renumber), pointer=f"{PRIM}/attributes", match="numbered 0, 1")
    expect(mutate(base, lambda js, b: js["meshes"][0]["primitives"][0].update(mode=9)), pointer=f"{PRIM}/mode")


def test_inverse_bind_matrices(base):
    js, _ = parts(base)
    ai = js["skins"][0]["inverseBindMatrices"]
    expect(mutate(base, lambda js, b: js["accessors"][ai].update(count=1)), pointer=f"/accessors/{ai}",
           match="inverse bind matrices must be ≥ 2 float MAT4")  # fmt: skip
    expect(mutate(base, lambda js, b: js["accessors"][ai].update(type="MAT3")), pointer=f"/accessors/{ai}")
    expect(mutate(base, lambda js, b: js["skins"][0].update(inverseBindMatrices=99)),
           pointer="/skins/0/inverseBindMatrices")  # fmt: skip

    def not_affine(js, b):
        struct.pack_into("<f", b, offset(js, ai) + 3 * 4, 5.0)  # row 3 of column 0

    expect(mutate(base, not_affine), pointer=f"/accessors/{ai}", match="not affine")

    def singular(js, b):
        struct.pack_into("<16f", b, offset(js, ai), *([0.0] * 15 + [1.0]))

    expect(mutate(base, singular), pointer=f"/accessors/{ai}", match="singular")


def test_a_billion_vertex_claim_allocates_nothing(base):
    js, _ = parts(base)

    def claim(js, b):
        for k in js["meshes"][0]["primitives"][0]["attributes"].values():
            js["accessors"][k]["count"] = 10**9

    data = mutate(base, claim)
    assert peak_bytes(lambda: read_bytes(data)) < 8 << 20
    err = str(expect(data))  # the mesh's budget or the bytes there, whichever is checked first
    assert "refusing to allocate" in err or "accessor needs" in err, err

    def implicit(js, b):
        for k in js["meshes"][0]["primitives"][0]["attributes"].values():
            js["accessors"][k]["count"] = 10**9
            js["accessors"][k].pop("bufferView")
            js["accessors"][k].pop("byteOffset", None)

    data = mutate(base, implicit)
    assert peak_bytes(lambda: read_bytes(data)) < 8 << 20
    expect(data, match="refusing")


def test_a_moderate_zero_mesh_is_refused_by_the_budget(base):
    """1.5 M vertices of bufferView-less zeros cost nothing to read but would take ~300 MB as a SkinnedMesh."""

    def implicit(js, b):
        prim = js["meshes"][0]["primitives"][0]
        prim.pop("indices")
        for k in prim["attributes"].values():
            js["accessors"][k]["count"] = 1_500_000
            js["accessors"][k].pop("bufferView")
            js["accessors"][k].pop("byteOffset", None)

    data = mutate(base, implicit)
    assert peak_bytes(lambda: read_bytes(data)) < 64 << 20
    expect(data, pointer=PRIM, match="refusing to allocate")


def _png_header(width, height):
    import zlib

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def _replace_image(js, b, data: bytes):
    b.extend(b"\0" * (-len(b) % 4))
    off = len(b)
    b.extend(data)
    js["bufferViews"].append({"buffer": 0, "byteOffset": off, "byteLength": len(data)})
    js["images"][0]["bufferView"] = len(js["bufferViews"]) - 1
    js["buffers"][0]["byteLength"] = len(b)


def test_hostile_images(base):
    bomb = mutate(base, lambda js, b: _replace_image(js, b, _png_header(60_000, 60_000)))
    assert peak_bytes(lambda: read_bytes(bomb)) < 8 << 20
    expect(bomb, pointer="/images/0", match="more than")
    big = mutate(base, lambda js, b: _replace_image(js, b, _png_header(8000, 8000)))  # 256 MB decoded: over budget
    assert peak_bytes(lambda: read_bytes(big)) < 8 << 20
    expect(big, pointer="/images/0", match="refusing to allocate")
    expect(mutate(base, lambda js, b: _replace_image(js, b, b"not an image at all")), pointer="/images/0",
           match="not a PNG or JPEG")  # fmt: skip
    truncated = _png_header(64, 64)[:40]
    expect(mutate(base, lambda js, b: _replace_image(js, b, truncated)), pointer="/images/0")
    expect(
        mutate(base, lambda js, b: js["images"][0].pop("bufferView")), pointer="/images/0", match="uri or a bufferView"
    )
    expect(mutate(base, lambda js, b: js["images"][0].update(bufferView=None, uri="../../etc/passwd")),
           pointer="/images/0/uri")  # fmt: skip


def test_hostile_materials(base):
    pbr = "/materials/0/pbrMetallicRoughness"
    expect(mutate(base, lambda js, b: js["materials"][0]["pbrMetallicRoughness"].update(baseColorFactor=[2, 0, 0, 1])),
           pointer=f"{pbr}/baseColorFactor")  # fmt: skip
    expect(mutate(base, lambda js, b: js["materials"][0]["pbrMetallicRoughness"].update(baseColorFactor=[1, 0])),
           pointer=f"{pbr}/baseColorFactor")  # fmt: skip
    expect(mutate(base, lambda js, b: js["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"].update(index=7)),
           pointer=f"{pbr}/baseColorTexture/index")  # fmt: skip
    expect(mutate(base, lambda js, b: js["textures"][0].update(source=5)), pointer="/textures/0/source")
    expect(mutate(base, lambda js, b: js["materials"][0].update(alphaMode="CUTOUT")), pointer="/materials/0/alphaMode")
    expect(mutate(base, lambda js, b: js["materials"][0].update(doubleSided="yes")), pointer="/materials/0/doubleSided")
    expect(mutate(base, lambda js, b: js["meshes"][0]["primitives"][0].update(material=3)), pointer=f"{PRIM}/material")


def test_pillow_decodes_what_we_write():
    from PIL import Image

    from quatrig.io.gltf._mesh_out import _png

    img = np.random.default_rng(1).integers(0, 256, (5, 7, 4), dtype=np.uint8)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(_png(img))).convert("RGBA")), img)
