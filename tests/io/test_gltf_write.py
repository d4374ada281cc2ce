"""Writing glTF: round trips, the file's structure (read back with pygltflib), scale, skin and mesh."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import quatrig
from quatrig import FrameClip, KeyframeClip, QuatrigError, Skeleton, Track
from quatrig.figures import humanoid
from quatrig.io.gltf import infer_scale, write
from quatrig.mesh import body_mesh, capsule
from quatrig.quat import from_axis_angle, from_xyzw

pygltflib = pytest.importorskip("pygltflib")


def walk_clip(sk=None, frames=24, fps=30.0, start=0.0, name="walk", seed=1):
    sk = sk or humanoid()
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(len(sk), 3))
    phase = np.linspace(0, 2 * np.pi, frames)[:, None]
    ang = 0.6 * np.sin(phase + rng.uniform(0, 6, len(sk)))  # (F, J)
    rot = from_axis_angle(axes[None] / np.linalg.norm(axes, axis=1)[None, :, None], ang)
    from quatrig.quat import mul

    rot = mul(sk.rest_rotations[None], rot)
    tr = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    tr[:, 0] += np.stack([np.linspace(0, 1, frames), 0.05 * np.sin(2 * phase[:, 0]), np.zeros(frames)], 1)
    return FrameClip(sk, rot, tr, fps=fps, start=start, name=name)


def max_err_rel(a, b):
    extent = max(np.ptp(b.reshape(-1, 3), axis=0).max(), 1e-12)
    return np.abs(a - b).max() / extent


@pytest.mark.parametrize("ext", [".glb", ".gltf"])
def test_frame_clip_round_trip_world_positions(tmp_path, ext):
    clip = walk_clip()
    rep = quatrig.io.gltf.write(clip, tmp_path / f"w{ext}")
    assert rep.scale == 1.0 and rep.unit == "m"
    back = quatrig.load(tmp_path / f"w{ext}")
    assert back.skeleton.names == clip.skeleton.names
    assert back.name == "walk"
    t = clip.frame_times
    assert max_err_rel(back.world_positions(t), clip.world_positions(t)) <= 1e-5
    if ext == ".gltf":
        assert (tmp_path / "w.bin").is_file()


def test_save_dispatch_and_overwrite(tmp_path):
    clip = walk_clip(frames=3)
    quatrig.save(clip, tmp_path / "a.glb")
    with pytest.raises(QuatrigError, match="exists"):
        quatrig.save(clip, tmp_path / "a.glb")
    quatrig.save(clip, tmp_path / "a.glb", overwrite=True)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_gltf_never_replaces_a_foreign_bin(tmp_path):
    (tmp_path / "x.bin").write_bytes(b"precious")
    with pytest.raises(QuatrigError, match="x.bin exists"):
        quatrig.save(walk_clip(frames=2), tmp_path / "x.gltf")
    assert (tmp_path / "x.bin").read_bytes() == b"precious"
    assert not (tmp_path / "x.gltf").exists()


def test_structure_of_written_file(tmp_path):
    clip = walk_clip()
    write(clip, tmp_path / "s.glb")
    g = pygltflib.GLTF2().load(str(tmp_path / "s.glb"))
    sk = clip.skeleton
    nj = len(sk)
    assert [n.name for n in g.nodes[:nj]] == list(sk.names)
    mesh_node = g.nodes[nj]
    assert mesh_node.mesh == 0 and mesh_node.skin == 0
    assert nj in g.scenes[0].nodes  # skinned mesh node at the scene root
    assert g.skins[0].joints == list(range(nj))
    blob = g.binary_blob()

    def acc(i):
        a = g.accessors[i]
        bv = g.bufferViews[a.bufferView]
        k = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a.type]
        dt = {5126: "<f4", 5121: "<u1", 5123: "<u2", 5125: "<u4"}[a.componentType]
        return np.frombuffer(blob, dt, a.count * k, (bv.byteOffset or 0) + (a.byteOffset or 0)).reshape(a.count, k)

    prim = g.meshes[0].primitives[0]
    assert g.accessors[prim.attributes.JOINTS_0].componentType == 5121  # unsigned byte for ≤ 256 joints
    pa = g.accessors[prim.attributes.POSITION]
    pos = acc(prim.attributes.POSITION)
    assert pa.min == pos.min(0).tolist() and pa.max == pos.max(0).tolist()
    w = acc(prim.attributes.WEIGHTS_0)
    assert np.allclose(w.sum(1), 1, atol=1e-6) and (w > 0).sum(1).max() <= 4
    assert np.allclose(np.linalg.norm(acc(prim.attributes.NORMAL), axis=1), 1, atol=1e-6)
    # inverse bind matrices invert the rest world matrices
    ibm = acc(g.skins[0].inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    wp = sk.fk()
    world = np.tile(np.eye(4), (nj, 1, 1))
    world[:, :3, :3] = Rotation.from_quat(wp.rotations[:, [1, 2, 3, 0]]).as_matrix()
    world[:, :3, 3] = wp.positions
    assert np.allclose(ibm @ world, np.eye(4), atol=1e-5)
    anim = g.animations[0]
    assert anim.name == "walk"
    for s in anim.samplers:
        a = g.accessors[s.input]
        t = acc(s.input)[:, 0]
        assert a.min == [float(t.min())] and a.max == [float(t.max())]
        assert np.all(np.diff(t) > 0)
        out = acc(s.output)
        if out.shape[1] == 4:
            assert np.allclose(np.linalg.norm(out, axis=1), 1, atol=1e-6)
    paths = {c.target.path for c in anim.channels}
    assert paths == {"rotation", "translation"}


def test_several_clips_become_named_animations(tmp_path):
    sk = humanoid()
    a = walk_clip(sk, name="Walk", seed=1)
    b = walk_clip(sk, frames=10, name="Run", seed=2)
    c = walk_clip(sk, frames=5, name="Walk", seed=3)
    rep = write([a, b, c], tmp_path / "m.glb")
    assert rep.animations == ["Walk", "Run", "Walk.2"]
    clips = quatrig.load(tmp_path / "m.glb", animation="all")
    assert [x.name for x in clips] == ["Walk", "Run", "Walk.2"]
    for orig, back in zip([a, b, c], clips, strict=True):
        t = orig.frame_times
        assert max_err_rel(back.world_positions(t), orig.world_positions(t)) <= 1e-5
    run = quatrig.load(tmp_path / "m.glb", animation="Run")
    assert run.name == "Run"


def test_clips_on_other_skeletons_are_refused(tmp_path):
    other = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    with pytest.raises(QuatrigError, match="another skeleton"):
        write([walk_clip(), FrameClip(other, np.tile([1.0, 0, 0, 0], (2, 2, 1)))], tmp_path / "x.glb")


def test_step_and_cubic_keyframe_tracks(tmp_path):
    sk = Skeleton(["root", "arm", "hand"], [-1, 0, 1], [[0, 1, 0], [0.3, 0, 0], [0.25, 0, 0]])
    q = Rotation.from_euler("z", [[0], [50], [-20], [10]], degrees=True).as_quat()
    qs = from_xyzw(q)
    times = [0.0, 0.4, 1.0, 1.5]
    tang = np.random.default_rng(0).normal(scale=0.3, size=(4, 2, 4))
    ttan = np.random.default_rng(1).normal(scale=0.3, size=(4, 2, 3))
    clip = KeyframeClip(
        sk,
        rotations={"arm": Track(times, qs, "cubic", tangents=tang), "hand": Track(times, qs, "step")},
        translations={"root": Track(times, [[0, 1, 0], [1, 1, 0], [1, 2, 0], [0, 1, 1]], "cubic", tangents=ttan)},
        name="keys",
    )
    write(clip, tmp_path / "k.gltf", mesh=False)
    g = pygltflib.GLTF2().load(str(tmp_path / "k.gltf"))
    interps = {(c.target.node, c.target.path): g.animations[0].samplers[c.sampler].interpolation
               for c in g.animations[0].channels}  # fmt: skip
    assert interps == {(1, "rotation"): "CUBICSPLINE", (2, "rotation"): "STEP", (0, "translation"): "CUBICSPLINE"}
    back = quatrig.load(tmp_path / "k.gltf")
    t = np.linspace(-0.1, 1.6, 40)
    assert np.allclose(back.world_positions(t), clip.world_positions(t), atol=1e-6)


def test_interpolants_gltf_lacks_are_sampled(tmp_path):
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 0, 0]])
    qs = from_axis_angle([0, 0, 1], [0.0, 1.0, 2.0, 0.5])
    clip = KeyframeClip(sk, {"a": Track([0, 1, 2, 3], qs, "squad")})
    write(clip, tmp_path / "q.glb", mesh=False, fps=60)
    back = quatrig.load(tmp_path / "q.glb")
    assert back.rotation_tracks[0].interpolation.name == "linear"
    t = np.linspace(0, 3, 50)
    assert np.abs(back.world_positions(t) - clip.world_positions(t)).max() < 2e-3


def test_scale_inferred_for_centimetres_and_given(tmp_path):
    sk = humanoid()
    cm = sk.replace(offsets=sk.offsets * 100)
    clip = walk_clip(cm)
    assert infer_scale(cm).unit == "cm"
    rep = write(clip, tmp_path / "cm.glb")
    assert rep.scale == 0.01 and "cm" in rep.scale_reason
    back = quatrig.load(tmp_path / "cm.glb")
    t = clip.frame_times
    assert max_err_rel(back.world_positions(t), clip.world_positions(t) * 0.01) <= 1e-5
    rep = write(clip, tmp_path / "given.glb", scale=0.5)
    assert rep.scale == 0.5 and rep.unit == "given"
    with pytest.raises(QuatrigError, match="scale"):
        write(clip, tmp_path / "bad.glb", scale=-1)


@pytest.mark.parametrize(("size", "unit"), [(1.8, "m"), (175.0, "cm"), (1700.0, "mm"), (66.0, "in"), (32.0, "cmu")])
def test_infer_scale_units(size, unit):
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, size, 0]])
    assert infer_scale(sk).unit == unit


def test_negative_start_is_shifted_and_positive_start_kept(tmp_path):
    rep = write(walk_clip(frames=5, start=-1.0), tmp_path / "n.glb")
    assert rep.time_shifts == [1.0]
    assert abs(quatrig.load(tmp_path / "n.glb").start) < 1e-6
    write(walk_clip(frames=5, start=2.5), tmp_path / "p.glb")
    assert abs(quatrig.load(tmp_path / "p.glb").start - 2.5) < 1e-6


def test_times_colliding_in_float32_are_refused(tmp_path):
    sk = Skeleton(["a"], [-1], [[0, 0, 0]])
    clip = KeyframeClip(sk, {"a": Track([1000.0, 1000.00000001], [[1, 0, 0, 0], [0, 1, 0, 0]])})
    with pytest.raises(QuatrigError, match="float32"):
        write(clip, tmp_path / "t.glb")


def test_no_mesh_option(tmp_path):
    write(walk_clip(frames=3), tmp_path / "n.glb", mesh=False)
    g = pygltflib.GLTF2().load(str(tmp_path / "n.glb"))
    assert not g.meshes and not g.skins
    back = quatrig.load(tmp_path / "n.glb")  # nodes as joints
    assert len(back.skeleton) == 31


def test_gltf_skeleton_rewritten_keeps_rest_rotations(tmp_path, corpus_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clips = quatrig.load(corpus_dir / "gltf" / "Fox.glb", animation="all")
    rep = write(clips, tmp_path / "fox.glb", scale=1.0)
    again = quatrig.load(tmp_path / "fox.glb", animation="all")
    assert rep.animations == ["Survey", "Walk", "Run"]
    for a, b in zip(clips, again, strict=True):
        t = np.linspace(a.start, a.end, 17)
        assert max_err_rel(b.world_positions(t), a.world_positions(t)) <= 1e-5


# ----------------------------------------------------------------------------- mesh
def test_capsule_normals_point_outwards_and_triangles_ccw():
    pos, nrm, tri, along = capsule([0, 0, 0], [0, 2, 0], 0.2, 0.15, sides=10)
    axis_point = np.array([0, 1, 0]) * np.clip(pos[:, 1], 0, 2)[:, None]
    assert np.all(np.einsum("ij,ij->i", nrm, pos - axis_point) > 0)
    face = np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]])
    centre = pos[tri].mean(1)
    assert np.all(np.einsum("ij,ij->i", face, centre - np.array([0, 1, 0]) * np.clip(centre[:, 1], 0, 2)[:, None]) > 0)
    # closed surface: every edge is shared by exactly two triangles
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_body_mesh_weights_and_influences():
    sk = humanoid()
    m = body_mesh(sk)
    assert m.joints.shape == m.weights.shape == (m.n_vertices, 4)
    assert np.allclose(m.weights.sum(1), 1)
    assert np.all(m.weights >= 0) and m.joints.max() < len(sk)
    assert np.all(m.joints[m.weights == 0] == 0)
    # every influence of a vertex is a joint next to its bone: driver, grandparent or child
    assert (m.weights > 0).sum(1).max() <= 3
    # the body spans the figure
    span = np.ptp(m.positions, axis=0)
    assert np.all(span >= np.ptp(sk.world_positions(), axis=0) * 0.99)


def test_body_mesh_without_bones_gives_spheres():
    m = body_mesh(Skeleton(["a"], [-1], [[0, 0, 0]]))
    assert m.n_vertices > 0 and np.all(m.joints[:, 0] == 0)


# ----------------------------------------------------------------------------- property
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(1, 6), frames=st.integers(1, 6), seed=st.integers(0, 10_000), glb=st.booleans())
def test_random_skeletons_round_trip(tmp_path, n, frames, seed, glb):
    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(0, k)) for k in range(1, n)]
    rest = from_xyzw(Rotation.random(n, random_state=seed).as_quat())
    sk = Skeleton([f"j{k}" for k in range(n)], parents, rng.normal(size=(n, 3)), rest_rotations=rest)
    rot = from_xyzw(Rotation.random(frames * n, random_state=seed + 1).as_quat()).reshape(frames, n, 4)
    tr = np.broadcast_to(sk.offsets, (frames, n, 3)) + rng.normal(scale=0.1, size=(frames, n, 3))
    clip = FrameClip(sk, rot, tr, fps=24)
    path = tmp_path / f"r{seed}_{n}_{frames}.{'glb' if glb else 'gltf'}"
    write(clip, path, scale=1.0)
    back = quatrig.load(path)
    assert back.skeleton.names == sk.names
    t = clip.frame_times
    assert np.abs(back.world_positions(t) - clip.world_positions(t)).max() <= 1e-5 * max(
        np.ptp(clip.world_positions(t).reshape(-1, 3), axis=0).max(), 1.0
    )


@pytest.mark.parametrize("name", ["a.glb", "a.gltf"])
def test_missing_folder_is_a_clear_error_naming_the_output(tmp_path, name):
    out = tmp_path / "no" / "such" / name
    with pytest.raises(QuatrigError) as info:
        quatrig.save(walk_clip(frames=3), out)
    assert str(out) in str(info.value) and "does not exist" in str(info.value)
    assert ".part" not in str(info.value)
    assert not (tmp_path / "no").exists()


def test_sliced_keyframe_clip_writes_only_its_window(tmp_path):
    """A sliced cubic clip keeps shaping keys outside its window; the file must play the window only."""
    from quatrig import KeyframeClip, Track
    from quatrig import quat as Q

    sk = quatrig.figures.humanoid()
    t = np.linspace(0, 4, 9)
    track = Track(t, Q.from_axis_angle([0, 0, 1], np.sin(t)), "cubic")
    clip = KeyframeClip(sk, {"LeftUpperArm": track}).slice(1.5, 3.0)
    path = tmp_path / "sliced.glb"
    quatrig.save(clip, path)
    back = quatrig.load(path)
    assert back.start == pytest.approx(1.5) and back.end == pytest.approx(3.0)
    for _, _, tr in back.tracks:
        assert tr.times.min() >= 1.5 - 1e-6 and tr.times.max() <= 3.0 + 1e-6
    ts = np.linspace(1.5, 3.0, 11)
    assert np.abs(back.world_positions(ts) - clip.world_positions(ts)).max() < 1e-3


@pytest.mark.parametrize("fps", [24.0, 30.0, 60.0, 120.0, 100.0])
def test_sampled_motion_keeps_its_frame_rate_through_gltf(tmp_path, fps):
    """A clip of 1,000 frames at ``fps`` written to glTF (float32 key times) and read back comes back to
    frames at its own rate, frame for frame (BVH → glTF → BVH keeps 120 fps); sparse keys go to 30 fps."""
    clip = walk_clip(frames=1000, fps=fps, start=0.25)
    write(clip, tmp_path / "w.glb")
    back = quatrig.load(tmp_path / "w.glb")
    assert back.key_rate == fps
    frames = back.to_frames()
    assert frames.fps == fps and len(frames) == len(clip)
    np.testing.assert_allclose(frames.frame_times, clip.frame_times, atol=1e-5)
    assert max_err_rel(frames.world_positions(), clip.world_positions()) <= 1e-5
    quatrig.save(back, tmp_path / "w.bvh")
    assert quatrig.load(tmp_path / "w.bvh").fps == pytest.approx(fps, rel=1e-9)  # Frame Time: 10 digits
    sparse = KeyframeClip(clip.skeleton, {0: Track([0.0, 0.5, 1.0], clip.rotations[:3, 0])})
    assert sparse.key_rate == 2.0 and sparse.to_frames().fps == 30.0
    uneven = KeyframeClip(clip.skeleton, {0: Track([0.0, 0.013, 0.03, 0.04], clip.rotations[:4, 0])})
    assert uneven.key_rate is None and uneven.to_frames().fps == 30.0


@pytest.mark.parametrize(("frame_time", "rate"), [("0.0416667", 24.0), ("0.0083333", 120.0), ("0.033333", 30.0)])
def test_a_rounded_bvh_frame_time_keeps_every_frame_through_gltf(tmp_path, frame_time, rate):
    """BVH files print their frame time rounded (0.0416667 s is 23.99998/s): the glTF's key rate reads as the
    whole rate, and its frames are the keys themselves, none added (⌈100.0001⌉ frames made 102 of 101)."""
    for frames in (101, 1000):
        clip = walk_clip(frames=frames, fps=1 / float(frame_time))
        write(clip, tmp_path / "w.glb", mesh=False)
        back = quatrig.load(tmp_path / "w.glb")
        assert back.key_rate == rate
        dense = back.to_frames()
        assert len(dense) == frames and dense.fps == rate
        assert max_err_rel(dense.world_positions(), clip.world_positions()) <= 1e-5  # frame i is key i
        assert len(back.to_frames(rate)) == frames  # asked for at its own rate: the same
        assert len(back.to_frames(2 * rate)) == int(np.ceil(back.duration * 2 * rate - 1e-9)) + 1  # another: a grid


def test_a_long_capture_keeps_its_key_rate_through_gltf(tmp_path):
    """20,000 keys at 120/s (2.8 min): float32 times are off the grid by ~0.002 of a step at the end, which
    must still count as on it (it used to drop to 30 fps: 5,001 frames)."""
    clip = walk_clip(frames=20_000, fps=120.0)
    write(clip, tmp_path / "long.glb", mesh=False)
    back = quatrig.load(tmp_path / "long.glb")
    assert back.key_rate == 120.0
    dense = back.to_frames()
    assert len(dense) == 20_000 and dense.fps == 120.0
    assert max_err_rel(dense.world_positions(), clip.world_positions()) <= 1e-5
    jittered = KeyframeClip(
        clip.skeleton, {0: Track(np.arange(20.0) / 120 + [0, 0.3 / 120] * 10, clip.rotations[:20, 0])}
    )
    assert jittered.key_rate is None  # keys 0.3 step off the grid are not sampled motion
