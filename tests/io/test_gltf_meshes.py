"""glTF meshes ↔ clip.meshes: what is read (skins, influence sets, UVs, materials, textures, rigid props)
and what the writer keeps (a read → write → read round trip), validator-clean."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import quatrig
from quatrig import FrameClip, Skeleton, quat
from quatrig.io.gltf import write
from quatrig.mesh import Material, SkinnedMesh, limb
from support import CORPUS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "mesh"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from oracle import GltfFile  # noqa: E402


def _corpus(name):
    p = CORPUS / "gltf" / name
    if not p.is_file():
        pytest.skip(f"corpus file {p} not found")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return p, quatrig.load(p, animation="all")


def test_cesium_man_and_fox_are_read_with_textures():
    p, clips = _corpus("CesiumMan.glb")
    m = clips[0].meshes[0]
    assert (m.name, m.node, m.primitive, m.n_vertices, m.n_influences) == ("Cesium_Man", 2, 0, 3273, 4)
    assert m.uvs.shape == (3273, 2) and 0 <= m.uvs.min() and m.uvs.max() <= 1
    tex = m.material.texture
    assert tex.shape == (1024, 1024, 4) and tex.dtype == np.uint8 and tex[..., :3].std() > 10
    assert m.material.name == "Cesium_Man-effect" and m.material.alpha_mode == "OPAQUE"
    assert m.inverse_bind.shape == (len(clips[0].skeleton), 4, 4)
    p, clips = _corpus("Fox.glb")
    assert [c.name for c in clips] == ["Survey", "Walk", "Run"]
    assert all(c.meshes and c.meshes[0] is clips[0].meshes[0] for c in clips)  # read once, shared
    assert clips[0].meshes[0].material.texture.shape[2] == 4
    _, clips = _corpus("RiggedSimple.glb")
    assert np.allclose(clips[0].meshes[0].material.base_color, [0.279, 0.64, 0.2114, 1.0], atol=1e-3)


def _textured_limb(k=2):
    sk, m = limb(sides=8, rings=5)
    rng = np.random.default_rng(4)
    uvs = rng.random((m.n_vertices, 2))
    tex = rng.integers(0, 256, size=(4, 8, 4), dtype=np.uint8)
    mat = Material(base_color=(0.5, 0.25, 1.0, 0.75), texture=tex, alpha_mode="MASK", alpha_cutoff=0.3,
                   double_sided=True, name="skin")  # fmt: skip
    if k > 2:  # k influences, the first two real, the rest tiny weights on other joints
        joints = np.concatenate([m.joints, rng.integers(0, 2, size=(m.n_vertices, k - 2))], axis=1)
        weights = np.concatenate([m.weights, 1e-3 * rng.random((m.n_vertices, k - 2))], axis=1)
        m = m.replace(joints=joints, weights=weights)
    return sk, m.replace(uvs=uvs, material=mat, name="arm")


def _clip(sk, m):
    rot = np.tile(sk.rest_rotations, (6, 1, 1))
    rot[:, 1] = quat.from_axis_angle([1, 0.3, 0], np.linspace(0, 2, 6))
    return FrameClip(sk, rot, fps=5, name="bend", meshes=[m])


@pytest.mark.parametrize("k", [2, 8])
def test_round_trip_keeps_meshes_uvs_textures_materials(tmp_path, k):
    sk, m = _textured_limb(k)
    clip = _clip(sk, m)
    report = write(clip, tmp_path / "arm.glb")
    assert report.n_vertices == m.n_vertices
    js = GltfFile(tmp_path / "arm.glb").js
    attrs = js["meshes"][0]["primitives"][0]["attributes"]
    assert sorted(attrs) == sorted(["POSITION", "NORMAL", "TEXCOORD_0"] + [f"{a}_{n}" for n in range((k + 3) // 4)
                                                                           for a in ("JOINTS", "WEIGHTS")])  # fmt: skip
    assert js["images"][0]["mimeType"] == "image/png"
    back = quatrig.load(tmp_path / "arm.glb")
    (b,) = back.meshes
    assert b.name == "arm" and b.n_influences == 4 * ((k + 3) // 4)
    assert np.allclose(b.positions, m.positions, atol=1e-6) and np.allclose(b.uvs, m.uvs, atol=1e-7)
    assert np.array_equal(b.material.texture, m.material.texture)
    mat = b.material
    assert (mat.alpha_mode, mat.double_sided, mat.name) == ("MASK", True, "skin")
    assert mat.alpha_cutoff == pytest.approx(0.3) and np.allclose(mat.base_color, m.material.base_color)
    t = back.frame_times
    for method in ("lbs", "dqs"):
        assert np.allclose(b.deform(back.fk(t), method), m.deform(clip.fk(t), method), atol=1e-5)
    _validate_or_skip([tmp_path / "arm.glb"])


def _validate_or_skip(paths):
    from test_gltf_validator import validate

    reports = validate(paths)
    for f, r in reports.items():
        bad = [(x["code"], x["pointer"]) for x in r["messages"] if x["severity"] in ("error", "warning")]
        assert not bad, (f, bad)


def test_clip_without_meshes_gets_the_generated_body(tmp_path):
    sk, m = limb()
    write(FrameClip(sk, np.tile(sk.rest_rotations, (2, 1, 1)), name="x"), tmp_path / "b.glb")
    (b,) = quatrig.load(tmp_path / "b.glb").meshes
    assert b.name == "x_body" and b.material.name == "body"
    write(FrameClip(sk, np.tile(sk.rest_rotations, (2, 1, 1)), name="x", meshes=[m]), tmp_path / "n.glb", mesh=False)
    assert quatrig.load(tmp_path / "n.glb").meshes == ()


def _add_prop(js, parent_node: int, matrix=None):
    """An unskinned mesh (the skinned primitive's POSITION and indices) as a child of node parent_node."""
    prim = js["meshes"][0]["primitives"][0]
    js["meshes"].append({"name": "prop", "primitives": [{"attributes": {"POSITION": prim["attributes"]["POSITION"]},
                                                          "indices": prim["indices"]}]})  # fmt: skip
    node = {"name": "sword", "mesh": len(js["meshes"]) - 1, "translation": [0.1, 0.2, 0.0],
            "rotation": [0, 0, 0.6, 0.8], "scale": [2.0, 1.0, 0.5]}  # fmt: skip
    if matrix is not None:
        node = {"name": "sword", "mesh": len(js["meshes"]) - 1, "matrix": matrix}
    js["nodes"].append(node)
    js["nodes"][parent_node].setdefault("children", []).append(len(js["nodes"]) - 1)
    return len(js["nodes"]) - 1


def test_rigid_props_are_bound_to_their_joint(tmp_path):
    sk, m = limb(sides=8, rings=5)
    write(_clip(sk, m), tmp_path / "a.gltf")
    js = json.loads((tmp_path / "a.gltf").read_text())
    prop = _add_prop(js, parent_node=1)  # under 'lower'
    (tmp_path / "p.gltf").write_text(json.dumps(js))
    clip = quatrig.load(tmp_path / "p.gltf")
    assert len(clip.meshes) == 2
    pm = clip.meshes[1]
    assert pm.name == "sword" and pm.node == prop and pm.n_influences == 1
    assert np.all(pm.joints == clip.skeleton.index("lower"))
    ref = GltfFile(tmp_path / "p.gltf")
    for t in (0.0, 0.5, 1.0):
        g = ref.world_matrices(0, t)[prop]
        want = (g[:3, :3] @ pm.positions.T).T + g[:3, 3]
        assert np.allclose(pm.deform(clip.fk(t)), want, atol=1e-6)
        assert np.allclose(pm.deform(clip.fk(t), "dqs"), want, atol=1e-6)  # non-uniform scale: two-phase DQS
    # written back: the prop is a mesh skinned 100 % to 'lower', it moves the same
    write(clip, tmp_path / "q.glb")
    back = quatrig.load(tmp_path / "q.glb")
    assert len(back.meshes) == 2
    assert np.allclose(back.meshes[1].deform(back.fk(0.5)), pm.deform(clip.fk(0.5)), atol=1e-5)
    _validate_or_skip([tmp_path / "q.glb"])


def test_skin_without_inverse_bind_matrices_uses_identity(tmp_path):
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 0, 0]])
    m = SkinnedMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.zeros((3, 3)), [[0, 1, 2]], [[0], [1], [1]], np.ones((3, 1)))
    write(FrameClip(sk, np.tile(sk.rest_rotations, (2, 1, 1)), meshes=[m]), tmp_path / "a.gltf")
    js = json.loads((tmp_path / "a.gltf").read_text())
    del js["skins"][0]["inverseBindMatrices"]
    (tmp_path / "b.gltf").write_text(json.dumps(js))
    (b,) = quatrig.load(tmp_path / "b.gltf").meshes
    assert np.allclose(b.inverse_bind, np.eye(4))


