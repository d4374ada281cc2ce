"""Read glTF 2.0 skins (or animated node trees) and animations into clips.

The skeleton
    The joints of every skin, in skin order (skin 0 first), named by their node
    names (an unnamed node is ``node<index>``; a repeated name gets
    ``_node<index>`` appended).  A file without skins uses every node of the
    default scene.  A joint's parent is its nearest ancestor node that is a
    joint.  Non-joint nodes above or between joints (a Z-up → Y-up root, an
    ``Armature`` node) are *folded* into the joint below them: their rotation
    pre-multiplies its rest rotation and its keys, their translation and
    uniform scale go into its offset.  A non-joint ancestor that is animated is
    kept as an extra joint instead, so world positions are exactly those of the
    scene.  ``matrix`` nodes are decomposed into T·R·S.

Scale
    Static uniform node scale is folded into the offsets below it (exact).
    Non-uniform static scale is replaced by its mean, with a warning.  Scale
    *channels* are kept in ``clip.metadata['gltf']['scale_tracks']``; world
    positions ignore them, with a warning when they are not 1 (± 1e-4).

Animations
    One clip per animation, named after it (``animation<index>`` when
    unnamed).  STEP, LINEAR and CUBICSPLINE samplers become Tracks with
    'step', 'linear' and 'cubic' interpolation (tangents (K, 2, C): in, out);
    key times are kept as they are (they need not start at 0).  Morph target
    ('weights') channels and morph targets are ignored with a warning.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np

from ...anim import KeyframeClip, Track
from ...anim.interpolants import INTERPOLANTS
from ...errors import FormatError, QuatrigError
from ...quat import from_matrix, from_xyzw, mul, rotate
from ...skeleton import Skeleton
from ._container import GLB_MAGIC, unpack_glb
from ._document import Document
from ._meshes import read_primitives

__all__ = ["read", "read_bytes"]

_INTERP = {"STEP": "step", "LINEAR": "linear", "CUBICSPLINE": "cubic"}
#: extensions whose absence does not change skeletons, animations or mesh accessors
_HARMLESS_EXTENSIONS = ("KHR_materials_", "KHR_texture_", "KHR_lights_punctual", "KHR_mesh_quantization",
                        "EXT_texture_webp", "KHR_xmp")  # fmt: skip
SCALE_TOLERANCE = 1e-4
#: ``end_sites=`` read option: 'auto' (quatrig's marks, else names), 'marked' (quatrig's marks only), 'none'
END_SITE_MODES = ("auto", "marked", "none")
#: Names of leaf joints a file from elsewhere means as End Sites (``Head_end``, ``HeadTop_End``, ``HandEnd``)
END_SITE_NAME = re.compile(r"(?:_end|End)$")


class _Similarity:
    """x → t + R(q) s x with a uniform scale s (what a Skeleton joint plus a scale factor can hold)."""

    __slots__ = ("s", "q", "t")

    def __init__(self, s: float, q: np.ndarray, t: np.ndarray) -> None:
        self.s, self.q, self.t = s, q, t

    @staticmethod
    def identity() -> _Similarity:
        return _Similarity(1.0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))

    def then(self, child: _Similarity) -> _Similarity:
        """self ∘ child (child applied first)."""
        return _Similarity(self.s * child.s, mul(self.q, child.q), self.t + rotate(self.q, self.s * child.t))


class _Reader:
    def __init__(self, doc: Document, options: dict) -> None:
        self.doc = doc
        self.path = doc.path
        self.warned: set[str] = set()
        self.read_meshes = bool(options.pop("meshes", True))
        self.animation = options.pop("animation", None)
        self.end_sites = options.pop("end_sites", "auto")
        if self.end_sites not in END_SITE_MODES:
            raise QuatrigError(f"end_sites must be one of {', '.join(map(repr, END_SITE_MODES))}, "
                               f"got {self.end_sites!r}")  # fmt: skip
        if options:
            raise QuatrigError(f"unknown glTF read option(s): {', '.join(sorted(options))}; "
                               "known: animation, meshes, end_sites")  # fmt: skip

    def warn(self, key: str, message: str) -> None:
        if key not in self.warned:
            self.warned.add(key)
            warnings.warn(f"{self.path or '<glTF>'}: {message}", stacklevel=4)

    # ---------------------------------------------------------------- node graph
    def parse_nodes(self) -> None:
        doc = self.doc
        nodes = doc.array("nodes")
        n = len(nodes)
        self.parent = np.full(n, -1, dtype=np.int64)
        self.children: list[list[int]] = []
        for i, node in enumerate(nodes):
            ptr = f"/nodes/{i}"
            kids = doc.indices(node, "children", ptr, "nodes")
            for k, c in enumerate(kids):
                if c == i:
                    raise doc.error(f"node {i} lists itself as a child", f"{ptr}/children/{k}")
                if self.parent[c] >= 0:
                    raise doc.error(f"node {c} has two parents (nodes {self.parent[c]} and {i}); the node graph "
                                    "must be a forest", f"{ptr}/children/{k}")  # fmt: skip
                self.parent[c] = i
            self.children.append(kids)
            doc.get(node, "name", ptr, str)
            doc.index(node, "mesh", ptr, "meshes")
            doc.index(node, "skin", ptr, "skins")
        # cycles: every node must reach a root (iterative, O(n))
        state = np.zeros(n, dtype=np.int8)  # 0 new, 1 on the current path, 2 reaches a root
        for i in range(n):
            walk = []
            j = i
            while j >= 0 and state[j] == 0:
                state[j] = 1
                walk.append(j)
                j = int(self.parent[j])
            if j >= 0 and state[j] == 1:
                raise doc.error(f"the node graph has a cycle through node {j}", f"/nodes/{j}/children")
            state[walk] = 2
        self._local: dict[int, _Similarity] = {}
        self._world_scale: dict[int, float] = {}

    def local(self, i: int) -> _Similarity:
        """Node i's rest transform as a similarity (matrix decomposed; scale made uniform)."""
        if i in self._local:
            return self._local[i]
        doc = self.doc
        node = doc.array("nodes")[i]
        ptr = f"/nodes/{i}"
        m = doc.numbers(node, "matrix", ptr, 16)
        if m is not None:
            mat = m.reshape(4, 4).T  # column-major
            if not np.allclose(mat[3], [0, 0, 0, 1], atol=1e-6):
                raise doc.error("matrix is not affine (last row must be 0 0 0 1)", f"{ptr}/matrix")
            a = mat[:3, :3]
            t = mat[:3, 3].copy()
            scale = np.linalg.norm(a, axis=0)
            if np.linalg.det(a) <= 0 or np.any(scale == 0):
                raise doc.error("matrix is singular or mirrors (negative determinant); a rotation cannot hold it",
                                f"{ptr}/matrix")  # fmt: skip
            q = from_matrix(a / scale)
            if not np.allclose((a / scale).T @ (a / scale), np.eye(3), atol=1e-4):
                self.warn(f"shear{i}", f"node {i}: matrix has shear; using its nearest rotation")
        else:
            t = doc.numbers(node, "translation", ptr, 3, default=[0, 0, 0])
            xyzw = doc.numbers(node, "rotation", ptr, 4, default=[0, 0, 0, 1])
            nq = np.linalg.norm(xyzw)
            if nq == 0:
                raise doc.error("rotation is a zero quaternion", f"{ptr}/rotation")
            q = from_xyzw(xyzw / nq)
            scale = doc.numbers(node, "scale", ptr, 3, default=[1, 1, 1])
            if np.any(scale <= 0):
                raise doc.error(f"scale {scale.tolist()} is zero or mirrors; a rotation cannot hold it",
                                f"{ptr}/scale")  # fmt: skip
        s = float(np.mean(scale))
        if np.max(np.abs(scale - s)) > SCALE_TOLERANCE * s:
            self.warn(f"nonuniform{i}", f"node {i} has non-uniform scale {np.round(scale, 6).tolist()}; "
                      f"using the mean {s:.6g} (world positions are approximate)")  # fmt: skip
        self._local[i] = _Similarity(s, q, t)
        return self._local[i]

    def world_scale(self, i: int) -> float:
        """Product of the uniform scales of node i and all its ancestors (1 for i = -1)."""
        chain = []
        j = i
        while j >= 0 and j not in self._world_scale:
            chain.append(j)
            j = int(self.parent[j])
        acc = 1.0 if j < 0 else self._world_scale[j]
        for k in reversed(chain):
            acc *= self.local(k).s
            self._world_scale[k] = acc
        return 1.0 if i < 0 else self._world_scale[i]

    # ---------------------------------------------------------------- joints
    def choose_joints(self, animations: list[tuple[int, dict]]) -> None:
        doc = self.doc
        skins = doc.array("skins")
        joints: list[int] = []
        in_set: set[int] = set()
        self.skin_joints: list[list[int]] = []
        for k, skin in enumerate(skins):
            ptr = f"/skins/{k}"
            js = doc.indices(skin, "joints", ptr, "nodes")
            if not js:
                raise doc.error("a skin needs at least one joint", f"{ptr}/joints")
            self.skin_joints.append(js)
            for j in js:
                if j not in in_set:
                    in_set.add(j)
                    joints.append(j)
        if not skins:
            scenes = doc.array("scenes")
            if scenes:
                si = doc.index(doc.js, "scene", "", "scenes")
                si = 0 if si is None else si
                roots = doc.indices(scenes[si], "nodes", f"/scenes/{si}", "nodes")
                for r in roots:
                    if self.parent[r] >= 0:
                        raise doc.error(f"scene root {r} is the child of node {self.parent[r]}", f"/scenes/{si}/nodes")
                stack = list(reversed(roots))
                while stack:
                    j = stack.pop()
                    joints.append(j)
                    stack.extend(reversed(self.children[j]))
                joints.sort()
            else:
                joints = list(range(len(doc.array("nodes"))))
            in_set = set(joints)
            if not joints:
                raise doc.error("the file has no skins and no nodes: nothing to read as a skeleton", "/nodes")
        # animated non-joint ancestors of joints become joints too (their motion is part of the world positions)
        ancestors: set[int] = set()
        for j in joints:
            p = int(self.parent[j])
            while p >= 0 and p not in ancestors:
                ancestors.add(p)
                p = int(self.parent[p])
        animated = set()
        self.animated_nodes: set[int] = set()  # nodes any channel of any animation targets
        for _, anim in animations:
            chans = anim.get("channels", [])
            for ch in chans if isinstance(chans, list) else []:
                tgt = ch.get("target") if isinstance(ch, dict) else None
                node = tgt.get("node") if isinstance(tgt, dict) else None
                if isinstance(node, int) and not isinstance(node, bool):
                    self.animated_nodes.add(node)
                if isinstance(node, int) and node in ancestors and tgt.get("path") in ("translation", "rotation"):
                    animated.add(node)
        for node in sorted(animated - in_set):
            joints.append(node)
            in_set.add(node)
        self.joint_nodes = joints
        self.joint_set = in_set

    def build_skeleton(self) -> Skeleton:
        doc = self.doc
        nodes = doc.array("nodes")
        names, seen = [], set()
        for i in self.joint_nodes:
            base = nodes[i].get("name") or f"node{i}"
            name = base if base not in seen else f"{base}_node{i}"
            while name in seen:
                name += "_"
            seen.add(name)
            names.append(name)
        index_of = {node: k for k, node in enumerate(self.joint_nodes)}
        parents, offsets, rests = [], [], []
        self.fold: dict[int, tuple[_Similarity, float, float]] = {}  # node → (chain M, Σ(parent joint), Σ(parent node))
        for i in self.joint_nodes:
            chain = []
            p = int(self.parent[i])
            while p >= 0 and p not in self.joint_set:
                chain.append(p)
                p = int(self.parent[p])
            m = _Similarity.identity()
            for k in reversed(chain):
                m = m.then(self.local(k))
            sig_joint = self.world_scale(p)
            sig_node = self.world_scale(int(self.parent[i]))
            self.fold[i] = (m, sig_joint, sig_node)
            lo = self.local(i)
            parents.append(index_of[p] if p >= 0 else -1)
            offsets.append(sig_joint * m.t + sig_node * rotate(m.q, lo.t))
            rests.append(mul(m.q, lo.q))
        ends = self.end_site_mask(parents, names)
        try:
            sk = Skeleton(names, parents, np.array(offsets).reshape(-1, 3), np.array(rests).reshape(-1, 4),
                          end_sites=ends)  # fmt: skip
        except QuatrigError as exc:
            raise doc.error(f"the joints do not form a skeleton: {exc}", "/skins") from None
        self.names_input = names
        self.skeleton = sk
        inverse = np.empty(len(sk), dtype=np.int64)
        inverse[sk.input_order] = np.arange(len(sk))
        self.skel_index = {node: int(inverse[k]) for k, node in enumerate(self.joint_nodes)}
        return sk

    def end_site_mask(self, parents: list[int], names: list[str]) -> np.ndarray:
        """Which joints (in joint_nodes order) are End Sites.

        A file quatrig wrote (``asset.extras.quatrig``) marks them (node ``extras.quatrig.end_site``
        true); such a file's unmarked joints are never End Sites.  In a file from elsewhere (no mark on any node), with
        ``end_sites='auto'``, a joint is one when it is not a root, its node has no children, no
        animation targets it and its name ends in ``_end`` or ``End`` (``Head_end``, ``HeadTop_End``):
        what Blender and Mixamo call a BVH End Site.  Either way only a joint with no child joints.
        """
        nodes = self.doc.array("nodes")
        n = len(self.joint_nodes)
        ends = np.zeros(n, dtype=bool)
        if self.end_sites == "none" or n == 0:
            return ends
        has_child = np.zeros(n, dtype=bool)
        for p in parents:
            if p >= 0:
                has_child[p] = True
        marked = [_end_site_mark(nodes[i]) for i in self.joint_nodes]
        if self.quatrig_extras() is not None or any(m is not None for m in marked):
            return np.array([m is True for m in marked], dtype=bool) & ~has_child & (np.asarray(parents) >= 0)
        if self.end_sites == "marked":
            return ends
        for k, i in enumerate(self.joint_nodes):
            base = nodes[i].get("name")
            ends[k] = (parents[k] >= 0 and not has_child[k] and not self.children[i] and i not in self.animated_nodes
                       and isinstance(base, str) and END_SITE_NAME.search(base) is not None)  # fmt: skip
        return ends

    def quatrig_extras(self) -> dict | None:
        """``asset.extras.quatrig`` of a file quatrig wrote (scale, unit, source), else None."""
        asset = self.doc.js.get("asset")
        extras = asset.get("extras") if isinstance(asset, dict) else None
        ours = extras.get("quatrig") if isinstance(extras, dict) else None
        return ours if isinstance(ours, dict) else None

    # ---------------------------------------------------------------- animations
    def select_animations(self) -> list[tuple[int, dict]]:
        anims = self.doc.array("animations")
        names = [a.get("name") if isinstance(a.get("name"), str) and a.get("name") else f"animation{k}"
                 for k, a in enumerate(anims)]  # fmt: skip
        self.animation_names = names
        sel = self.animation
        if sel is None:
            return [(0, anims[0])] if anims else []
        if isinstance(sel, str) and sel == "all":
            return list(enumerate(anims))
        if isinstance(sel, (int, np.integer)) and not isinstance(sel, bool):
            return self.select_animations_by_index(int(sel), anims, names)
        if isinstance(sel, str):
            for k, n in enumerate(names):
                if n == sel:
                    return [(k, anims[k])]
            try:  # "1" from a command line: an index, when no animation has that name
                return self.select_animations_by_index(int(sel), anims, names)
            except ValueError:
                pass
            raise QuatrigError(f"{self.path}: no animation named {sel!r}; available: {', '.join(names) or 'none'}")
        raise QuatrigError(f"animation must be a name, an index or 'all', got {sel!r}")

    def select_animations_by_index(self, sel: int, anims: list, names: list[str]) -> list[tuple[int, dict]]:
        if not -len(anims) <= sel < len(anims):
            raise QuatrigError(f"{self.path}: animation index {sel} is outside 0..{len(anims) - 1}; "
                               f"available: {', '.join(names) or 'none'}")  # fmt: skip
        k = sel % len(anims)
        return [(k, anims[k])]

    def clip(self, a: int, anim: dict) -> KeyframeClip:
        doc = self.doc
        ptr = f"/animations/{a}"
        channels = anim.get("channels")
        samplers = anim.get("samplers")
        if not isinstance(channels, list) or not isinstance(samplers, list):
            raise doc.error("an animation needs arrays 'channels' and 'samplers'", ptr)
        rot_tracks: dict[str, Track] = {}
        trans_tracks: dict[str, Track] = {}
        scale_tracks: dict[str, dict] = {}
        ignored: list[str] = []
        targets: set[tuple[int, str]] = set()
        for c, ch in enumerate(channels):
            cptr = f"{ptr}/channels/{c}"
            if not isinstance(ch, dict):
                raise doc.error("expected an object", cptr)
            si = ch.get("sampler")
            if not isinstance(si, int) or isinstance(si, bool) or not 0 <= si < len(samplers):
                raise doc.error(f"expected a sampler index 0..{len(samplers) - 1}, found {si!r}", f"{cptr}/sampler")
            tgt = doc.obj(ch, "target", cptr, required=True)
            tpath = doc.get(tgt, "path", f"{cptr}/target", str, required=True)
            node = doc.index(tgt, "node", f"{cptr}/target", "nodes")
            if tpath == "weights":
                self.warn("morph", "morph target ('weights') animation is ignored")
                ignored.append(f"{cptr}: weights")
                continue
            if tpath not in ("translation", "rotation", "scale"):
                self.warn(f"path{tpath}", f"animation path {tpath!r} is not supported; ignored")
                ignored.append(f"{cptr}: {tpath}")
                continue
            if node is None or node not in self.joint_set:
                ignored.append(f"{cptr}: node {node} is not a joint")
                continue
            if (node, tpath) in targets:
                raise doc.error(f"node {node} {tpath} is animated twice in one animation", f"{cptr}/target")
            targets.add((node, tpath))
            sampler = samplers[si]
            sptr = f"{ptr}/samplers/{si}"
            if not isinstance(sampler, dict):
                raise doc.error("expected an object", sptr)
            times, values, interp, tangents = self.sampler(sampler, sptr, tpath)
            name = self.skeleton.names[self.skel_index[node]]
            if tpath == "scale":
                scale_tracks[name] = {"times": times, "values": values, "interpolation": interp}
                static = self.local(node).s
                if np.max(np.abs(values / static - 1.0)) > SCALE_TOLERANCE:
                    self.warn("scale", "scale animation (not 1) is ignored: joints carry rotation and translation only")
                continue
            m, sig_joint, sig_node = self.fold[node]
            if tpath == "rotation":
                values = mul(m.q, values)
                if tangents is not None:
                    tangents = mul(m.q, tangents)
                store = rot_tracks
            else:
                values = sig_joint * m.t + sig_node * rotate(m.q, values)
                if tangents is not None:
                    tangents = sig_node * rotate(m.q, tangents)
                store = trans_tracks
            if interp == "cubic" and "cubic" not in INTERPOLANTS:
                self.warn("cubic", "CUBICSPLINE read as linear (no 'cubic' interpolant registered); tangents kept")
                interp = "linear"
            try:
                store[name] = Track(times, values, interp, tangents=tangents)
            except QuatrigError as exc:
                raise doc.error(f"bad keys: {exc}", sptr) from None
        meta = {"animation": a, "scale_tracks": scale_tracks, "ignored_channels": ignored}
        return KeyframeClip(self.skeleton, rot_tracks, trans_tracks, name=self.animation_names[a], metadata=meta)

    def sampler(self, sampler: dict, sptr: str, tpath: str):
        doc = self.doc
        interp_name = doc.get(sampler, "interpolation", sptr, str, default="LINEAR")
        if interp_name not in _INTERP:
            raise doc.error(f"expected interpolation LINEAR, STEP or CUBICSPLINE, found {interp_name!r}",
                            f"{sptr}/interpolation")  # fmt: skip
        interp = _INTERP[interp_name]
        ii = doc.index(sampler, "input", sptr, "accessors", required=True)
        oi = doc.index(sampler, "output", sptr, "accessors", required=True)
        info = doc.accessor_info(ii, f"{sptr}/input")
        if info["type"] != "SCALAR" or info["componentType"] != 5126:
            raise doc.error(f"animation input must be a SCALAR float accessor, found {info['type']} of "
                            f"componentType {info['componentType']}", f"/accessors/{ii}")  # fmt: skip
        times = doc.accessor(ii, f"{sptr}/input")[:, 0]
        if len(times) > 1 and np.any(np.diff(times) <= 0):
            k = int(np.flatnonzero(np.diff(times) <= 0)[0])
            raise doc.error(f"key times must increase strictly; key {k + 1} ({times[k + 1]:g}) ≤ key {k} "
                            f"({times[k]:g})", f"/accessors/{ii}")  # fmt: skip
        width = 4 if tpath == "rotation" else 3
        oinfo = doc.accessor_info(oi, f"{sptr}/output")
        if oinfo["type"] != ("VEC4" if width == 4 else "VEC3"):
            raise doc.error(f"{tpath} output must be {'VEC4' if width == 4 else 'VEC3'}, found {oinfo['type']}",
                            f"/accessors/{oi}")  # fmt: skip
        if oinfo["componentType"] != 5126 and not (width == 4 and oinfo["normalized"]):
            raise doc.error(f"{tpath} output must be float{' or normalized integers' if width == 4 else ''}",
                            f"/accessors/{oi}")  # fmt: skip
        per_key = 3 if interp == "cubic" else 1
        out = doc.accessor(oi, f"{sptr}/output")
        if len(out) != per_key * len(times):
            raise doc.error(f"output has {len(out)} elements; {interp_name} with {len(times)} keys needs "
                            f"{per_key * len(times)}", sptr)  # fmt: skip
        tangents = None
        if interp == "cubic":
            out3 = out.reshape(len(times), 3, width)
            values, tangents = out3[:, 1], out3[:, [0, 2]]
        else:
            values = out
        if width == 4:
            values = from_xyzw(values)
            if np.any(np.linalg.norm(values, axis=1) == 0):
                raise doc.error("rotation output contains a zero quaternion", f"/accessors/{oi}")
            if tangents is not None:
                tangents = from_xyzw(tangents)
        return times, np.asarray(values, dtype=np.float64), interp, tangents

    # ---------------------------------------------------------------- meshes
    def meshes(self) -> list[dict]:
        """Mesh metadata entries; fills ``self.clip_meshes`` (see :mod:`._meshes`)."""
        doc = self.doc
        req = doc.js.get("extensionsRequired", [])
        if isinstance(req, list):
            unknown = [e for e in req if isinstance(e, str) and not e.startswith(_HARMLESS_EXTENSIONS)]
            if unknown:
                self.warn("ext", f"required extension(s) {', '.join(unknown)} not supported; meshes not read")
                return []
        entries, meshes = read_primitives(self)
        self.clip_meshes = tuple(meshes)
        return entries

    # ---------------------------------------------------------------- the whole file
    def run(self):
        self.parse_nodes()
        selected = self.select_animations()
        self.choose_joints(list(enumerate(self.doc.array("animations"))))
        sk = self.build_skeleton()
        skins_meta = []
        for k, js in enumerate(self.skin_joints):
            skin = self.doc.array("skins")[k]
            entry = {"name": skin.get("name"), "joints": [self.skel_index[n] for n in js]}
            ai = self.doc.index(skin, "inverseBindMatrices", f"/skins/{k}", "accessors")
            if ai is not None:
                info = self.doc.accessor_info(ai, f"/skins/{k}/inverseBindMatrices")
                if info["type"] != "MAT4" or info["componentType"] != 5126 or info["count"] < len(js):
                    raise self.doc.error(f"inverse bind matrices must be ≥ {len(js)} float MAT4, found "
                                         f"{info['count']} {info['type']}", f"/accessors/{ai}")  # fmt: skip
                m = self.doc.accessor(ai, f"/skins/{k}/inverseBindMatrices")[: len(js)]
                entry["inverse_bind_matrices"] = np.transpose(m.reshape(-1, 4, 4), (0, 2, 1))
            skins_meta.append(entry)
        self.clip_meshes = ()
        meshes = self.meshes() if self.read_meshes else []
        common = {
            "path": self.path,
            "animations": list(self.animation_names),
            "nodes": [self.joint_nodes[k] for k in sk.input_order],
            "skins": skins_meta,
            "meshes": meshes,
            "asset": {k: v for k, v in self.doc.js["asset"].items() if isinstance(v, str)},
            "quatrig": dict(self.quatrig_extras() or {}),
        }
        clips = []
        for a, anim in selected:
            c = self.clip(a, anim)
            c.metadata = {"gltf": {**common, **c.metadata}}
            c.meshes = self.clip_meshes
            clips.append(c)
        if not clips:
            clips = [KeyframeClip(sk, name="", metadata={"gltf": {**common, "animation": None, "scale_tracks": {},
                                                                  "ignored_channels": []}},
                                  meshes=self.clip_meshes)]  # fmt: skip
        if isinstance(self.animation, str) and self.animation == "all":
            return clips
        return clips[0]


