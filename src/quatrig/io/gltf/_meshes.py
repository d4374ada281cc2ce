"""glTF mesh primitives → :class:`~quatrig.mesh.SkinnedMesh`: attributes, skins, materials, textures.

What is read, for every node with a mesh (node order, then primitive order):

- skinned primitives (the node has a ``skin``): POSITION, NORMAL, TEXCOORD_n (the set the base
  colour texture uses, else 0), every JOINTS_n / WEIGHTS_n set (concatenated: K = 4 × sets),
  joints mapped from skin order to skeleton indices, and the skin's inverse bind matrices mapped to
  skeleton joints (identity for joints the skin does not list, or for all when the skin has none, as the
  spec says).  The skeleton's joints carry rotation and position only: a joint node's static world scale σ
  goes into its inverse bind matrix (B_j ← diag(σ, σ, σ, 1) · B_j), so M_j · B_j is the glTF skinning matrix.
- unskinned primitives on a joint node, or below one (rigid props): bound 100 % to that joint, the
  transform from the joint down to the mesh node in the inverse bind matrix.  Meshes under no joint
  (static scenery) are skipped with a warning.
- the material: base colour factor, base colour texture (PNG or JPEG decoded to RGBA uint8 with
  Pillow; size checked from the image header against the file's allocation budget before decoding),
  alpha mode and cutoff, double-sidedness, name.

TRIANGLE_STRIP and TRIANGLE_FAN are turned into triangles; points and lines are skipped with a
warning.  A primitive without NORMAL gets smooth area-weighted normals.  Every count, type and value
range is checked before the arrays are made; problems raise FormatError with the JSON pointer.
"""

from __future__ import annotations

import io
import re

import numpy as np

from ...errors import QuatrigError

__all__ = ["read_primitives", "MAX_TEXTURE_PIXELS"]

#: textures with more pixels than this are refused (checked from the image header, before decoding)
MAX_TEXTURE_PIXELS = 8192 * 8192

_SET = re.compile(r"^(JOINTS|WEIGHTS|TEXCOORD)_(\d+)$")
_FLOAT = {(5126, False)}
_UNORM = {(5121, True), (5123, True)}
#: allowed (componentType, normalized) per attribute kind (glTF 2.0 § 3.7.2.1)
_TYPES = {
    "POSITION": ("VEC3", None),
    "NORMAL": ("VEC3", None),
    "TEXCOORD": ("VEC2", _FLOAT | _UNORM),
    "JOINTS": ("VEC4", {(5121, False), (5123, False)}),
    "WEIGHTS": ("VEC4", _FLOAT | _UNORM),
}
_WANT = {
    "TEXCOORD": "float (5126), or normalized unsigned byte (5121) / short (5123)",
    "JOINTS": "unsigned byte (5121) or unsigned short (5123), not normalized",
    "WEIGHTS": "float (5126), or normalized unsigned byte (5121) / short (5123)",
}


def _node_matrix(doc, i: int) -> np.ndarray:
    """Node i's full local 4×4 matrix (matrix, or T·R·S; already validated by the skeleton reader)."""
    from ...quat import from_xyzw, to_matrix

    node = doc.array("nodes")[i]
    m = doc.numbers(node, "matrix", f"/nodes/{i}", 16)
    if m is not None:
        return m.reshape(4, 4).T.copy()
    t = doc.numbers(node, "translation", f"/nodes/{i}", 3, default=[0, 0, 0])
    q = doc.numbers(node, "rotation", f"/nodes/{i}", 4, default=[0, 0, 0, 1])
    s = doc.numbers(node, "scale", f"/nodes/{i}", 3, default=[1, 1, 1])
    out = np.eye(4)
    out[:3, :3] = to_matrix(from_xyzw(q / np.linalg.norm(q))) * s
    out[:3, 3] = t
    return out


