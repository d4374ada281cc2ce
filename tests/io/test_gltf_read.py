"""Reading glTF: the Khronos samples against an independent node-graph evaluator, and hand-built files.

The oracle here shares no code with quatrig.io.gltf: pygltflib reads the document,
numpy reads the accessors, scipy's Rotation/Slerp interpolates, and 4×4 matrices
(T·R·S, or the node's matrix) are multiplied down the node tree.
"""

from __future__ import annotations

import base64
import json
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import quatrig
from quatrig import FormatError, QuatrigError
from support import corpus_files

pygltflib = pytest.importorskip("pygltflib")

# ----------------------------------------------------------------------------- the oracle
_DT = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_N = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class Oracle:
    """Evaluates node world matrices of a glTF file at times, straight from the spec."""

    def __init__(self, path) -> None:
        g = pygltflib.GLTF2().load(str(path))
        self.g = g
        self.blobs = [g.binary_blob() if b.uri is None else base64.b64decode(b.uri.split(",", 1)[1]) for b in g.buffers]
        n = len(g.nodes)
        self.parent = [-1] * n
        for i, node in enumerate(g.nodes):
            for c in node.children or []:
                self.parent[c] = i

    def acc(self, i):
        a = self.g.accessors[i]
        bv = self.g.bufferViews[a.bufferView]
        k = _N[a.type]
        dt = np.dtype(_DT[a.componentType])
        stride = bv.byteStride or k * dt.itemsize
        start = (bv.byteOffset or 0) + (a.byteOffset or 0)
        raw = np.frombuffer(
            self.blobs[bv.buffer], np.uint8, count=stride * (a.count - 1) + k * dt.itemsize, offset=start
        )
        out = np.lib.stride_tricks.as_strided(raw, (a.count, k * dt.itemsize), (stride, 1)).copy()
        return out.view(dt).reshape(a.count, k).astype(np.float64)

    def local_matrices(self, anim_index, t):
        """(N, 4, 4) local matrices of every node at time t."""
        trs = []
        for node in self.g.nodes:
            if node.matrix:
                trs.append(["M", np.array(node.matrix).reshape(4, 4).T])
            else:
                trs.append([np.array(node.translation or [0, 0, 0], float),
                            np.array(node.rotation or [0, 0, 0, 1], float),
                            np.array(node.scale or [1, 1, 1], float)])  # fmt: skip
        if anim_index is not None:
            anim = self.g.animations[anim_index]
            for ch in anim.channels:
                if ch.target.path not in ("translation", "rotation", "scale"):
                    continue
                s = anim.samplers[ch.sampler]
                times = self.acc(s.input)[:, 0]
                vals = self.acc(s.output)
                if s.interpolation == "CUBICSPLINE":
                    vals = vals.reshape(len(times), 3, -1)
                v = self.sample(times, vals, s.interpolation, ch.target.path == "rotation", t)
                slot = {"translation": 0, "rotation": 1, "scale": 2}[ch.target.path]
                trs[ch.target.node][slot] = v
        mats = []
        for item in trs:
            if isinstance(item[0], str):
                mats.append(item[1])
                continue
            tr, q, sc = item
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix() * sc
            m[:3, 3] = tr
            mats.append(m)
        return mats

    @staticmethod
    def sample(times, vals, interp, is_rot, t):
        if t <= times[0]:
            return vals[0, 1] if interp == "CUBICSPLINE" else vals[0]
        if t >= times[-1]:
            return vals[-1, 1] if interp == "CUBICSPLINE" else vals[-1]
        k = int(np.searchsorted(times, t, side="right") - 1)
        t0, t1 = times[k], times[k + 1]
        u = (t - t0) / (t1 - t0)
        if interp == "STEP":
            return vals[k]
        if interp == "CUBICSPLINE":
            d = t1 - t0
            p = ((2 * u**3 - 3 * u**2 + 1) * vals[k, 1] + d * (u**3 - 2 * u**2 + u) * vals[k, 2]
                 + (-2 * u**3 + 3 * u**2) * vals[k + 1, 1] + d * (u**3 - u**2) * vals[k + 1, 0])  # fmt: skip
            return p / np.linalg.norm(p) if is_rot else p
        if is_rot:
            return Slerp([0, 1], Rotation.from_quat(vals[k : k + 2]))([u]).as_quat()[0]
        return (1 - u) * vals[k] + u * vals[k + 1]

    def world_positions(self, anim_index, t, nodes):
        loc = self.local_matrices(anim_index, t)
        world = {}

        def w(i):
            if i not in world:
                p = self.parent[i]
                world[i] = loc[i] if p < 0 else w(p) @ loc[i]
            return world[i]

        return np.array([w(i)[:3, 3] for i in nodes])


