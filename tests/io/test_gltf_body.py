"""The generated body stays on the skeleton: skinned at sampled frames, every vertex is near a bone.

The skinning here is our own linear blend (Σ w · W_j · IBM_j · v) with the inverse bind
matrices and mesh attributes the written file holds, and joint world matrices from FK of
the clip read back.  Bones leaving a *static* root (no rotation, no translation over the
clip: a locator such as Bandai-Namco's ``joint_Root``) are not body: they are defined here
from the animation, independently of the mesh generator's skeleton-only test.
"""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig import Skeleton
from quatrig.figures import humanoid
from quatrig.mesh import body_mesh, locator_joints
from quatrig.quat import to_matrix
from support import corpus_files

NAMES = ("bandainamco_dataset-2_walk_elderly_004.bvh", "bandainamco_dataset-1_dance-short_normal_001.bvh",
         "bandainamco_dataset-1_bow_normal_001.bvh", "bvh11_cmu_131_01.bvh", "games105_lab1_walk60.bvh",
         "games105_labS_mixamo_motion.bvh", "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh",
         "bvhtoolbox_walk01.bvh")  # fmt: skip
FILES = [p for p in corpus_files("bvh", "*.bvh") if p.name in NAMES]


def _static_roots(clip) -> set[int]:
    sk = clip.skeleton
    out = set()
    for r in sk.roots:
        rot = clip.rotations[:, r]
        still = np.all(np.abs(np.abs(rot @ sk.rest_rotations[r]) - 1) < 1e-9)
        if still and np.allclose(clip.translations[:, r], sk.offsets[r], atol=1e-9) and len(sk.children(r)) == 1:
            out.add(r)
    return out


def _point_segment_distance(v, a, b):
    """(V,) distance of each point v (V, 3) to the nearest of the segments a→b (S, 3)."""
    d = b - a
    dd = np.maximum(np.einsum("sk,sk->s", d, d), 1e-30)
    u = np.clip(np.einsum("vsk,sk->vs", v[:, None] - a[None], d) / dd, 0, 1)
    closest = a[None] + u[..., None] * d[None]
    return np.sqrt(((v[:, None] - closest) ** 2).sum(-1)).min(axis=1)


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_skinned_body_stays_on_the_bones(tmp_path, path):
    src = quatrig.load(path)
    static = _static_roots(src)
    quatrig.save(src, tmp_path / "x.glb")
    back = quatrig.load(tmp_path / "x.glb")
    g = back.metadata["gltf"]
    prim = g["meshes"][0]["primitives"][0]
    skin = g["skins"][0]
    ibm = skin["inverse_bind_matrices"]  # (n, 4, 4) in skin order
    lut = np.asarray(skin["joints"])  # skin slot → skeleton index
    slot_of = np.empty(len(back.skeleton), np.int64)
    slot_of[lut] = np.arange(len(lut))
    sk = back.skeleton
    body_bones = [j for j in range(len(sk)) if sk.parents[j] >= 0 and sk.index(sk.names[sk.parents[j]]) not in
                  {sk.index(src.skeleton.names[r]) for r in static}]  # fmt: skip
    assert body_bones
    v_bind = np.concatenate([prim["positions"], np.ones((len(prim["positions"]), 1))], axis=1)
    frames = np.linspace(0, len(src) - 1, 4).round().astype(int)
    times = src.frame_times[frames]
    wp = back.fk(times)
    for k in range(len(times)):
        world = np.zeros((len(sk), 4, 4))
        world[:, :3, :3] = to_matrix(wp.rotations[k])
        world[:, :3, 3] = wp.positions[k]
        world[:, 3, 3] = 1
        skinning = world[lut] @ ibm  # (n, 4, 4) per skin slot
        jt = slot_of[prim["joints"]]  # skeleton index → slot
        m = np.einsum("vi,vikl->vkl", prim["weights"], skinning[jt])
        v = np.einsum("vkl,vl->vk", m, v_bind)[:, :3]
        pos = wp.positions[k]
        body = sorted({*body_bones, *(int(sk.parents[j]) for j in body_bones)})
        height = np.ptp(pos[body], axis=0).max()
        dist = _point_segment_distance(v, pos[sk.parents[body_bones]], pos[body_bones])
        # the trunk of a biped reaches 0.12 H from its spine (hips, chest): 0.2 of this pose's extent
        assert dist.max() <= 0.2 * height, (path.name, int(frames[k]), float(dist.max()), float(height))


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_body_thickness_follows_the_body_not_a_locator(path):
    """Radii scale with the figure: in the rest pose every vertex lies within 0.13 × the body extent of a bone
    (a biped's trunk, 0.19 H wide at the hips, reaches 0.12 H from the spine; a capsule 0.045 H)."""
    src = quatrig.load(path)
    sk = src.skeleton
    static = _static_roots(src)
    assert set(locator_joints(sk)) == static, (path.name, locator_joints(sk), static)
    body = [j for j in range(len(sk)) if j not in static]
    bones = [j for j in body if sk.parents[j] >= 0 and sk.parents[j] not in static]
    world = sk.fk().positions
    extent = np.ptp(world[body], axis=0).max()
    m = body_mesh(sk)
    dist = _point_segment_distance(m.positions, world[sk.parents[bones]], world[bones])
    assert dist.max() <= 0.13 * extent, (float(dist.max()), float(extent))
    assert not np.isin(m.joints[m.weights > 0], list(static)).any()  # nothing is bound to the locator


def test_locator_root_added_to_a_figure_changes_nothing():
    """A humanoid under a static root 4 m away gets exactly the humanoid's body."""
    sk = humanoid()
    loc = Skeleton(
        ["root", *sk.names], [-1, *(sk.parents + 1)], [[0, 0, 0], sk.offsets[0] + [0, 0, -4.0], *sk.offsets[1:]]
    )
    assert locator_joints(loc) == [0]
    a, b = body_mesh(sk), body_mesh(loc)
    assert a.n_vertices == b.n_vertices
    assert np.allclose(b.positions, a.positions + [0, 0, -4.0])
    assert np.allclose(b.weights, a.weights, atol=1e-9)
    used = a.weights > 1e-9
    assert np.array_equal(b.joints[used], a.joints[used] + 1)


def test_a_rig_lying_at_rest_is_written_with_its_body_bound_in_the_first_frame(tmp_path):
    """Bandai-Namco rigs lie along X at rest: the writer binds the body in the first frame, as the renderer does."""
    from quatrig.mesh import body_for
    from quatrig.skeleton.skeleton import WorldPose

    files = corpus_files("bvh", "bandainamco_dataset-2_walk_elderly_004.bvh")
    if not files:
        pytest.skip("corpus Bandai-Namco walk absent")
    clip = quatrig.load(files[0]).frames(slice(0, 20))
    wp = clip.fk([clip.start])
    want = body_for(clip.skeleton, WorldPose(wp.rotations[0], wp.positions[0]))
    assert want.n_vertices != body_mesh(clip.skeleton).n_vertices  # the plan's body, not the capsules
    out = tmp_path / "bn.glb"
    quatrig.save(clip, out, scale=0.01)
    back = quatrig.load(out)
    (mesh,) = back.meshes
    assert mesh.n_vertices == want.n_vertices
    got = mesh.deform(back.fk([back.start]))[0]  # metres; the body as generated, in the first frame
    np.testing.assert_allclose(got, want.positions * 0.01, atol=1e-5)