def _check(doc, key: str, info: dict, ai: int, ptr: str) -> None:
    m = _SET.match(key)
    kind = m.group(1) if m else key
    gl_type, allowed = _TYPES[kind]
    used = doc.js.get("extensionsUsed")
    if kind == "TEXCOORD" and isinstance(used, list) and "KHR_mesh_quantization" in used:
        allowed = None  # quantized UVs: (normalized) bytes and shorts, signed or not
    if info["type"] != gl_type:
        raise doc.error(f"{key} must be a {gl_type} accessor, found {info['type']}", f"/accessors/{ai}/type")
    if allowed is not None and (info["componentType"], info["normalized"]) not in allowed:
        found = f"{info['componentType']}{' normalized' if info['normalized'] else ''}"
        raise doc.error(f"{key} must be {_WANT[kind]}; found componentType {found}", f"/accessors/{ai}/componentType")


def _triangles(doc, mode: int, idx: np.ndarray, ptr: str) -> np.ndarray | None:
    """(T, 3) triangles of a primitive's index list for modes 4, 5, 6; None for points/lines."""
    n = len(idx)
    if mode == 4:
        if n % 3:
            raise doc.error(f"TRIANGLES needs a multiple of 3 indices, found {n}", ptr)
        return idx.reshape(-1, 3)
    if mode == 5:  # strip: (i, i+1, i+2), every other one flipped to keep the winding
        if n < 3:
            return np.zeros((0, 3), np.int64)
        k = np.arange(n - 2)
        tri = np.stack([idx[k], idx[k + 1], idx[k + 2]], axis=1)
        odd = k % 2 == 1
        tri[odd] = tri[odd][:, [1, 0, 2]]
        return tri
    if mode == 6:  # fan around the first vertex
        if n < 3:
            return np.zeros((0, 3), np.int64)
        k = np.arange(1, n - 1)
        return np.stack([np.full(len(k), idx[0]), idx[k], idx[k + 1]], axis=1)
    return None


class _Materials:
    """Materials and decoded textures of one document, each read once."""

    def __init__(self, rd) -> None:
        self.rd = rd
        self.doc = rd.doc
        self._images: dict[int, np.ndarray | None] = {}
        self._materials: dict[int, tuple] = {}

    def image(self, i: int, pointer: str) -> np.ndarray | None:
        if i in self._images:
            return self._images[i]
        doc = self.doc
        data, ptr = doc.image_bytes(i, pointer)
        try:
            from PIL import Image
        except ImportError:  # pragma: no cover - Pillow is a dependency of the glTF extra
            self.rd.warn("pillow", "Pillow is not installed: textures are not read (pip install pillow)")
            self._images[i] = None
            return None
        try:
            im = Image.open(io.BytesIO(data))
            w, h = im.size
        except Image.DecompressionBombError:
            raise doc.error(f"image claims more than {MAX_TEXTURE_PIXELS} pixels (Pillow's bomb check); not decoded",
                            ptr) from None  # fmt: skip
        except Exception as exc:  # Pillow raises many kinds on garbage
            raise doc.error(f"image is not a PNG or JPEG Pillow can read ({type(exc).__name__})", ptr) from None
        if im.format not in ("PNG", "JPEG"):
            self.rd.warn(f"imgfmt{i}", f"image {i} is {im.format}; glTF base colour textures are PNG or JPEG")
        if w * h > MAX_TEXTURE_PIXELS:
            raise doc.error(f"image claims {w}×{h} pixels, more than {MAX_TEXTURE_PIXELS} allowed; not decoded", ptr)
        doc.spend(4 * w * h, ptr)
        try:
            rgba = np.asarray(im.convert("RGBA"), dtype=np.uint8)
        except Exception as exc:
            raise doc.error(f"image data cannot be decoded ({type(exc).__name__}: {exc})", ptr) from None
        if rgba.shape != (h, w, 4):
            raise doc.error(f"image decoded to shape {rgba.shape}, expected ({h}, {w}, 4)", ptr)
        self._images[i] = rgba
        return rgba

    def material(self, mi: int | None):
        """(Material, texCoord set index) of material mi (a default material for None)."""
        from ...mesh import Material

        if mi is None:
            return Material(), 0
        if mi in self._materials:
            return self._materials[mi]
        doc = self.doc
        ptr = f"/materials/{mi}"
        mat = doc.array("materials")[mi]
        pbr = doc.obj(mat, "pbrMetallicRoughness", ptr) or {}
        pptr = f"{ptr}/pbrMetallicRoughness"
        color = doc.numbers(pbr, "baseColorFactor", pptr, 4, default=[1, 1, 1, 1])
        if np.any(color < 0) or np.any(color > 1):
            raise doc.error(f"baseColorFactor must lie in [0, 1], found {color.tolist()}", f"{pptr}/baseColorFactor")
        texture, texcoord = None, 0
        info = doc.obj(pbr, "baseColorTexture", pptr)
        if info is not None:
            tptr = f"{pptr}/baseColorTexture"
            ti = doc.index(info, "index", tptr, "textures", required=True)
            texcoord = doc.get(info, "texCoord", tptr, "int", default=0)
            tex = doc.array("textures")[ti]
            src = doc.index(tex, "source", f"/textures/{ti}", "images")
            if src is None:
                self.rd.warn(f"texsrc{ti}", f"texture {ti} has no PNG/JPEG source (an extension's image?); not read")
            else:
                texture = self.image(src, f"/textures/{ti}/source")
        mode = doc.get(mat, "alphaMode", ptr, str, default="OPAQUE")
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            raise doc.error(f"alphaMode must be OPAQUE, MASK or BLEND, found {mode!r}", f"{ptr}/alphaMode")
        cutoff = doc.get(mat, "alphaCutoff", ptr, "number", default=0.5)
        if cutoff < 0:
            raise doc.error(f"alphaCutoff must be ≥ 0, found {cutoff}", f"{ptr}/alphaCutoff")
        double = doc.get(mat, "doubleSided", ptr, bool, default=False)
        name = doc.get(mat, "name", ptr, str, default="") or ""
        out = (Material(color, texture, mode, cutoff, double, name), texcoord)
        self._materials[mi] = out
        return out


