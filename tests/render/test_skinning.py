"""GPU skinning: the drawing vertex shader, read back by transform feedback, against the CPU formulas.

The CPU truth is an independent numpy per-vertex implementation written here (glTF LBS; Kavan 2008 DQS with
signs aligned to the largest-weight influence, quaternions from scipy), and ``mesh.deform`` when the mesh
has it.  GPU floats are 32-bit: agreement is asked to 1e-5 of the mesh's extent.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quatrig
from quatrig.render import skinning
from quatrig.render.skinned import SkinnedMeshDrawer
from quatrig.skeleton import Skeleton
from quatrig.skeleton.skeleton import WorldPose
from support import corpus_files

pytestmark = pytest.mark.gl

REL = 1e-5


@pytest.fixture(scope="module")
def drawer(gl_ctx):
    with gl_ctx:  # other test modules make their own contexts current
        d = SkinnedMeshDrawer(gl_ctx)
        yield d
        d.release()


# ------------------------------------------------------------------ independent CPU references
def _normals(mesh) -> np.ndarray:
    from quatrig.render.skinned import mesh_normals

    n = getattr(mesh, "normals", None)
    return mesh_normals(mesh.positions, mesh.indices) if n is None else np.array(n, dtype=np.float64)


def _cpu_lbs(mesh, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Σ wᵢ Sᵢ v, and the blended 3×3 applied to n (renormalised, as three.js), vertex by vertex (vectorised)."""
    j, w = np.asarray(mesh.joints), np.asarray(mesh.weights, dtype=np.float64)
    w = w / w.sum(axis=1, keepdims=True)
    blend = np.einsum("vk,vkab->vab", w, m[j])
    p = np.einsum("vab,vb->va", blend[:, :3, :3], mesh.positions) + blend[:, :3, 3]
    n = np.einsum("vab,vb->va", blend[:, :3, :3], _normals(mesh))
    return p, n / np.linalg.norm(n, axis=1, keepdims=True)


