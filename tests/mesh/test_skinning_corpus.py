"""LBS and DQS of the Khronos sample characters against independent per-vertex references.

The references (tests/mesh/oracle.py) parse the glTF themselves, sample the animation channels
themselves, build node world matrices with full T·R·S and apply the glTF skinning formula (LBS) or
Kavan's DLB (DQS) one vertex at a time.  quatrig's side: ``quatrig.load`` → ``clip.meshes`` →
``mesh.deform(clip.fk(times))``, i.e. the reader's node folding, the inverse binds mapped to
skeleton joints, FK and the kernels.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from oracle import GltfFile, dqs_per_vertex, lbs_per_vertex, rigid_dualquats

import quatrig
from support import CORPUS

CASES = [("CesiumMan.glb", 0), ("Fox.glb", 0), ("Fox.glb", 1), ("Fox.glb", 2), ("RiggedFigure.glb", 0),
         ("RiggedSimple.glb", 0), ("SimpleSkin.gltf", 0)]  # fmt: skip
#: float32 inverse bind matrices are orthonormal to ~1e-7 only: the references and quatrig take the
#: nearest rotation differently (scipy vs a polar split), which moves DQS vertices by about that
TOL = {"lbs": 1e-6, "dqs": 2e-6}


@pytest.fixture(scope="module")
def loaded():
    cache = {}

    def get(name, animation):
        path = CORPUS / "gltf" / name
        if not path.is_file():
            pytest.skip(f"corpus file {path} not found")
        if (name, animation) not in cache:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cache[name, animation] = (quatrig.load(path, animation=animation), GltfFile(path))
        return cache[name, animation]

    return get


@pytest.mark.parametrize(("name", "animation"), CASES)
def test_corpus_skinning_matches_the_references(loaded, name, animation):
    clip, ref = loaded(name, animation)
    assert clip.meshes, "the skinned primitive is read into clip.meshes"
    mesh = clip.meshes[0]
    pos, joints, weights, skin = ref.skinned_primitive(mesh.node, mesh.primitive)
    assert np.allclose(mesh.positions, pos) and mesh.n_influences == joints.shape[1]
    times = np.linspace(clip.start, clip.end, 4)[:3] + [0.0, 0.013, 0.031]  # keys and between keys
    wp = clip.fk(times)
    got = {"lbs": mesh.deform(wp), "dqs": mesh.deform(wp, "dqs")}
    got32 = mesh.deform(wp, "dqs", dtype=np.float32)
    nrm = {m: mesh.deform(wp, m, normals=True)[1] for m in ("lbs", "dqs")}
    some = np.unique(np.linspace(0, len(pos) - 1, 500).astype(int))  # the references are slow: 500 vertices
    p, j, w = pos[some], joints[some], weights[some]
    extent = float(np.ptp(pos, axis=0).max())
    for f, t in enumerate(times):
        x = ref.skin_matrices(skin, animation, float(t))
        want = {"lbs": lbs_per_vertex(x, p, j, w), "dqs": dqs_per_vertex(rigid_dualquats(x), p, j, w)}
        for method in ("lbs", "dqs"):
            err = np.abs(got[method][f, some] - want[method]).max() / extent
            assert err < TOL[method], (name, animation, t, method, err)
        # normals: the reference skins the file's normals, normalized as SkinnedMesh stores them
        n_file = mesh.normals[some]
        _, n_lbs = lbs_per_vertex(x, p, j, w, normals=n_file)
        _, n_dqs = dqs_per_vertex(rigid_dualquats(x), p, j, w, normals=n_file)
        assert np.abs(nrm["lbs"][f, some] - n_lbs).max() < 1e-5
        assert np.abs(nrm["dqs"][f, some] - n_dqs).max() < 1e-5
        assert np.abs(got32[f, some] - want["dqs"]).max() / extent < 1e-5
    # the character moves: not the bind pose at every time
    assert np.abs(got["lbs"] - pos).max() > 1e-3 * float(np.ptp(pos, axis=0).max())