def _inverse_binds(rd, skin: int, nj: int) -> np.ndarray:
    """(J, 4, 4) inverse bind matrices of skin ``skin`` indexed by skeleton joint (world scale folded in)."""
    cache = rd.__dict__.setdefault("_ibm_cache", {})
    if skin in cache:
        return cache[skin]
    doc = rd.doc
    js = rd.skin_joints[skin]
    out = np.broadcast_to(np.eye(4), (nj, 4, 4)).copy()
    sk = doc.array("skins")[skin]
    ai = doc.index(sk, "inverseBindMatrices", f"/skins/{skin}", "accessors")
    if ai is not None:
        info = doc.accessor_info(ai, f"/skins/{skin}/inverseBindMatrices")
        if info["type"] != "MAT4" or info["componentType"] != 5126 or info["count"] < len(js):
            raise doc.error(f"inverse bind matrices must be ≥ {len(js)} float MAT4, found {info['count']} "
                            f"{info['type']}", f"/accessors/{ai}")  # fmt: skip
        m = np.transpose(doc.accessor(ai, f"/skins/{skin}/inverseBindMatrices")[: len(js)].reshape(-1, 4, 4), (0, 2, 1))
        bad = ~np.all(np.abs(m[:, 3] - [0.0, 0.0, 0.0, 1.0]) <= 1e-5, axis=1)
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise doc.error(f"inverse bind matrix {k} is not affine (last row {m[k, 3].tolist()})", f"/accessors/{ai}")
        det = np.linalg.det(m[:, :3, :3])
        if np.any(np.abs(det) < 1e-12):
            k = int(np.flatnonzero(np.abs(det) < 1e-12)[0])
            raise doc.error(f"inverse bind matrix {k} is singular", f"/accessors/{ai}")
    else:
        m = np.broadcast_to(np.eye(4), (len(js), 4, 4))
    for k, node in enumerate(js):
        sigma = rd.world_scale(node)
        b = m[k].copy()
        b[:3] *= sigma
        out[rd.skel_index[node]] = b
    cache[skin] = out
    return out


