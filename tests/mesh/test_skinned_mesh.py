"""SkinnedMesh: construction rules, and LBS / DQS against per-vertex references on small fixtures."""

from __future__ import annotations

import numpy as np
import pytest
from oracle import dqs_per_vertex, lbs_per_vertex, normalized_weights, rigid_dualquats

import quatrig
from quatrig import FrameClip, KeyframeClip, QuatrigError, Skeleton, Track, quat
from quatrig.figures import humanoid
from quatrig.mesh import Material, SkinnedMesh, body_mesh, limb


def random_pose(sk, rng, n=None, spread=0.8):
    shape = (len(sk),) if n is None else (n, len(sk))
    rot = quat.normalize(np.asarray(sk.rest_rotations) + spread * rng.normal(size=shape + (4,)))
    tr = np.broadcast_to(sk.offsets, shape + (3,)) + 0.1 * rng.normal(size=shape + (3,))
    return sk.fk(rot, tr)


def fixture_mesh(rng, k=4, v=60, nj=5, zero_rows=0, scale_rows=True):
    """Random vertices with k influences over nj joints of a chain, bound at a random pose."""
    sk = Skeleton([f"j{i}" for i in range(nj)], [-1, *range(nj - 1)], rng.normal(size=(nj, 3)))
    bind = random_pose(sk, rng)
    pos = rng.normal(size=(v, 3))
    joints = rng.integers(0, nj, size=(v, k))
    weights = rng.random((v, k)) * (rng.random((v, k)) > 0.3)
    if scale_rows:
        weights *= rng.uniform(0.2, 5.0, size=(v, 1))  # unnormalised rows
    weights[:zero_rows] = 0.0
    m = SkinnedMesh.from_bind_pose(pos, rng.normal(size=(v, 3)), [[0, 1, 2]], joints, weights, bind)
    return sk, m, pos, joints, weights


def reference(sk, m, wp, joints, weights, pos):
    x = m.skin_matrices(wp)
    return lbs_per_vertex(x, pos, joints, weights), dqs_per_vertex(rigid_dualquats(x), pos, joints, weights)


# ----------------------------------------------------------------------------- construction
def test_old_positional_order_and_defaults():
    m = SkinnedMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 2]] * 3, [[0, 1, 2]], [[0, 0, 0, 0]] * 3,
                    [[1, 0, 0, 0]] * 3)  # fmt: skip
    assert m.inverse_bind.shape == (1, 4, 4) and np.array_equal(m.inverse_bind[0], np.eye(4))
    assert m.uvs is None and m.name == "" and m.node is None and m.primitive is None
    assert isinstance(m.material, Material) and m.material.alpha_mode == "OPAQUE" and m.material.texture is None
    assert np.allclose(m.normals, [0, 0, 1])  # normalized
    for a in (m.positions, m.normals, m.indices, m.joints, m.weights, m.inverse_bind):
        assert not a.flags.writeable
    assert m.positions.dtype == np.float64 and m.joints.dtype == np.int64 and m.indices.dtype == np.int64


def test_weight_rules():
    w = [[2, 2, 0, 0, 0, 0, 0, 0], [0] * 8, [0.1] * 8, [0, 0, 0, 3, 0, 0, 0, 1]]
    j = [[1, 2, 0, 0, 0, 0, 0, 0], [4, 3, 0, 0, 0, 0, 0, 0], list(range(8)), [0, 0, 0, 5, 0, 0, 0, 6]]
    m = SkinnedMesh(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((0, 3)), j, w)
    assert m.n_influences == 8
    assert np.allclose(m.weights[0, :2], 0.5) and np.allclose(m.weights.sum(1), 1)
    assert m.weights[1].tolist() == [1.0] + [0.0] * 7  # all-zero → 1 on the first influence (joint 4)
    assert np.allclose(m.weights[3, [3, 7]], [0.75, 0.25])
    assert m.pivots.tolist() == [0, 0, 0, 3]
    dup = SkinnedMesh(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((0, 3)), [[1, 2, 1]], [[0.3, 0.4, 0.3]])
    assert dup.pivots.tolist() == [0]  # joint 1 weighs 0.6 in all
    assert np.allclose(normalized_weights(w), m.weights)  # the reference's rule is the same


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"positions": np.zeros((3, 2))}, r"positions of shape \(V, 3\)"),
        ({"normals": np.zeros((2, 3))}, r"normals of shape \(3, 3\)"),
        ({"joints": np.zeros((3, 0))}, r"joints of shape \(3, K\)"),
        ({"weights": np.ones((3, 2))}, r"weights of shape \(3, 1\)"),
        ({"weights": [[1], [np.nan], [1]]}, "weights contain NaN"),
        ({"weights": [[1], [-1], [1]]}, "weights must be ≥ 0, vertex 1"),
        ({"joints": [[0], [-1], [0]]}, "joint indices must be ≥ 0"),
        ({"indices": [[0, 1, 3]]}, "triangle indices must lie in 0..2"),
        ({"positions": [[0, 0, np.inf]] * 3}, "positions contain NaN"),
        ({"inverse_bind": np.eye(4)}, r"inverse_bind of shape \(J, 4, 4\)"),
        ({"inverse_bind": np.zeros((1, 4, 4))}, "not affine"),
        ({"inverse_bind": np.eye(4)[None], "joints": [[0], [1], [0]]}, "joints refer to joint 1"),
        ({"uvs": np.zeros((3, 3))}, r"uvs of shape \(3, 2\)"),
        ({"material": "red"}, "expected material as a Material"),
        ({"node": -1}, "node must be an index"),
    ],
)
def test_construction_errors_name_the_argument(change, match):
    args = {"positions": np.zeros((3, 3)), "normals": np.zeros((3, 3)), "indices": [[0, 1, 2]],
            "joints": [[0], [0], [0]], "weights": [[1], [1], [1]]}  # fmt: skip
    args.update(change)
    with pytest.raises(QuatrigError, match=match):
        SkinnedMesh(**args)