def _cpu_dqs(mesh, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kavan 2008 per vertex: dual quaternions of the rigid skin matrices, signs against the largest weight."""
    j, w = np.asarray(mesh.joints), np.asarray(mesh.weights, dtype=np.float64)
    w = w / w.sum(axis=1, keepdims=True)
    xyzw = Rotation.from_matrix(m[:, :3, :3]).as_quat()
    r = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)  # (J, 4) w, x, y, z

    def qmul(a, b):
        aw, av, bw, bv = a[..., :1], a[..., 1:], b[..., :1], b[..., 1:]
        return np.concatenate([aw * bw - np.sum(av * bv, -1, keepdims=True), aw * bv + bw * av + np.cross(av, bv)], -1)

    t = np.concatenate([np.zeros((len(m), 1)), m[:, :3, 3]], axis=1)
    d = 0.5 * qmul(t, r)
    rv, dv = r[j], d[j]  # (V, K, 4)
    pivot = rv[np.arange(len(j)), np.argmax(w, axis=1)]
    s = np.where(np.einsum("vki,vi->vk", rv, pivot) < 0, -1.0, 1.0)
    br = np.einsum("vk,vki->vi", w * s, rv)
    bd = np.einsum("vk,vki->vi", w * s, dv)
    ln = np.linalg.norm(br, axis=1, keepdims=True)
    br, bd = br / ln, bd / ln
    rot = Rotation.from_quat(np.concatenate([br[:, 1:], br[:, :1]], axis=1))
    conj = br * [1, -1, -1, -1]
    trans = 2.0 * qmul(bd, conj)[:, 1:]
    return rot.apply(np.array(mesh.positions)) + trans, rot.apply(_normals(mesh))


def _palette(mesh, wp):
    m = skinning.mesh_skin_matrices(mesh, wp)
    return m, skinning.palette_texels(m, skinning.mesh_skin_dualquats(mesh, wp, m))


def _is_rigid(mesh) -> bool:
    lin = np.asarray(mesh.inverse_bind)[:, :3, :3]
    return bool(np.allclose(np.einsum("jba,jbc->jac", lin, lin), np.eye(3), atol=1e-6))


def _check(drawer, mesh, wp, methods=("lbs", "dqs")) -> None:
    m, pal = _palette(mesh, wp)
    extent = float(np.ptp(np.asarray(mesh.positions), axis=0).max())
    for method in methods:
        gp, gn = drawer.capture(mesh, pal, dqs=method == "dqs")
        refs = []
        if method == "lbs" or _is_rigid(mesh):
            refs.append((_cpu_lbs if method == "lbs" else _cpu_dqs)(mesh, m))
        if hasattr(mesh, "deform"):
            refs.append(mesh.deform(wp, method=method, normals=True))
        assert refs
        for rp, rn in refs:
            err = np.abs(gp - rp).max() / extent
            assert err < REL, (method, err)
            assert np.abs(gn - rn).max() < 2e-4, method


# ------------------------------------------------------------------ fixtures of our own
def _chain(n: int = 8, length: float = 2.0) -> Skeleton:
    names = [f"j{k}" for k in range(n)]
    offsets = [[0.0, 0.0, 0.0]] + [[0.0, length / n, 0.0]] * (n - 1)
    return Skeleton(names, list(range(-1, n - 1)), offsets)


def _cylinder_mesh(sk: Skeleton, k: int = 8, zero_rows: int = 5, seed: int = 1):
    """A tube along the chain; every vertex has ``k`` influences, unnormalised, some rows all zero."""
    from quatrig.mesh import capsule

    pos, nrm, tri, along = capsule([0, 0, 0], [0, 2.0, 0], 0.2, sides=16, segments=16)
    rng = np.random.default_rng(seed)
    near = np.clip(np.round(along * (len(sk) - 1)), 0, len(sk) - 1).astype(int)
    joints = (near[:, None] + np.arange(k)[None, :] - k // 2) % len(sk)
    weights = rng.uniform(0.0, 3.0, (len(pos), k)) * np.exp(-0.5 * (np.arange(k) - k // 2) ** 2)[None, :]
    weights[rng.choice(len(pos), zero_rows, replace=False)] = 0.0
    return quatrig.mesh.SkinnedMesh(pos, nrm, tri, joints, weights)


def _random_pose(sk: Skeleton, n: int, seed: int = 0) -> WorldPose:
    rng = np.random.default_rng(seed)
    rot = Rotation.random(n * len(sk), random_state=seed).as_quat().reshape(n, len(sk), 4)
    rot = np.concatenate([rot[..., 3:], rot[..., :3]], axis=-1)
    tr = np.broadcast_to(sk.offsets, (n, len(sk), 3)).copy()
    tr[:, 0] = rng.normal(size=(n, 3))
    return sk.fk(sk.rest_pose((n,))._replace(rotations=rot, translations=tr))


def test_eight_unnormalised_influences_and_zero_rows(drawer):
    sk = _chain()
    mesh = _cylinder_mesh(sk)
    j, w = skinning.influence_sets(mesh.joints, mesh.weights)
    assert j.shape[1] == 8 and np.allclose(w.sum(1), 1, atol=1e-6)  # two sets of 4
    wps = _random_pose(sk, 3)
    for t in range(3):
        _check(drawer, mesh, WorldPose(wps.rotations[t], wps.positions[t]))


def test_the_generated_body_in_the_wave_demo(drawer):
    from quatrig.anim.demos import wave

    clip = wave(fps=10)
    mesh = skinning.body_of(clip.skeleton)
    for t in (0.0, 2.5, 4.0):
        wp = clip.fk([t])
        _check(drawer, mesh, WorldPose(wp.rotations[0], wp.positions[0]))


def test_dqs_gpu_differs_from_lbs_where_it_should(drawer):
    """Twisted 179°: LBS pinches the elbow ring, the shader's DQS does not (same palette, switch only)."""
    from quatrig.render.twist import arm_mesh, arm_skeleton

    sk = arm_skeleton()
    mesh = arm_mesh(sk)
    rot = np.tile(sk.rest_rotations, (1, 1))
    rot[1] = [np.cos(np.radians(89.5)), np.sin(np.radians(89.5)), 0.0, 0.0]
    wp = sk.fk(sk.rest_pose()._replace(rotations=rot))
    _, pal = _palette(mesh, wp)
    ring = np.abs(np.asarray(mesh.positions)[:, 0] - 0.5) < 0.02  # vertices around the elbow
    radius = {}
    for method in ("lbs", "dqs"):
        p, _ = drawer.capture(mesh, pal, dqs=method == "dqs")
        radius[method] = float(np.median(np.linalg.norm(p[ring][:, 1:], axis=1)))
    assert radius["lbs"] < 0.1 * 0.09 and abs(radius["dqs"] - 0.09) < 0.002, radius


CORPUS = {p.name: p for p in corpus_files("gltf")}


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb"])
def test_corpus_meshes_gpu_equals_cpu(drawer, name):
    if name not in CORPUS:
        pytest.skip(f"{name} is not in the corpus")
    clips = quatrig.load(CORPUS[name], animation="all")
    for clip in clips[:3]:
        meshes = list(clip.meshes)
        assert meshes, f"{name} has no skinned mesh"
        for t in np.linspace(clip.start, clip.end, 3):
            wp = clip.fk([t])
            for mesh in meshes:
                _check(drawer, mesh, WorldPose(wp.rotations[0], wp.positions[0]))


def test_influence_sets_keep_every_weighted_joint():
    """Sorted, renormalised, zero columns dropped, padded to 4: the same weighted joint sums as the input."""
    rng = np.random.default_rng(3)
    joints = rng.integers(0, 30, (200, 11))
    weights = rng.uniform(0, 1, (200, 11)) * (rng.uniform(size=(200, 11)) < 0.6)
    weights[:, 7] = 0.0  # a column unused everywhere
    weights[5] = 0.0  # a vertex with no weight: its first joint, weight 1
    j, w = skinning.influence_sets(joints, weights)
    assert j.dtype == np.int32 and w.dtype == np.float32 and j.shape[1] % 4 == 0 and j.shape[1] <= 12
    assert np.all(np.diff(w, axis=1) <= 0)  # largest first
    values = rng.normal(size=30)
    expect = np.sum(weights * values[joints], axis=1) / np.maximum(weights.sum(1), 1e-300)
    zero = weights.sum(1) == 0  # row 5, and any other the random draw left empty
    expect[zero] = values[joints[zero, 0]]
    assert np.allclose(np.sum(w * values[j], axis=1), expect, atol=1e-6)
    # the pivot (influence 0) is the first largest weight, as mesh.pivots
    first_max = np.argmax(np.where(weights.sum(1, keepdims=True) > 0, weights, np.eye(11)[0]), axis=1)
    assert np.array_equal(j[:, 0], joints[np.arange(200), first_max])


# ------------------------------------------------------------------ instanced: one draw call, each in its own pose
def _placements(n: int, seed: int = 4) -> np.ndarray:
    """(n, 4, 4) offsets and uniform scales, as the scene places its characters."""
    rng = np.random.default_rng(seed)
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] *= rng.uniform(0.5, 2.0, n)[:, None, None]
    m[:, :3, 3] = rng.normal(scale=3.0, size=(n, 3))
    return m