def test_strips_fans_points_and_static_meshes(tmp_path):
    sk, m = limb(sides=8, rings=5)
    write(_clip(sk, m), tmp_path / "a.gltf")
    js = json.loads((tmp_path / "a.gltf").read_text())
    prim = js["meshes"][0]["primitives"][0]
    for mode in (5, 6, 0):
        js["meshes"][0]["primitives"].append({**prim, "mode": mode})
    # a static mesh under no joint: skipped with a warning
    js["meshes"].append({"name": "floor", "primitives": [{"attributes": {"POSITION": prim["attributes"]["POSITION"]}}]})
    js["nodes"].append({"name": "floor", "mesh": len(js["meshes"]) - 1})
    js["scenes"][0]["nodes"].append(len(js["nodes"]) - 1)
    (tmp_path / "b.gltf").write_text(json.dumps(js))
    with pytest.warns(UserWarning) as record:
        clip = quatrig.load(tmp_path / "b.gltf")
    messages = " ".join(str(w.message) for w in record)
    assert "attached to no joint" in messages and "mode 0" in messages
    tri, strip, fan = clip.meshes
    assert [x.primitive for x in clip.meshes] == [0, 1, 2]
    n = len(tri.indices.reshape(-1))
    flat = tri.indices.reshape(-1)
    assert strip.n_triangles == n - 2 and fan.n_triangles == n - 2
    # strip: triangle k is (k, k+1, k+2), every odd one flipped to keep the winding; fan: (0, k, k+1)
    assert (
        strip.indices[0].tolist() == flat[[0, 1, 2]].tolist() and strip.indices[1].tolist() == flat[[2, 1, 3]].tolist()
    )
    assert fan.indices[1].tolist() == flat[[0, 2, 3]].tolist()


def test_written_scale_scales_meshes_and_inverse_binds(tmp_path):
    sk, m = _textured_limb()
    clip = _clip(sk, m)
    write(clip, tmp_path / "x2.glb", scale=2.0)
    back = quatrig.load(tmp_path / "x2.glb")
    t = [0.1, 0.7]
    for method in ("lbs", "dqs"):
        assert np.allclose(back.meshes[0].deform(back.fk(t), method), 2 * m.deform(clip.fk(t), method), atol=1e-5)