def _sample_times(clip, n=9):
    return np.concatenate([np.linspace(clip.start - 0.1, clip.end + 0.1, n), clip.frame_times[:5] + 1e-3])


GLTF_CORPUS = corpus_files("gltf", "*.gl*")


@pytest.mark.parametrize("path", GLTF_CORPUS, ids=[p.name for p in GLTF_CORPUS])
def test_corpus_world_positions_match_node_graph(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clips = quatrig.load(path, animation="all")
    oracle = Oracle(path)
    sk = clips[0].skeleton
    nodes = clips[0].metadata["gltf"]["nodes"]
    assert len(nodes) == len(sk)
    for clip in clips:
        a = clip.metadata["gltf"]["animation"]
        times = _sample_times(clip)
        ours = clip.world_positions(times)
        truth = np.array([oracle.world_positions(a, t, nodes) for t in times])
        extent = max(np.ptp(truth.reshape(-1, 3), axis=0).max(), 1e-9)
        assert np.abs(ours - truth).max() <= 1e-5 * extent, (clip.name, np.abs(ours - truth).max(), extent)


def test_corpus_files_present_and_all_load(corpus_dir):
    names = {p.name for p in GLTF_CORPUS}
    for n in ("RiggedSimple.glb", "RiggedFigure.glb", "CesiumMan.glb", "Fox.glb", "SimpleSkin.gltf",
              "AnimatedTriangle.gltf"):  # fmt: skip
        assert n in names


def test_fox_three_named_clips_and_selection(corpus_dir):
    fox = corpus_dir / "gltf" / "Fox.glb"
    clips = quatrig.load(fox, animation="all")
    assert [c.name for c in clips] == ["Survey", "Walk", "Run"]
    assert quatrig.load(fox).name == "Survey"
    walk = quatrig.load(fox, animation="Walk")
    assert walk.name == "Walk" and walk.metadata["gltf"]["animation"] == 1
    assert quatrig.load(fox, animation=2).name == "Run"
    assert quatrig.load(fox, animation=-1).name == "Run"
    with pytest.raises(QuatrigError, match="Survey, Walk, Run"):
        quatrig.load(fox, animation="Dance")
    with pytest.raises(QuatrigError, match="outside"):
        quatrig.load(fox, animation=7)
    assert abs(walk.duration - 0.7083) < 1e-3


def test_fox_skeleton_is_skin_joints_named_by_nodes(corpus_dir):
    clip = quatrig.load(corpus_dir / "gltf" / "Fox.glb", animation="Walk")
    g = pygltflib.GLTF2().load(str(corpus_dir / "gltf" / "Fox.glb"))
    sk = clip.skeleton
    skin_nodes = g.skins[0].joints
    meta = clip.metadata["gltf"]
    assert sorted(meta["nodes"]) == sorted(skin_nodes)
    for j, node in enumerate(meta["nodes"]):
        assert sk.names[j] == g.nodes[node].name
    # skin order → skeleton index mapping
    assert [meta["nodes"][k] for k in meta["skins"][0]["joints"]] == skin_nodes
    mesh = meta["meshes"][0]
    prim = mesh["primitives"][0]
    assert prim["positions"].shape[0] == prim["joints"].shape[0] == prim["weights"].shape[0]
    assert prim["joints"].max() < len(sk)
    assert np.allclose(prim["weights"].sum(1), 1, atol=1e-3)
    assert meta["skins"][0]["inverse_bind_matrices"].shape == (24, 4, 4)


def test_keys_not_starting_at_zero_are_kept(corpus_dir):
    clip = quatrig.load(corpus_dir / "gltf" / "RiggedSimple.glb")
    assert abs(clip.start - 0.0417) < 1e-3 and abs(clip.end - 2.0833) < 1e-3


def test_z_up_parent_is_part_of_world_positions(corpus_dir):
    # RiggedSimple: Z_UP (matrix) → Armature (matrix) → Bone: the bone chain must point along world +Y
    clip = quatrig.load(corpus_dir / "gltf" / "RiggedSimple.glb")
    p = clip.skeleton.world_positions()
    d = p[1] - p[0]
    assert abs(d[1]) > 0.9 * np.linalg.norm(d)


def test_scale_channels_kept_in_metadata(corpus_dir):
    clip = quatrig.load(corpus_dir / "gltf" / "CesiumMan.glb")
    st = clip.metadata["gltf"]["scale_tracks"]
    assert len(st) == 19
    one = next(iter(st.values()))
    assert one["values"].shape[1] == 3 and np.allclose(one["values"], 1, atol=1e-5)


def test_animated_triangle_node_animation_without_skin(corpus_dir):
    clip = quatrig.load(corpus_dir / "gltf" / "AnimatedTriangle.gltf")
    assert clip.skeleton.names == ("node0",)
    # a quarter turn about z at t = 0.25 (keys 0, .25, .5, .75, 1 s with hemisphere flips)
    r = clip.sample(0.25).rotations[0]
    assert np.allclose(np.abs(r), [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-6)
    # halfway between 0.25 and 0.5: 135° about z, on the short arc
    r = clip.sample(0.375).rotations[0]
    assert abs(abs(r[3]) - np.sin(np.radians(135) / 2)) < 1e-6


def test_simple_skin_quaternions_renormalized(corpus_dir):
    clip = quatrig.load(corpus_dir / "gltf" / "SimpleSkin.gltf")
    for tr in clip.rotation_tracks.values():
        assert np.allclose(np.linalg.norm(tr.values, axis=1), 1, atol=1e-12)
    assert clip.skeleton.names == ("node1", "node2")


# ----------------------------------------------------------------------------- hand-built files
def build(nodes, *, arrays=(), skins=None, animations=None, meshes=None, scenes=None, extra=None) -> bytes:
    """A .gltf (JSON, one base64 buffer) from nodes and numpy arrays (each becomes one float accessor)."""
    blob = bytearray()
    views, accessors = [], []
    for arr, gl_type in arrays:
        arr = np.ascontiguousarray(arr)
        data = arr.tobytes()
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        ctype = {np.dtype("float32"): 5126, np.dtype("uint16"): 5123, np.dtype("uint8"): 5121}[arr.dtype]
        acc = {"bufferView": len(views) - 1, "componentType": ctype, "count": len(arr), "type": gl_type}
        if gl_type == "SCALAR" and ctype == 5126:
            acc["min"], acc["max"] = [float(arr.min())], [float(arr.max())]
        accessors.append(acc)
        blob.extend(data)
        blob.extend(b"\0" * (-len(blob) % 4))
    doc = {"asset": {"version": "2.0"}, "nodes": nodes}
    if arrays:
        doc["buffers"] = [
            {
                "byteLength": len(blob),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode(),
            }
        ]
        doc["bufferViews"], doc["accessors"] = views, accessors  # fmt: skip
    for key, val in (("skins", skins), ("animations", animations), ("meshes", meshes), ("scenes", scenes)):
        if val is not None:
            doc[key] = val
    doc.update(extra or {})
    return json.dumps(doc).encode()


def _load(tmp_path, data, name="t.gltf", **opts):
    p = tmp_path / name
    p.write_bytes(data)
    return quatrig.load(p, **opts), p


def _check_against_oracle(clip, path, times):
    oracle = Oracle(path)
    nodes = clip.metadata["gltf"]["nodes"]
    a = clip.metadata["gltf"]["animation"]
    truth = np.array([oracle.world_positions(a, t, nodes) for t in times])
    assert np.allclose(clip.world_positions(times), truth, atol=1e-6)


def test_skin_order_not_topological_is_reordered_with_mapping(tmp_path):
    nodes = [{"name": "hand", "translation": [0, 1, 0]}, {"name": "arm", "children": [0], "translation": [1, 0, 0]},
             {"name": "root", "children": [1]}]  # fmt: skip
    data = build(nodes, skins=[{"joints": [0, 1, 2]}])
    clip, p = _load(tmp_path, data)
    sk = clip.skeleton
    assert sk.names == ("root", "arm", "hand")
    assert clip.metadata["gltf"]["skins"][0]["joints"] == [2, 1, 0]  # skin joint k → skeleton index
    assert clip.metadata["gltf"]["nodes"] == [2, 1, 0]
    assert np.allclose(sk.world_positions(), [[0, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_unnamed_nodes_and_duplicate_names(tmp_path):
    nodes = [{"children": [1, 2]}, {"name": "a"}, {"name": "a", "translation": [0, 1, 0]}]
    clip, _ = _load(tmp_path, build(nodes, skins=[{"joints": [0, 1, 2]}]))
    assert clip.skeleton.names == ("node0", "a", "a_node2")


def test_non_joint_ancestors_folded_and_animated_ones_kept(tmp_path):
    t = np.array([0.0, 0.5, 1.0], np.float32)
    q = Rotation.from_euler("z", [[0], [60], [120]], degrees=True).as_quat().astype(np.float32)
    mv = np.array([[0, 0, 0], [2, 0, 0], [4, 0, 0]], np.float32)
    zup = [1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1]  # Z-up → Y-up, column-major
    nodes = [
        {"name": "Z_UP", "matrix": zup, "children": [1]},
        {"name": "mover", "children": [2]},
        {"name": "scaled", "scale": [2, 2, 2], "translation": [0, 0, 1], "children": [3]},
        {"name": "j0", "translation": [0, 1, 0], "rotation": [0, 0, 0.3826834, 0.9238795], "children": [4]},
        {"name": "between", "translation": [0.5, 0, 0], "rotation": [0.3826834, 0, 0, 0.9238795], "children": [5]},
        {"name": "j1", "translation": [0, 1, 0]},
    ]
    anim = [{"name": "go", "samplers": [{"input": 0, "output": 1}, {"input": 0, "output": 2, "interpolation": "STEP"}],
             "channels": [{"sampler": 0, "target": {"node": 3, "path": "rotation"}},
                          {"sampler": 1, "target": {"node": 1, "path": "translation"}}]}]  # fmt: skip
    data = build(nodes, arrays=[(t, "SCALAR"), (q, "VEC4"), (mv, "VEC3")], skins=[{"joints": [3, 5]}],
                 animations=anim)  # fmt: skip
    clip, p = _load(tmp_path, data)
    assert set(clip.skeleton.names) == {"j0", "j1", "mover"}  # the animated ancestor became a joint
    _check_against_oracle(clip, p, np.linspace(-0.2, 1.2, 15))


def test_cubicspline_and_step_samplers(tmp_path):
    t = np.array([0.0, 1.0, 3.0], np.float32)
    rots = Rotation.from_euler("x", [[0], [90], [30]], degrees=True).as_quat()
    tang = np.array([[0.1, 0.3, 0.0, 0.0], [0.2, -0.1, 0.1, 0.0], [0.0, 0.2, 0.0, 0.1]])
    rot_out = np.stack([tang, rots, -tang], 1).reshape(-1, 4).astype(np.float32)
    tr = np.array([[0, 0, 0], [1, 2, 0], [0, 1, 3]], float)
    ttan = np.array([[1, 0, 0], [0, -1, 2], [0.5, 0.5, 0.5]], float)
    tr_out = np.stack([ttan, tr, ttan * 2], 1).reshape(-1, 3).astype(np.float32)
    nodes = [{"name": "r", "children": [1]}, {"name": "c", "translation": [0, 1, 0]}]
    anim = [{"samplers": [{"input": 0, "output": 1, "interpolation": "CUBICSPLINE"},
                          {"input": 0, "output": 2, "interpolation": "CUBICSPLINE"}],
             "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}},
                          {"sampler": 1, "target": {"node": 1, "path": "translation"}}]}]  # fmt: skip
    data = build(nodes, arrays=[(t, "SCALAR"), (rot_out, "VEC4"), (tr_out, "VEC3")], skins=[{"joints": [0, 1]}],
                 animations=anim)  # fmt: skip
    clip, p = _load(tmp_path, data)
    assert clip.rotation_tracks[0].interpolation.name == "cubic"
    assert clip.rotation_tracks[0].tangents.shape == (3, 2, 4)
    _check_against_oracle(clip, p, np.linspace(0, 3, 31))


def test_morph_targets_warn_and_are_ignored(tmp_path):
    t = np.array([0.0, 1.0], np.float32)
    w = np.array([0.0, 1.0], np.float32)
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    nodes = [{"name": "m", "mesh": 0}]
    meshes = [{"primitives": [{"attributes": {"POSITION": 2}, "targets": [{"POSITION": 2}]}], "weights": [0]}]
    anim = [
        {
            "samplers": [{"input": 0, "output": 1}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
        }
    ]
    data = build(nodes, arrays=[(t, "SCALAR"), (w, "SCALAR"), (pos, "VEC3")], meshes=meshes, animations=anim)
    with pytest.warns(UserWarning, match="morph"):
        clip, _ = _load(tmp_path, data)
    assert clip.n_keys == 0
    assert clip.metadata["gltf"]["ignored_channels"]


def test_nonunit_scale_animation_warns(tmp_path):
    t = np.array([0.0, 1.0], np.float32)
    s = np.array([[1, 1, 1], [2, 2, 2]], np.float32)
    anim = [
        {"samplers": [{"input": 0, "output": 1}], "channels": [{"sampler": 0, "target": {"node": 0, "path": "scale"}}]}
    ]
    data = build([{"name": "a"}], arrays=[(t, "SCALAR"), (s, "VEC3")], animations=anim)
    with pytest.warns(UserWarning, match="scale animation"):
        clip, _ = _load(tmp_path, data)
    assert "a" in clip.metadata["gltf"]["scale_tracks"]


def test_static_uniform_scale_folded_exactly(tmp_path):
    nodes = [{"name": "root", "scale": [3, 3, 3], "children": [1]}, {"name": "a", "translation": [1, 0, 0],
                                                                     "children": [2]},
             {"name": "b", "translation": [0, 1, 0]}]  # fmt: skip
    clip, p = _load(tmp_path, build(nodes, skins=[{"joints": [1, 2]}]))
    assert np.allclose(clip.skeleton.world_positions(), [[3, 0, 0], [3, 3, 0]])


def test_nonuniform_scale_warns(tmp_path):
    nodes = [{"name": "root", "scale": [1, 2, 1], "children": [1]}, {"name": "a", "translation": [1, 0, 0]}]
    with pytest.warns(UserWarning, match="non-uniform"):
        _load(tmp_path, build(nodes, skins=[{"joints": [1]}]))


def test_file_without_animations_gives_rest_clip(tmp_path):
    clip, _ = _load(tmp_path, build([{"name": "a", "translation": [0, 2, 0]}]))
    assert clip.n_keys == 0 and clip.metadata["gltf"]["animations"] == []
    assert np.allclose(clip.world_positions(), [[[0, 2, 0]]])
    assert len(quatrig.load(tmp_path / "t.gltf", animation="all")) == 1


def test_unknown_read_option_is_an_error(tmp_path):
    _load(tmp_path, build([{"name": "a"}]))
    with pytest.raises(QuatrigError, match="unknown glTF read option"):
        quatrig.load(tmp_path / "t.gltf", animations="Walk")


def test_external_bin_inside_folder_is_read(tmp_path):
    pos = np.array([0.0, 1.0], np.float32)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "d a.bin").write_bytes(pos.tobytes())
    doc = {
        "asset": {"version": "2.0"},
        "nodes": [{"name": "a"}],
        "buffers": [{"byteLength": 8, "uri": "sub/d%20a.bin"}],
        "bufferViews": [{"buffer": 0, "byteLength": 8}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR"},
            {"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC3", "byteOffset": 0},
        ],
    }
    # the VEC3 accessor needs 12 bytes of an 8-byte view: reading the animation must fail with its pointer
    doc["animations"] = [{"samplers": [{"input": 0, "output": 0}],
                          "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]}]  # fmt: skip
    with pytest.raises(FormatError, match="must be VEC4"):
        _load(tmp_path, json.dumps(doc).encode())
    doc["animations"][0]["samplers"][0]["output"] = 1
    doc["animations"][0]["channels"][0]["target"]["path"] = "translation"
    with pytest.raises(FormatError, match=r"at /accessors/1: accessor needs 12 bytes"):
        _load(tmp_path, json.dumps(doc).encode())