def _end_site_mark(node: dict):
    """A node's ``extras.quatrig.end_site`` (True/False as quatrig writes it), or None when it has none."""
    extras = node.get("extras")
    ours = extras.get("quatrig") if isinstance(extras, dict) else None
    mark = ours.get("end_site") if isinstance(ours, dict) else None
    return mark if isinstance(mark, bool) else None


def read_bytes(data: bytes, path: str | None = None, base_dir=None, **options):
    """Read glTF from bytes (GLB or JSON text); ``base_dir`` is where external buffers may be read."""
    path = path or "<glTF>"
    if data[:4] == GLB_MAGIC:
        json_chunk, bin_chunk = unpack_glb(data, path)
    else:
        json_chunk, bin_chunk = data, None
    try:
        text = json_chunk.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FormatError(f"JSON is not UTF-8 (byte {exc.start})", path=path) from None
    try:
        js = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno, column=exc.colno) from None
    except RecursionError:
        raise FormatError("JSON nested too deeply", path=path) from None
    try:
        doc = Document(js, bin_chunk, Path(base_dir) if base_dir is not None else None, path)
        return _Reader(doc, dict(options)).run()
    except QuatrigError:
        raise
    except (IndexError, KeyError, TypeError, ValueError, AttributeError, OverflowError, RecursionError,
            MemoryError) as exc:  # fmt: skip
        # a safety net: every check above should have caught the problem first (the fuzz tests look for this)
        raise FormatError(f"malformed glTF (internal error: {type(exc).__name__}: {exc})", path=path) from exc