def test_material_rules():
    assert Material(texture=np.zeros((2, 2, 3), np.uint8)).texture[0, 0].tolist() == [0, 0, 0, 255]
    for kw, match in [({"base_color": (2, 0, 0, 1)}, "base_color"), ({"alpha_mode": "CUT"}, "alpha_mode"),
                      ({"texture": np.zeros((2, 2, 4))}, "uint8"), ({"alpha_cutoff": -1}, "alpha_cutoff")]:  # fmt: skip
        with pytest.raises(QuatrigError, match=match):
            Material(**kw)


def test_replace_and_scaled(rng):
    sk, m, *_ = fixture_mesh(rng)
    wp = random_pose(sk, rng, 3)
    s = m.scaled(100.0)
    wp100 = quatrig.WorldPose(wp.rotations, wp.positions * 100)
    assert np.allclose(s.deform(wp100), 100 * m.deform(wp))
    assert np.allclose(s.deform(wp100, "dqs"), 100 * m.deform(wp, "dqs"))
    assert m.replace(name="x").name == "x"
    with pytest.raises(QuatrigError, match="unknown SkinnedMesh field"):
        m.replace(colour=1)


# ----------------------------------------------------------------------------- skinning vs references
@pytest.mark.parametrize("k", [1, 2, 4, 8])
def test_lbs_and_dqs_match_per_vertex_references(rng, k):
    sk, m, pos, joints, weights = fixture_mesh(rng, k=k, zero_rows=3)
    wp = random_pose(sk, rng, 4)
    lbs = m.deform(wp)
    dqs = m.deform(wp, "dqs")
    for f in range(4):
        one = quatrig.WorldPose(wp.rotations[f], wp.positions[f])
        ref_l, ref_d = reference(sk, m, one, joints, weights, pos)
        assert np.allclose(lbs[f], ref_l, atol=1e-12)
        assert np.allclose(dqs[f], ref_d, atol=1e-10)


def test_two_joint_cylinder_bind_pose_and_rigid_motion():
    sk, m = limb(sides=12, rings=9)
    rest = sk.fk()
    for method in ("lbs", "dqs"):
        assert np.allclose(m.deform(rest, method), m.positions, atol=1e-12)
    # moving the whole limb rigidly moves every vertex rigidly, with both methods
    q = quat.from_axis_angle([0.3, 1, 0.2], 1.1)
    wp = sk.fk(np.stack([q, [1, 0, 0, 0]]), sk.offsets + [[1, 2, 3], [0, 0, 0]])
    want = quat.rotate(q, m.positions) + [1, 2, 3]
    for method in ("lbs", "dqs"):
        p, n = m.deform(wp, method, normals=True)
        assert np.allclose(p, want, atol=1e-12)
        assert np.allclose(n, quat.rotate(q, m.normals), atol=1e-12)


