"""Independent references for skinning tests: a small glTF evaluator and per-vertex LBS / DQS.

Nothing here uses quatrig: the glTF JSON is parsed with the standard library, accessors are read
with numpy from the buffer bytes, node transforms are full T·R·S matrices (scale included), animation
channels are sampled here (STEP, LINEAR with slerp, CUBICSPLINE), and the skinning formulas are
written one vertex at a time, with scipy's Rotation for every quaternion operation.

- LBS: the glTF 2.0 spec, "Skins": v' = Σ wᵢ · G(jointᵢ) · IBMᵢ · v (the mesh node's transform ignored).
- DQS: Kavan, Collins, Žára, O'Sullivan 2008: q̂ⱼ from each (rigid) G·IBM, b = Σ sᵢ wᵢ q̂ᵢ with sᵢ the
  sign aligning q̂ᵢ to the heaviest joint (largest total weight), b / |b_r|, v' = R v + t.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

_DT = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_N = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class GltfFile:
    """The JSON and buffers of a .gltf/.glb, and accessors as float64/int64 arrays."""

    def __init__(self, path: Path) -> None:
        data = Path(path).read_bytes()
        self.bin = None
        if data[:4] == b"glTF":
            n = struct.unpack_from("<I", data, 12)[0]
            self.js = json.loads(data[20 : 20 + n])
            if len(data) > 20 + n:
                m = struct.unpack_from("<I", data, 20 + n)[0]
                self.bin = data[28 + n : 28 + n + m]
        else:
            self.js = json.loads(data.decode("utf-8-sig"))
        self.buffers = []
        for b in self.js.get("buffers", []):
            uri = b.get("uri")
            if uri is None:
                self.buffers.append(self.bin)
            elif uri.startswith("data:"):
                self.buffers.append(base64.b64decode(uri.split(",", 1)[1]))
            else:
                self.buffers.append((Path(path).parent / uri).read_bytes())

    def accessor(self, i: int) -> np.ndarray:
        a = self.js["accessors"][i]
        n = _N[a["type"]]
        dt = np.dtype(_DT[a["componentType"]])
        bv = self.js["bufferViews"][a["bufferView"]]
        buf = self.buffers[bv["buffer"]]
        start = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = bv.get("byteStride") or n * dt.itemsize
        raw = np.ndarray((a["count"], n), dtype=dt, buffer=buf, offset=start, strides=(stride, dt.itemsize))
        out = raw.astype(np.float64)
        if a.get("normalized"):
            out /= float(np.iinfo(dt).max)
        return out

    # ---------------------------------------------------------------- animation
    def local_trs(self, animation: int | None, t: float):
        """Per node (T, R xyzw, S) at time t (rest values where no channel)."""
        nodes = self.js["nodes"]
        trs = []
        for nd in nodes:
            if "matrix" in nd:
                trs.append(("matrix", np.array(nd["matrix"], dtype=np.float64).reshape(4, 4).T))
            else:
                trs.append([np.array(nd.get("translation", [0, 0, 0]), float),
                            np.array(nd.get("rotation", [0, 0, 0, 1]), float),
                            np.array(nd.get("scale", [1, 1, 1]), float)])  # fmt: skip
        if animation is None:
            return trs
        anim = self.js["animations"][animation]
        for ch in anim["channels"]:
            path = ch["target"]["path"]
            if path not in ("translation", "rotation", "scale"):
                continue
            s = anim["samplers"][ch["sampler"]]
            times = self.accessor(s["input"])[:, 0]
            vals = self.accessor(s["output"])
            interp = s.get("interpolation", "LINEAR")
            v = _sample(times, vals, interp, t, path == "rotation")
            trs[ch["target"]["node"]][{"translation": 0, "rotation": 1, "scale": 2}[path]] = v
        return trs

    def world_matrices(self, animation: int | None, t: float) -> np.ndarray:
        """(N, 4, 4) world matrix of every node at time t."""
        nodes = self.js["nodes"]
        local = []
        for item in self.local_trs(animation, t):
            if isinstance(item, tuple):
                local.append(item[1])
                continue
            tr, q, sc = item
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix() * sc
            m[:3, 3] = tr
            local.append(m)
        parent = {c: i for i, nd in enumerate(nodes) for c in nd.get("children", [])}
        world = [None] * len(nodes)

        def get(i):
            if world[i] is None:
                world[i] = local[i] if i not in parent else get(parent[i]) @ local[i]
            return world[i]

        return np.array([get(i) for i in range(len(nodes))])

    def skin_matrices(self, skin: int, animation: int | None, t: float) -> np.ndarray:
        """(n, 4, 4) G(joint k) · IBM_k in skin order."""
        sk = self.js["skins"][skin]
        g = self.world_matrices(animation, t)[sk["joints"]]
        if "inverseBindMatrices" in sk:
            ibm = self.accessor(sk["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)[: len(sk["joints"])]
        else:
            ibm = np.broadcast_to(np.eye(4), g.shape)
        return g @ ibm

    def skinned_primitive(self, node: int, primitive: int = 0):
        """(positions, joints (skin order, all sets), weights, skin index) of a skinned primitive."""
        nd = self.js["nodes"][node]
        prim = self.js["meshes"][nd["mesh"]]["primitives"][primitive]
        at = prim["attributes"]
        pos = self.accessor(at["POSITION"])
        sets = sorted(int(k.split("_")[1]) for k in at if k.startswith("JOINTS_"))
        j = np.concatenate([self.accessor(at[f"JOINTS_{n}"]) for n in sets], axis=1).astype(np.int64)
        w = np.concatenate([self.accessor(at[f"WEIGHTS_{n}"]) for n in sets], axis=1)
        return pos, j, w, nd["skin"]


def _sample(times, vals, interp, t, rotation):
    n = len(times)
    if interp == "CUBICSPLINE":
        v3 = vals.reshape(n, 3, -1)
        if t <= times[0]:
            out = v3[0, 1]
        elif t >= times[-1]:
            out = v3[-1, 1]
        else:
            k = int(np.searchsorted(times, t, side="right") - 1)
            dt = times[k + 1] - times[k]
            s = (t - times[k]) / dt
            p0, m0, p1, m1 = v3[k, 1], v3[k, 2] * dt, v3[k + 1, 1], v3[k + 1, 0] * dt
            out = ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1
                   + (s**3 - s**2) * m1)  # fmt: skip
        return out / np.linalg.norm(out) if rotation else out
    if t <= times[0] or n == 1:
        return vals[0] / np.linalg.norm(vals[0]) if rotation else vals[0]
    if t >= times[-1]:
        return vals[-1] / np.linalg.norm(vals[-1]) if rotation else vals[-1]
    k = int(np.searchsorted(times, t, side="right") - 1)
    if interp == "STEP":
        return vals[k] / np.linalg.norm(vals[k]) if rotation else vals[k]
    s = (t - times[k]) / (times[k + 1] - times[k])
    if rotation:
        a, b = vals[k] / np.linalg.norm(vals[k]), vals[k + 1] / np.linalg.norm(vals[k + 1])
        return Slerp([0, 1], Rotation.from_quat([a, b]))([s]).as_quat()[0]
    return (1 - s) * vals[k] + s * vals[k + 1]


def normalized_weights(w: np.ndarray) -> np.ndarray:
    """three.js's rule: rows divided by their sum; all-zero rows → 1 on the first influence."""
    w = np.array(w, dtype=np.float64)
    for v in range(len(w)):
        s = w[v].sum()
        if s > 0:
            w[v] /= s
        else:
            w[v] = 0
            w[v, 0] = 1
    return w