def read(path, **options):
    """Read a .gltf or .glb file into a clip.

    Parameters
    ----------
    path : str or os.PathLike
    animation : str, int or 'all', optional
        Which animation: by name, by index, or 'all' for a list of every clip.
        Default: the first (a rest-pose clip if the file has none).
    meshes : bool
        Read mesh primitives into ``clip.metadata['gltf']['meshes']`` (default True).
    end_sites : {'auto', 'marked', 'none'}
        Which leaf joints become ``skeleton.end_sites`` (written back to BVH as End Sites):
        the nodes quatrig marked (``extras.quatrig.end_site``); with 'auto' (default), in a
        file without marks, unanimated childless leaf joints named ``*_end`` / ``*End``.

    Returns
    -------
    KeyframeClip or list of KeyframeClip
        Clips over one :class:`~quatrig.Skeleton`; ``clip.metadata['gltf']`` has
        ``nodes`` (node index of each joint), ``skins`` (per skin: ``joints`` as
        skeleton indices in skin order, ``inverse_bind_matrices`` (n, 4, 4)),
        ``meshes`` (per mesh node: primitives with ``positions``, ``normals``,
        ``indices``, ``joints`` (skeleton indices) and ``weights``),
        ``animations`` (all names), ``scale_tracks``, ``ignored_channels`` and ``quatrig``
        (``asset.extras.quatrig`` of a file quatrig wrote: ``scale``, ``unit`` and, from a
        BVH, ``source`` 'bvh', ``source_scale``, ``source_unit``; else empty).

    Raises
    ------
    FormatError
        A malformed or hostile file (with the JSON pointer of the bad value).
    QuatrigError
        An unknown animation name or index (the message lists the available ones).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from quatrig import FrameClip
    >>> from quatrig.figures import humanoid
    >>> from quatrig.io.gltf import write
    >>> sk = humanoid()
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = write([FrameClip(sk, np.tile(sk.rest_rotations, (5, 1, 1)), name=n) for n in ("a", "b")], d / "x.glb")
    >>> clip = read(d / "x.glb")  # the first animation
    >>> clip.name, len(clip.skeleton), clip.world_positions([0.0, 0.1]).shape  # (times, joints, 3)
    ('a', 31, (2, 31, 3))
    >>> [c.name for c in read(d / "x.glb", animation="all")], read(d / "x.glb", animation=1).name
    (['a', 'b'], 'b')
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"cannot read: {exc.strerror}", path=str(p)) from None
    return read_bytes(data, path=str(p), base_dir=p.parent, **options)