def test_dqs_differs_from_lbs_where_it_should():
    sk, m = limb(sides=16, rings=17)
    rot = np.tile(sk.rest_rotations, (1, 1, 1))
    rot[0, 1] = quat.from_axis_angle([1, 0, 0], np.radians(150))
    wp = sk.fk(rot)
    lbs, dqs = m.deform(wp)[0], m.deform(wp, "dqs")[0]
    mid = np.abs(m.positions[:, 0] - 1.0) < 0.07
    r_lbs = np.linalg.norm(lbs[mid, 1:], axis=1)
    r_dqs = np.linalg.norm(dqs[mid, 1:], axis=1)
    assert r_lbs.max() < 0.25 * 0.5 and np.allclose(r_dqs, 0.25, atol=1e-9)  # LBS pinches, DQS keeps the radius


def test_normals_follow_the_blend(rng):
    sk, m, pos, joints, weights = fixture_mesh(rng, k=4)
    wp = random_pose(sk, rng, 2)
    _, n_l = m.deform(wp, "lbs", normals=True)
    _, n_d = m.deform(wp, "dqs", normals=True)
    x = m.skin_matrices(wp)
    w = m.weights
    for f in range(2):
        for v in range(0, m.n_vertices, 7):
            a = sum(w[v, i] * x[f, joints[v, i], :3, :3] for i in range(4))
            want = a @ m.normals[v]
            assert np.allclose(n_l[f, v], want / np.linalg.norm(want), atol=1e-12)
    assert np.allclose(np.linalg.norm(n_d, axis=-1), 1)


def test_scale_in_inverse_binds_is_handled(rng):
    """A unit scale in every B_j (cm mesh, m skeleton) changes nothing; per-joint non-uniform scale is two-phase."""
    sk, m, pos, joints, weights = fixture_mesh(rng, k=3)
    s = np.diag([0.01, 0.01, 0.01, 1.0])
    ib = m.inverse_bind @ s  # vertices in cm, skeleton in m
    cm = m.replace(positions=m.positions * 100, inverse_bind=ib)
    rest_bind = quatrig.WorldPose(*_bind_pose_of(m))
    assert np.allclose(cm.deform(rest_bind, "dqs"), m.positions, atol=1e-12)
    wp = random_pose(sk, rng, 3)
    assert np.allclose(cm.deform(wp, "dqs"), m.deform(wp, "dqs"), atol=1e-12)
    assert np.allclose(cm.deform(wp), m.deform(wp), atol=1e-12)
    assert cm.skin_dualquats(wp).shape == (3, len(sk), 8)
    # non-uniform, different per joint: v̂ = Σ w S v first (phase 1), then DQS of the rigid parts
    ns = np.array([np.diag([1 + 0.2 * j, 1, 1 - 0.1 * j, 1]) for j in range(len(sk))])
    odd = m.replace(inverse_bind=m.inverse_bind @ ns)
    _, res, rigid = odd._bind_split()
    assert not rigid
    rigid_x = odd.skin_dualquats(wp)
    for f in range(3):
        s_blend = np.einsum("vk,vkab->vab", odd.weights, res[joints])
        v_hat = np.einsum("vab,vb->va", s_blend, pos)
        want = dqs_per_vertex(rigid_x[f], v_hat, joints, weights)
        assert np.allclose(odd.deform(quatrig.WorldPose(wp.rotations[f], wp.positions[f]), "dqs"), want, atol=1e-10)
    assert np.allclose(odd.skin_matrices(wp), _matrices(wp) @ odd.inverse_bind)  # LBS uses M·B as it is
    # what a GPU DQS needs: the palette and the phase-1 vertices give deform()'s answer
    p_hat, _ = odd.dqs_bind_vertices()
    assert not odd.rigid_bind and cm.rigid_bind is False and m.rigid_bind
    want = dqs_per_vertex(rigid_x[0], p_hat, joints, weights)
    assert np.allclose(odd.deform(quatrig.WorldPose(wp.rotations[0], wp.positions[0]), "dqs"), want, atol=1e-10)


def _bind_pose_of(m):
    inv = np.linalg.inv(m.inverse_bind)
    return quat.from_matrix(inv[:, :3, :3]), inv[:, :3, 3]


