"""SkinnedMesh → glTF: primitives, skins, materials and textures (validator-clean).

- Meshes that came from one glTF node (same ``node``) become the primitives of one mesh on one
  node again; other meshes get a node each.  Mesh nodes sit at the scene root (glTF ignores a
  skinned mesh node's transform).
- Each distinct set of inverse bind matrices is one skin over every skeleton joint (joints the mesh
  does not use keep identity); translations are multiplied by the file's scale.  A rigid prop (a mesh
  bound 100 % to one joint) is written as a skinned mesh with that one influence: it moves the same.
- K influences become ⌈K/4⌉ JOINTS_n/WEIGHTS_n sets (padded with weight 0); weights are written as
  float32 rows summing to 1 (the largest absorbs the rounding).
- Materials: base colour factor, the texture re-encoded as PNG (Pillow) in the binary buffer,
  alpha mode (cutoff only for MASK), double-sidedness, name; metallic 0 and roughness 0.7 (a matte
  dielectric: quatrig keeps no metallic/roughness data).
"""

from __future__ import annotations

import io
import warnings

import numpy as np

from ...errors import QuatrigError

__all__ = ["write_meshes"]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963


def _unit_normals(mesh) -> np.ndarray:
    """Unit normals; zero ones (glTF requires unit NORMAL) replaced by the smooth normal, else +Y."""
    n = np.array(mesh.normals, dtype=np.float64)
    zero = np.linalg.norm(n, axis=1) < 0.5
    if np.any(zero):
        from ...mesh.body import _smooth_normals

        sm = _smooth_normals(mesh.positions, mesh.indices)
        n[zero] = sm[zero]
        still = np.linalg.norm(n, axis=1) < 0.5
        n[still] = [0.0, 1.0, 0.0]
    n32 = (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
    return n32 / np.linalg.norm(n32, axis=1, keepdims=True)


def _weights32(weights: np.ndarray, joints: np.ndarray, sets: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, 4·sets) float32 weights summing to 1 and matching joints (padding: joint 0, weight 0).

    Influences of weight 0 get joint 0 unless 0 is used with weight > 0 by that vertex … glTF only
    forbids a joint listed twice with non-zero weight, so zero-weight slots are harmless either way.
    """
    v, k = weights.shape
    w = np.zeros((v, 4 * sets), np.float64)
    j = np.zeros((v, 4 * sets), np.int64)
    # merge duplicate joints of one vertex (glTF forbids a repeated joint with weight > 0)
    order = np.argsort(-weights, axis=1, kind="stable")
    ws = np.take_along_axis(weights, order, 1)
    js = np.take_along_axis(joints, order, 1)
    for a in range(1, k):
        for b in range(a):
            dup = (js[:, a] == js[:, b]) & (ws[:, a] > 0)
            ws[dup, b] += ws[dup, a]
            ws[dup, a] = 0.0
    js = np.where(ws > 0, js, 0)
    w[:, :k], j[:, :k] = ws, js
    w32 = w.astype(np.float32)
    w32 /= w32.sum(axis=1, keepdims=True)
    top = np.argmax(w32, axis=1)
    rows = np.arange(v)
    rest = w32.sum(axis=1) - w32[rows, top]
    w32[rows, top] = np.float32(1.0) - rest
    return w32, j


def _have_pillow() -> bool:
    try:
        import PIL  # noqa: F401
    except ImportError:  # pragma: no cover - Pillow comes with the viewer/video extras
        warnings.warn("Pillow is not installed: textures are not written (pip install pillow)", stacklevel=4)
        return False
    return True


def _png(image: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image), "RGBA").save(out, format="PNG", optimize=False)
    return out.getvalue()


def write_meshes(pg, buf, meshes, skeleton, scale: float, title: str, first_node: int) -> dict:
    """glTF objects for ``meshes`` (SkinnedMesh sequence in the clip's units).

    Returns
    -------
    dict with lists ``nodes``, ``meshes``, ``skins``, ``materials``, ``textures``, ``images``,
    ``samplers`` and ``n_vertices``; node indices start at ``first_node``.
    """
    nj = len(skeleton)
    out = {k: [] for k in ("nodes", "meshes", "skins", "materials", "textures", "images", "samplers")}
    out["n_vertices"] = 0
    skin_of: list[tuple[np.ndarray, int]] = []
    mat_of: dict[int, int] = {}
    img_of: dict[int, int] = {}
    groups: list[list] = []
    by_node: dict[int, int] = {}
    for m in meshes:
        if m.node is not None and m.node in by_node:
            groups[by_node[m.node]].append(m)
        else:
            if m.node is not None:
                by_node[m.node] = len(groups)
            groups.append([m])
    jdt = np.uint8 if nj <= 256 else np.uint16
    for g, group in enumerate(groups):
        ib0 = group[0].inverse_bind
        prims = []
        for m in group:
            if int(m.joints.max()) >= nj or m.n_joints > nj:
                raise QuatrigError(f"mesh {m.name!r} refers to joint {int(m.joints.max())} (or has {m.n_joints} "
                                   f"inverse binds) but the skeleton has {nj} joints")  # fmt: skip
            if not np.array_equal(m.inverse_bind, ib0):
                raise QuatrigError(f"meshes of one node ({m.name!r}) must share their inverse bind matrices")
            out["n_vertices"] += m.n_vertices
            sets = (m.n_influences + 3) // 4
            w32, jnt = _weights32(m.weights, m.joints, sets)
            attrs = {
                "POSITION": buf.add((m.positions * scale).astype(np.float32), "VEC3", ARRAY_BUFFER, minmax=True),
                "NORMAL": buf.add(_unit_normals(m), "VEC3", ARRAY_BUFFER),
            }
            if m.uvs is not None:
                attrs["TEXCOORD_0"] = buf.add(m.uvs.astype(np.float32), "VEC2", ARRAY_BUFFER)
            for n in range(sets):
                attrs[f"JOINTS_{n}"] = buf.add(jnt[:, 4 * n : 4 * n + 4].astype(jdt), "VEC4", ARRAY_BUFFER)
                attrs[f"WEIGHTS_{n}"] = buf.add(np.ascontiguousarray(w32[:, 4 * n : 4 * n + 4]), "VEC4", ARRAY_BUFFER)
            idt = np.uint16 if m.n_vertices <= 65535 else np.uint32
            idx = buf.add(m.indices.reshape(-1).astype(idt), "SCALAR", ELEMENT_ARRAY_BUFFER)
            key = id(m.material)
            if key not in mat_of:
                mat_of[key] = _material(pg, buf, m, out, img_of)
            prims.append(pg.Primitive(attributes=pg.Attributes(**attrs), indices=idx, material=mat_of[key], mode=4))
        skin = next((k for a, k in skin_of if np.array_equal(a, ib0)), None)
        if skin is None:
            ibm = np.broadcast_to(np.eye(4), (nj, 4, 4)).copy()
            ibm[: len(ib0)] = ib0
            ibm[:, :3, 3] *= scale
            acc = buf.add(np.transpose(ibm, (0, 2, 1)).astype(np.float32), "MAT4")  # column-major
            sk = pg.Skin(name=skeleton.names[skeleton.roots[0]] if len(skeleton.roots) == 1 else title,
                         joints=list(range(nj)), inverseBindMatrices=acc)  # fmt: skip
            if len(skeleton.roots) == 1:
                sk.skeleton = skeleton.roots[0]
            skin = len(out["skins"])
            out["skins"].append(sk)
            skin_of.append((ib0, skin))
        name = group[0].name or f"{title}_mesh{g}"
        out["meshes"].append(pg.Mesh(name=name, primitives=prims))
        out["nodes"].append(pg.Node(name=name, mesh=len(out["meshes"]) - 1, skin=skin))
    return out


def _material(pg, buf, mesh, out, img_of) -> int:
    mat = mesh.material
    pbr = pg.PbrMetallicRoughness(baseColorFactor=[float(c) for c in mat.base_color], metallicFactor=0.0,
                                  roughnessFactor=0.7)  # fmt: skip
    if mat.texture is not None and mesh.uvs is not None and _have_pillow():
        key = id(mat.texture)
        if key not in img_of:
            data = np.frombuffer(_png(mat.texture), dtype=np.uint8)
            buf.blob.extend(b"\0" * (-len(buf.blob) % 4))
            offset = len(buf.blob)
            buf.blob.extend(data.tobytes())
            buf.views.append(pg.BufferView(buffer=0, byteOffset=offset, byteLength=len(data)))
            out["images"].append(pg.Image(bufferView=len(buf.views) - 1, mimeType="image/png"))
            if not out["samplers"]:
                out["samplers"].append(pg.Sampler(magFilter=9729, minFilter=9987, wrapS=10497, wrapT=10497))
            out["textures"].append(pg.Texture(sampler=0, source=len(out["images"]) - 1))
            img_of[key] = len(out["textures"]) - 1
        pbr.baseColorTexture = pg.TextureInfo(index=img_of[key])
    m = pg.Material(name=mat.name or mesh.name or f"material{len(out['materials'])}", pbrMetallicRoughness=pbr,
                    alphaMode=mat.alpha_mode, doubleSided=mat.double_sided or None)  # fmt: skip
    if mat.alpha_mode == "MASK":
        m.alphaCutoff = mat.alpha_cutoff
    else:
        m.alphaCutoff = None
    out["materials"].append(m)
    return len(out["materials"]) - 1