def _check_instances(drawer, mesh, wp: WorldPose, models: np.ndarray) -> None:
    """Every instance of one instanced call equals the CPU ``deform`` of its own pose, then its placement."""
    m = skinning.mesh_skin_matrices(mesh, wp)
    pal = skinning.palette_texels(m, skinning.mesh_skin_dualquats(mesh, wp, m))
    extent = float(np.ptp(np.asarray(mesh.positions), axis=0).max()) * float(np.max(models[:, 0, 0]))
    for method in ("lbs", "dqs"):
        gp, gn = drawer.capture_instances(mesh, pal, dqs=method == "dqs", models=models)
        cp, cn = mesh.deform(wp, method=method, normals=True)
        want = np.einsum("nab,nvb->nva", models[:, :3, :3], cp) + models[:, None, :3, 3]
        assert gp.shape == want.shape
        err = np.abs(gp - want).max(axis=(1, 2)) / extent
        assert np.all(err < 2 * REL), (method, err)
        assert np.abs(gn - cn).max() < 2e-4, method  # uniform scales: the unit normals are the CPU's
        # and the poses really differ: an instance with another's palette would fail
        assert np.abs(want[0] - want[1] + models[1, :3, 3] - models[0, :3, 3]).max() / extent > 100 * REL
        # the CPU kernels a software renderer skins with instead (float32, the shader's very inputs)
        kp, kn = drawer.cpu_skin(drawer.gpu(mesh), list(pal), dqs=method == "dqs")
        assert kp.dtype == np.float32 and kp.shape == cp.shape
        unit = extent / float(np.max(models[:, 0, 0]))
        assert np.abs(kp - cp).max() / unit < 2 * REL, method
        assert np.abs(kn - cn).max() < 2e-4, method


