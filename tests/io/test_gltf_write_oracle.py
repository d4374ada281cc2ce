"""What we write, evaluated without quatrig: GLB/JSON parsed with struct + json, the node tree multiplied
out as 4×4 T·R·S matrices, samplers evaluated as the glTF spec says (scipy Slerp for LINEAR rotations,
Hermite for CUBICSPLINE).  Joint world positions must equal the clip's FK × scale, and the skinned body
(Σ w · W · IBM · v) must be the bind mesh at the rest pose."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import quatrig
import quatrig.io.gltf
from quatrig import FrameClip, KeyframeClip, Track
from quatrig.figures import humanoid
from quatrig.quat import from_axis_angle, mul
from support import corpus_files

_DT = {5121: "<u1", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_N = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class Evaluated:
    def __init__(self, path):
        data = path.read_bytes()
        if data[:4] == b"glTF":
            (jlen,) = struct.unpack_from("<I", data, 12)
            self.js = json.loads(data[20 : 20 + jlen])
            (blen,) = struct.unpack_from("<I", data, 20 + jlen)
            self.blob = data[28 + jlen : 28 + jlen + blen]
        else:
            self.js = json.loads(data)
            self.blob = (path.parent / self.js["buffers"][0]["uri"]).read_bytes()
        self.parent = [-1] * len(self.js["nodes"])
        for i, n in enumerate(self.js["nodes"]):
            for c in n.get("children", []):
                self.parent[c] = i

    def acc(self, i):
        a = self.js["accessors"][i]
        bv = self.js["bufferViews"][a["bufferView"]]
        n = _N[a["type"]]
        raw = np.frombuffer(self.blob, _DT[a["componentType"]], a["count"] * n, bv.get("byteOffset", 0))
        return raw.reshape(a["count"], n).astype(np.float64)

    def _value(self, sampler, path, t):
        times = self.acc(sampler["input"])[:, 0]
        vals = self.acc(sampler["output"])
        interp = sampler.get("interpolation", "LINEAR")
        if interp == "CUBICSPLINE":
            vals = vals.reshape(len(times), 3, -1)
            pick = lambda k: vals[k, 1]  # noqa: E731
        else:
            pick = lambda k: vals[k]  # noqa: E731
        if t <= times[0] or len(times) == 1:
            return pick(0)
        if t >= times[-1]:
            return pick(len(times) - 1)
        k = int(np.searchsorted(times, t, side="right") - 1)
        d = times[k + 1] - times[k]
        u = (t - times[k]) / d
        if interp == "STEP":
            return pick(k)
        if interp == "CUBICSPLINE":
            p = ((2 * u**3 - 3 * u**2 + 1) * vals[k, 1] + d * (u**3 - 2 * u**2 + u) * vals[k, 2]
                 + (-2 * u**3 + 3 * u**2) * vals[k + 1, 1] + d * (u**3 - u**2) * vals[k + 1, 0])  # fmt: skip
            return p / np.linalg.norm(p) if path == "rotation" else p
        if path == "rotation":
            return Slerp([0, 1], Rotation.from_quat(vals[k : k + 2]))([u]).as_quat()[0]
        return (1 - u) * vals[k] + u * vals[k + 1]

    def world(self, animation, t):
        """(N, 4, 4) world matrices of every node at time t."""
        trs = [{"translation": np.array(n.get("translation", [0, 0, 0]), float),
                "rotation": np.array(n.get("rotation", [0, 0, 0, 1]), float),
                "scale": np.array(n.get("scale", [1, 1, 1]), float)} for n in self.js["nodes"]]  # fmt: skip
        if animation is not None:
            anim = self.js["animations"][animation]
            for ch in anim["channels"]:
                tgt = ch["target"]
                trs[tgt["node"]][tgt["path"]] = self._value(anim["samplers"][ch["sampler"]], tgt["path"], t)
        local = np.zeros((len(trs), 4, 4))
        for i, x in enumerate(trs):
            local[i, :3, :3] = Rotation.from_quat(x["rotation"]).as_matrix() * x["scale"]
            local[i, :3, 3] = x["translation"]
            local[i, 3, 3] = 1
        world = [None] * len(trs)

        def w(i):
            if world[i] is None:
                world[i] = local[i] if self.parent[i] < 0 else w(self.parent[i]) @ local[i]
            return world[i]

        return np.array([w(i) for i in range(len(trs))])


def _clips():
    sk = humanoid()
    sk = sk.replace(offsets=sk.offsets * 100)  # centimetres: the writer scales by 0.01
    rng = np.random.default_rng(3)
    f = 20
    axes = rng.normal(size=(len(sk), 3))
    ang = 0.7 * np.sin(np.linspace(0, 2 * np.pi, f)[:, None] + rng.uniform(0, 6, len(sk)))
    rot = mul(sk.rest_rotations[None], from_axis_angle(axes / np.linalg.norm(axes, axis=1, keepdims=True), ang))
    tr = np.tile(sk.offsets, (f, 1, 1))
    tr[:, 0, 2] += np.linspace(0, 150, f)
    frames = FrameClip(sk, rot, tr, fps=24, name="frames")
    keys = KeyframeClip(sk, {
        "LeftUpperArm": Track([0.0, 0.4, 1.0], from_axis_angle([0, 0, 1], [0.0, 1.2, 0.3]), "step"),
        "Spine": Track([0.1, 0.5, 0.9], from_axis_angle([0, 1, 0], [0.0, 0.8, -0.5]), "linear"),
    }, {"Hips": Track([0.0, 1.0], sk.offsets[0] + [[0, 0, 0], [30, 0, 10]], "linear")}, name="keys")  # fmt: skip
    return [frames, keys]


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_written_world_positions_through_an_independent_evaluator(tmp_path, suffix):
    clips = _clips()
    out = tmp_path / f"w{suffix}"
    report = quatrig.io.gltf.write(clips, out)
    assert report.scale == 0.01
    ev = Evaluated(out)
    nodes = [ev.js["nodes"].index(n) for n in ev.js["nodes"] if n.get("name") in clips[0].skeleton.names]
    names = [ev.js["nodes"][i]["name"] for i in nodes]
    order = [clips[0].skeleton.index(n) for n in names]
    for a, clip in enumerate(clips):
        assert ev.js["animations"][a]["name"] == clip.name
        # off the key instants: a STEP key at 0.4 s is 0.4000000059604645 in float32, a jump either side
        times = np.linspace(clip.start - 0.1, clip.end + 0.1, 13) + 0.0123
        ours = clip.world_positions(times)[:, order] * 0.01
        truth = np.array([ev.world(a, t)[nodes, :3, 3] for t in times])
        assert np.abs(ours - truth).max() <= 1e-5 * np.ptp(truth.reshape(-1, 3), axis=0).max(), clip.name


def test_written_skin_binds_the_mesh_at_rest(tmp_path):
    """At the rest pose W · IBM = I for every joint, so the skinned body is the stored bind mesh."""
    quatrig.save(_clips()[0], tmp_path / "r.glb")
    ev = Evaluated(tmp_path / "r.glb")
    skin = ev.js["skins"][0]
    ibm = ev.acc(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    world = ev.world(None, 0.0)[skin["joints"]]
    assert np.allclose(world @ ibm, np.eye(4), atol=1e-5)


BVH = [p for p in corpus_files("bvh", "*.bvh") if p.name in ("bandainamco_dataset-2_walk_elderly_004.bvh",
                                                             "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh")]  # fmt: skip


@pytest.mark.parametrize("path", BVH, ids=[p.name for p in BVH])
def test_corpus_bvh_written_world_positions(tmp_path, path):
    src = quatrig.load(path)
    report = quatrig.io.gltf.write(src, tmp_path / "c.glb")
    ev = Evaluated(tmp_path / "c.glb")
    sk = src.skeleton
    times = src.frame_times[np.linspace(0, len(src) - 1, 5).round().astype(int)] + 0.3 / src.fps
    ours = src.world_positions(times) * report.scale
    truth = np.array([ev.world(0, t)[: len(sk), :3, 3] for t in times])  # nodes 0 … J-1 are the joints
    assert [n["name"] for n in ev.js["nodes"][: len(sk)]] == list(sk.names)
    assert np.abs(ours - truth).max() <= 1e-5 * np.ptp(truth.reshape(-1, 3), axis=0).max()