def _prop_bind(rd, node: int, nj: int):
    """(joint, (J, 4, 4) inverse binds) binding an unskinned mesh node to its nearest joint, or None."""
    chain = []
    a = node
    while a >= 0 and a not in rd.joint_set:
        chain.append(a)
        a = int(rd.parent[a])
    if a < 0:
        return None
    m = np.eye(4)
    for k in reversed(chain):  # full T·R·S (non-uniform scale included): the prop moves exactly as in glTF
        m = m @ _node_matrix(rd.doc, k)
    b = m.copy()
    b[:3] *= rd.world_scale(a)
    out = np.broadcast_to(np.eye(4), (nj, 4, 4)).copy()
    out[rd.skel_index[a]] = b
    return rd.skel_index[a], out


def read_primitives(rd) -> tuple[list[dict], list]:
    """Every mesh node's primitives: (metadata entries as before, SkinnedMesh list in glTF order)."""
    from ...mesh import SkinnedMesh
    from ...mesh.body import _smooth_normals

    doc = rd.doc
    nj = len(rd.skeleton)
    materials = _Materials(rd)
    entries, meshes = [], []
    all_meshes = doc.array("meshes")
    for i, node in enumerate(doc.array("nodes")):
        mi = node.get("mesh")
        if mi is None:
            continue
        mesh = all_meshes[mi]
        mptr = f"/meshes/{mi}"
        skin = node.get("skin")
        prims = mesh.get("primitives")
        if not isinstance(prims, list) or not prims:
            raise doc.error("a mesh needs a non-empty 'primitives' array", mptr)
        if mesh.get("weights") is not None:
            rd.warn("morph", "morph targets are ignored")
        mesh_name = doc.get(mesh, "name", mptr, str)
        name = node.get("name") or mesh_name or f"node{i}"
        entry = {"node": i, "name": name, "mesh": mi, "skin": skin, "primitives": []}
        bind = None
        if skin is None:
            bind = _prop_bind(rd, i, nj)
            if bind is None:
                rd.warn(f"static{i}", f"mesh node {i} ({name!r}) is attached to no joint; not read as a clip mesh")
        for p, prim in enumerate(prims):
            pptr = f"{mptr}/primitives/{p}"
            if not isinstance(prim, dict):
                raise doc.error("expected an object", pptr)
            attrs = doc.obj(prim, "attributes", pptr, required=True)
            if prim.get("targets"):
                rd.warn("morph", "morph targets are ignored")
            mode = doc.get(prim, "mode", pptr, "int", default=4)
            if mode > 6:
                raise doc.error(f"mode must be 0..6, found {mode}", f"{pptr}/mode")
            mat_index = doc.index(prim, "material", pptr, "materials")
            # ---- every accessor's type and count, before any is read
            infos, vcount = {}, None
            for key in attrs:
                if not isinstance(key, str) or not (key in ("POSITION", "NORMAL") or _SET.match(key)):
                    continue
                ai = doc.index(attrs, key, f"{pptr}/attributes", "accessors", required=True)
                info = doc.accessor_info(ai, f"{pptr}/attributes/{key}")
                _check(doc, key, info, ai, f"{pptr}/attributes/{key}")
                infos[key] = (ai, info)
            if "POSITION" in infos:
                vcount = infos["POSITION"][1]["count"]
            for key, (_ai, info) in infos.items():
                if vcount is not None and info["count"] != vcount:
                    raise doc.error(f"{key} has {info['count']} elements but POSITION has {vcount}",
                                    f"{pptr}/attributes/{key}")  # fmt: skip
            sets = sorted(int(_SET.match(k).group(2)) for k in infos if k.startswith("JOINTS_"))
            wsets = sorted(int(_SET.match(k).group(2)) for k in infos if k.startswith("WEIGHTS_"))
            if sets != wsets:
                raise doc.error(f"JOINTS_n and WEIGHTS_n must come in pairs; found JOINTS {sets} and WEIGHTS {wsets}",
                                f"{pptr}/attributes")  # fmt: skip
            if sets and sets != list(range(len(sets))):
                raise doc.error(f"JOINTS_n/WEIGHTS_n sets must be numbered 0, 1, …; found {sets}", f"{pptr}/attributes")
            if sets and skin is None:
                raise doc.error("primitive has JOINTS_0 but its node has no skin", f"{pptr}/attributes")
            unskinned = skin is not None and not sets
            if unskinned:
                rd.warn(f"nojoints{i}", f"node {i} has a skin but primitive {p} of mesh {mi} has no "
                        "JOINTS_0/WEIGHTS_0; not read as a clip mesh")  # fmt: skip
            material, texcoord = materials.material(mat_index)
            if vcount is not None and not unskinned and (skin is not None or bind is not None):
                # what the SkinnedMesh and its derived arrays will take, before any of it is made
                k = 4 * len(sets) if sets else 1
                n_idx = doc.accessor_info(prim["indices"], f"{pptr}/indices")["count"] if "indices" in prim else vcount
                doc.spend(8 * (vcount * (11 + 3 * k) + 2 * n_idx), pptr)

            def read(key, infos=infos, pptr=pptr):
                return doc.accessor(infos[key][0], f"{pptr}/attributes/{key}")

            item = {"mode": mode}
            if "POSITION" in infos:
                item["positions"] = read("POSITION")
            if "NORMAL" in infos:
                item["normals"] = read("NORMAL")
            joints, weights = [], []
            if sets:
                sj = rd.skin_joints[skin]
                lut = np.array([rd.skel_index[n] for n in sj], dtype=np.int64)
                for n in sets:
                    jt = read(f"JOINTS_{n}")
                    if jt.min() < 0 or jt.max() >= len(sj):
                        raise doc.error(f"JOINTS_{n} values must lie in 0..{len(sj) - 1} (joints of skin {skin}), "
                                        f"found {int(jt.max())}", f"{pptr}/attributes/JOINTS_{n}")  # fmt: skip
                    wt = read(f"WEIGHTS_{n}")
                    if np.any(wt < 0):
                        raise doc.error(f"WEIGHTS_{n} must be ≥ 0, found {float(wt.min()):g}",
                                        f"/accessors/{infos[f'WEIGHTS_{n}'][0]}")  # fmt: skip
                    joints.append(lut[jt])
                    weights.append(wt)
                item["joints"] = joints[0]
                item["weights"] = weights[0]
            ii = doc.index(prim, "indices", pptr, "accessors")
            idx = None
            if ii is not None:
                info = doc.accessor_info(ii, f"{pptr}/indices")
                if info["type"] != "SCALAR" or info["componentType"] not in (5121, 5123, 5125) or info["normalized"]:
                    raise doc.error(f"indices must be a SCALAR accessor of unsigned integers (componentType 5121, "
                                    f"5123 or 5125, not normalized), found {info['type']} of componentType "
                                    f"{info['componentType']}", f"/accessors/{ii}")  # fmt: skip
                idx = doc.accessor(ii, f"{pptr}/indices")[:, 0]
                if vcount is not None and (idx.min() < 0 or idx.max() >= vcount):
                    raise doc.error(f"index {int(idx.max())} is out of range for {vcount} vertices", f"/accessors/{ii}")
                item["indices"] = idx
            entry["primitives"].append(item)
            # ---- the SkinnedMesh
            if vcount is None or (skin is None and bind is None) or unskinned:
                continue
            tri = _triangles(doc, mode, idx if idx is not None else np.arange(vcount), pptr)
            if tri is None:
                rd.warn(f"mode{mode}", f"primitives of mode {mode} (points or lines) are not read as meshes")
                continue
            pos = item["positions"]
            nrm = item.get("normals")
            if nrm is None:
                nrm = _smooth_normals(pos, tri)
            uv_key = f"TEXCOORD_{texcoord}"
            uvs = read(uv_key) if uv_key in infos else None
            if skin is not None:
                jnt, wgt = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)
                ib = _inverse_binds(rd, skin, nj)
            else:
                jnt, wgt = np.full((vcount, 1), bind[0], np.int64), np.ones((vcount, 1))
                ib = bind[1]
            try:
                meshes.append(SkinnedMesh(pos, nrm, tri, jnt, wgt, inverse_bind=ib, uvs=uvs, material=material,
                                          name=name, node=i, primitive=p))  # fmt: skip
            except QuatrigError as exc:
                raise doc.error(f"primitive cannot be skinned: {exc}", pptr) from None
        entries.append(entry)
    return entries, meshes