def lbs_per_vertex(x: np.ndarray, pos, joints, weights, normals=None):
    """v' = Σ wᵢ Xⱼᵢ v, one vertex at a time (x: (J, 4, 4) skinning matrices).

    With ``normals``: also n' = normalize(Σ wᵢ Xⱼᵢ[:3, :3] n) (three.js's skinnormal), as a second result.
    """
    w = normalized_weights(weights)
    out = np.empty((len(pos), 3))
    nout = np.empty((len(pos), 3))
    for v in range(len(pos)):
        m = np.zeros((4, 4))
        for i in range(joints.shape[1]):
            m += w[v, i] * x[joints[v, i]]
        out[v] = (m @ np.append(pos[v], 1.0))[:3]
        if normals is not None:
            n = m[:3, :3] @ normals[v]
            nout[v] = n / np.linalg.norm(n)
    return out if normals is None else (out, nout)


def _qmul(a, b):  # (w, x, y, z)
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def rigid_dualquats(x: np.ndarray) -> np.ndarray:
    """(J, 8) unit dual quaternions of rigid 4×4 matrices, via scipy (real part (w, x, y, z), d = ½ t r)."""
    out = np.empty((len(x), 8))
    for j, m in enumerate(x):
        xyzw = Rotation.from_matrix(m[:3, :3]).as_quat()
        r = np.array([xyzw[3], *xyzw[:3]])
        out[j, :4] = r
        out[j, 4:] = 0.5 * _qmul(np.array([0.0, *m[:3, 3]]), r)
    return out


def dqs_per_vertex(dq: np.ndarray, pos, joints, weights, normals=None):
    """Kavan 2008 DLB per vertex: signs aligned to the heaviest joint, then R v + t (and R n with ``normals``)."""
    w = normalized_weights(weights)
    out = np.empty((len(pos), 3))
    nout = np.empty((len(pos), 3))
    for v in range(len(pos)):
        total = {}
        for i in range(joints.shape[1]):  # the heaviest joint (a joint listed twice: its weights summed)
            total[joints[v, i]] = total.get(joints[v, i], 0.0) + w[v, i]
        piv = dq[max(total, key=lambda j: (total[j], -list(joints[v]).index(j)))]
        b = np.zeros(8)
        for i in range(joints.shape[1]):
            q = dq[joints[v, i]]
            b += (w[v, i] if q[:4] @ piv[:4] >= 0 else -w[v, i]) * q
        b /= np.linalg.norm(b[:4])
        r, d = b[:4], b[4:]
        t = 2 * _qmul(d, r * [1, -1, -1, -1])[1:]
        rot = Rotation.from_quat([*r[1:], r[0]])
        out[v] = rot.apply(np.array(pos[v])) + t
        if normals is not None:
            nout[v] = rot.apply(np.array(normals[v]))
    return out if normals is None else (out, nout)