def test_instances_in_their_own_poses_equal_the_cpu_deform(drawer):
    """Two influence sets, unnormalised weights; 50 instances: more than one call (MAX_INSTANCES = 48)."""
    sk = _chain()
    mesh = _cylinder_mesh(sk)
    n = skinning.MAX_INSTANCES + 2
    _check_instances(drawer, mesh, _random_pose(sk, n, seed=5), _placements(n))


@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedFigure.glb"])
def test_corpus_instances_in_their_own_poses_equal_the_cpu_deform(drawer, name):
    if name not in CORPUS:
        pytest.skip(f"{name} is not in the corpus")
    clip = quatrig.load(CORPUS[name])
    wp = clip.fk(np.linspace(clip.start, clip.end, 20))
    for mesh in clip.meshes:
        _check_instances(drawer, mesh, wp, _placements(20))


def test_body_of_a_rig_lying_in_its_rest_pose_is_bound_in_the_first_frame():
    """Bandai-Namco's rest pose lies along X; the body is then built in the clip's first frame, where the rig
    stands, and is human there (and its bind pose is that frame: deforming it by that frame moves nothing)."""
    from quatrig.anim import FrameClip
    from quatrig.figures import humanoid
    from quatrig.mesh.anatomy import body_plan

    up = humanoid()
    lying = quatrig.quat.from_axis_angle([0, 0, 1], np.pi / 2)
    sk = Skeleton(up.names, up.parents, up.offsets, rest_rotations=np.concatenate([lying[None], up.rest_rotations[1:]]))
    assert body_plan(sk) is None and body_plan(up) is not None
    clip = FrameClip(sk, np.tile(up.rest_rotations, (3, 1, 1)), fps=30)  # frames: standing
    mesh = skinning.body_of(sk, clip)
    wp = clip.fk([clip.start])
    assert np.allclose(mesh.deform(WorldPose(wp.rotations[0], wp.positions[0])), mesh.positions, atol=1e-9)
    head = up.index("Head")
    assert np.sum((mesh.joints[:, 0] == head) & (mesh.weights[:, 0] == 1)) > 100  # the head ellipsoid
    assert skinning.body_of(sk).n_vertices != mesh.n_vertices  # without the clip: capsules on the lying rig


def test_software_renderers_skin_crowds_on_the_cpu(gl_ctx, monkeypatch):
    """llvmpipe runs vertex shaders on one thread and the numba kernels on every core: there the drawer skins
    crowds (from ``cpu_skinning_min`` meshes a frame) on the CPU; a few characters, a GPU, or no numba
    (QUATRIG_NUMBA=0, read at each frame) are skinned in the shaders."""
    from quatrig import _kernels
    from quatrig.render.context import software_renderer

    with gl_ctx:
        d = SkinnedMeshDrawer(gl_ctx)
        able = software_renderer(gl_ctx) and gl_ctx.version_code >= 430  # glMultiDrawElementsIndirect
        assert d.cpu_skinning == able
        assert d.cpu_skinning_min > 1 and not d.uses_cpu(d.cpu_skinning_min - 1)
        assert d.uses_cpu(d.cpu_skinning_min) == (able and _kernels.numba_enabled())
        monkeypatch.setenv("QUATRIG_NUMBA", "0")
        assert not d.uses_cpu(100)
        d.release()