def _matrices(wp):
    out = np.zeros(wp.rotations.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat.to_matrix(wp.rotations)
    out[..., :3, 3] = wp.positions
    out[..., 3, 3] = 1
    return out


def test_batches_dtype_and_out(rng):
    sk, m, *_ = fixture_mesh(rng)
    wp = random_pose(sk, rng, 6)
    wp2 = quatrig.WorldPose(wp.rotations.reshape(2, 3, -1, 4), wp.positions.reshape(2, 3, -1, 3))
    for method in ("lbs", "dqs"):
        flat = m.deform(wp, method)
        assert np.allclose(m.deform(wp2, method).reshape(flat.shape), flat)
        p32, n32 = m.deform(wp2, method, normals=True, dtype=np.float32)
        assert p32.dtype == n32.dtype == np.float32 and p32.shape == (2, 3, m.n_vertices, 3)
        assert np.allclose(p32.reshape(flat.shape), flat, atol=1e-5)
        out = np.empty((6, m.n_vertices, 3))
        assert m.deform(wp, method, out=out) is out and np.allclose(out, flat)
        outs = (np.empty((6, m.n_vertices, 3), np.float32), np.empty((6, m.n_vertices, 3), np.float32))
        got = m.deform(wp, method, normals=True, dtype=np.float32, out=outs)
        assert got[0] is outs[0] and got[1] is outs[1]
    with pytest.raises(QuatrigError, match="method must be"):
        m.deform(wp, "slerp")
    with pytest.raises(QuatrigError, match="dtype must be"):
        m.deform(wp, dtype=np.int32)
    with pytest.raises(QuatrigError, match="out as a C-contiguous"):
        m.deform(wp, out=np.empty((6, m.n_vertices, 3), np.float32))
    with pytest.raises(QuatrigError, match="world_pose has 2 joints"):
        m.deform(quatrig.WorldPose(wp.rotations[..., :2, :], wp.positions[..., :2, :]))
    with pytest.raises(QuatrigError, match="expected world_pose as a WorldPose"):
        m.deform(np.zeros((5, 4)))


def test_body_mesh_is_a_skinned_mesh_bound_to_the_rest_pose():
    sk = humanoid()
    body = body_mesh(sk)
    assert body.inverse_bind.shape == (len(sk), 4, 4) and body.name == "body"
    for method in ("lbs", "dqs"):
        assert np.allclose(body.deform(sk.fk(), method), body.positions, atol=1e-12)
    # BVH motion gets a body: deform a loaded BVH clip's frames
    from support import FIXTURES

    bvhs = sorted(FIXTURES.glob("*.bvh"))
    if bvhs:
        clip = quatrig.load(bvhs[0])
        b = body_mesh(clip.skeleton)
        p = b.deform(clip.fk(clip.frame_times[:5]), "dqs")
        assert p.shape == (min(5, len(clip.frame_times)), b.n_vertices, 3) and np.all(np.isfinite(p))


def test_clip_meshes_are_kept_by_clip_operations():
    sk = humanoid()
    body = body_mesh(sk)
    rot = np.tile(sk.rest_rotations, (10, 1, 1))
    fc = FrameClip(sk, rot, meshes=[body])
    kc = KeyframeClip(sk, {"Hips": Track([0, 1], [[1, 0, 0, 0], [0, 0, 1, 0]])}, meshes=(body,))
    assert fc.meshes == (body,) and kc.meshes == (body,)
    assert FrameClip(sk, rot).meshes == ()
    for c in (fc, kc):
        for derived in (c.slice(0.05, 0.2), c.resample(12), c.to_frames(), c.reverse(), c.scale_time(2), c.shift(1),
                        c.then(c)):  # fmt: skip
            assert derived.meshes == (body,), derived
    assert fc.frames(slice(2, 5)).meshes == (body,)
    assert KeyframeClip.from_frames(fc).meshes == (body,)
    with pytest.raises(QuatrigError, match=r"meshes\[0\] is a str"):
        FrameClip(sk, rot, meshes=["body"])


def test_limit_influences(rng):
    sk, m, *_ = fixture_mesh(rng, k=8, zero_rows=2)
    wp = random_pose(sk, rng, 2)
    same = m.limit_influences(8)
    assert np.allclose(same.deform(wp), m.deform(wp)) and np.allclose(same.deform(wp, "dqs"), m.deform(wp, "dqs"))
    four = m.limit_influences(4)
    assert four.n_influences == 4 and np.allclose(four.weights.sum(1), 1)
    for v in range(m.n_vertices):  # the 4 largest (merged) weights, renormalized
        merged = {}
        for jj, ww in zip(m.joints[v], m.weights[v], strict=True):
            merged[jj] = merged.get(jj, 0.0) + ww
        top = sorted(merged.items(), key=lambda t: -t[1])[:4]
        total = sum(w for _, w in top)
        got = {jj: ww for jj, ww in zip(four.joints[v], four.weights[v], strict=True) if ww > 0}
        assert got.keys() == {jj for jj, w in top if w > 0}
        assert all(abs(got[jj] - w / total) < 1e-12 for jj, w in top if w > 0)
    assert m.limit_influences(10).n_influences == 10
    with pytest.raises(QuatrigError, match="k must be"):
        m.limit_influences(0)
