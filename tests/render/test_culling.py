"""Back-face culling on the CPU: OpenGL's own test, against an independent projection of every vertex."""

from __future__ import annotations

import numpy as np
import pytest

from quatrig.errors import RenderError
from quatrig.render import culling
from quatrig.render.camera import Camera, perspective


def _scene(seed: int, n_poses: int = 3, n_draws: int = 6, v: int = 400, t: int = 700):
    """Random vertices and distinct triangles, placements (one mirrored: negative determinant), a camera."""
    rng = np.random.default_rng(seed)
    pos = rng.normal(scale=1.0, size=(n_poses, v, 3)).astype(np.float32)
    tri = np.unique(rng.integers(0, v, (t, 3)), axis=0)
    tri = tri[rng.permutation(len(tri))].astype(np.uint32)
    pose = rng.integers(0, n_poses, n_draws)
    models = np.tile(np.eye(4), (n_draws, 1, 1))
    models[:, :3, :3] *= rng.uniform(0.5, 2.0, n_draws)[:, None, None]
    models[0, 0, :3] *= -1.0  # a mirror image: its triangles turn the other way on screen
    models[:, :3, 3] = rng.normal(scale=2.0, size=(n_draws, 3))
    cam = Camera(yaw=rng.uniform(-3, 3), pitch=rng.uniform(-1, 1), target=np.zeros(3), distance=rng.uniform(1.5, 6))
    vp = perspective(np.radians(50), 16 / 9, 0.05, 50.0) @ cam.view()
    return pos, pose, tri, models, vp


def _projected(pos, pose, tri, models, vp):
    """Per draw and triangle: all three vertices in front of the eye (w > 0), the signed area of the triangle
    in normalized device coordinates (counter-clockwise positive), and its size |e₁| + |e₂| times the largest
    coordinate — every vertex projected by the full 4×4 matrices, independently of the module."""
    p = pos[pose].astype(np.float64)
    clip = np.einsum("nab,nvb->nva", vp @ models, np.concatenate([p, np.ones(p.shape[:2] + (1,))], axis=2))
    w = clip[..., 3]
    ndc = clip[..., :2] / w[..., None]
    a, b, c = (ndc[:, tri[:, k]] for k in range(3))
    area = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    big = np.maximum(1.0, np.abs(np.stack([a, b, c])).max(axis=(0, -1)))
    size = big * (np.linalg.norm(b - a, axis=-1) + np.linalg.norm(c - a, axis=-1))
    return np.all(w[:, tri] > 0, axis=2), area, size


@pytest.mark.parametrize("ccw", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_culled_triangles_are_the_back_faces_opengl_would_cull(seed, ccw):
    pos, pose, tri, models, vp = _scene(seed)
    ahead, area, size = _projected(pos, pose, tri, models, vp)
    facing = area if ccw else -area
    where = {tuple(r): i for i, r in enumerate(tri.tolist())}
    rows = culling.clip_rows(vp, models)
    for run in (culling._front_np, culling._front_nb):
        out = np.full((len(models), 3 * len(tri)), 7, np.uint32)
        counts = np.empty(len(models), np.int64)
        run(pos, pose, tri, rows, 1.0 if ccw else -1.0, out, counts)
        for k in range(len(models)):
            kept = np.array([where[tuple(r)] for r in out[k, : 3 * counts[k]].reshape(-1, 3).tolist()], int)
            assert np.all(np.diff(kept) > 0), run.__name__  # in their order
            keep = np.zeros(len(tri), bool)
            keep[kept] = True
            # everything OpenGL may draw is kept: front faces and triangles reaching behind the eye ...
            assert np.all(keep[~ahead[k] | (facing[k] >= 0)]), run.__name__
            # ... every dropped one is a back face, and the back faces kept are edge-on to float rounding
            assert np.all(facing[k][~keep] < 0)
            spared = keep & ahead[k] & (facing[k] < 0)
            assert np.all(-facing[k][spared] <= 1.01 * culling.TOLERANCE * size[k][spared]), run.__name__
            assert (~keep).sum() >= 0.8 * (ahead[k] & (facing[k] < 0)).sum()  # and they are few
        assert 0.2 < counts.mean() / len(tri) < 0.8  # a random camera sees about half of random triangles


def test_the_numba_and_numpy_paths_keep_the_same_triangles():
    pos, pose, tri, models, vp = _scene(11, n_draws=8)
    rows = culling.clip_rows(vp, models)
    results = []
    for run in (culling._front_np, culling._front_nb):
        out = np.zeros((len(models), 3 * len(tri)), np.uint32)
        counts = np.empty(len(models), np.int64)
        run(pos, pose, tri, rows, 1.0, out, counts)
        results.append([out[k, : 3 * counts[k]] for k in range(len(models))])
    assert all(np.array_equal(a, b) for a, b in zip(*results, strict=True))


def test_triangles_reaching_behind_the_eye_are_kept():
    tri = np.array([[0, 1, 2]], np.uint32)
    # clockwise on screen if projected, but one vertex is behind the eye (z > 0 in front of a camera at 0)
    pos = np.array([[[0.0, 0, -3], [0, 1, -3], [1, 0, 2]]], np.float32)
    rows = culling.clip_rows(perspective(1.0, 1.0, 0.1, 10), np.eye(4)[None])
    _, counts = culling.front_triangles(pos, [0], tri, rows)
    assert counts.tolist() == [1]
    pos[0, 2, 2] = -3.0  # all in front: now a back face
    _, counts = culling.front_triangles(pos, [0], tri, rows)
    assert counts.tolist() == [0]


def test_front_triangles_writes_into_given_arrays():
    pos, pose, tri, models, vp = _scene(9, n_draws=40, t=600)
    out = np.zeros((40, 3 * len(tri)), np.uint32)
    counts = np.zeros(40, np.int64)
    work = np.zeros((40, pos.shape[1], 3))
    rows = culling.clip_rows(vp, models)
    o, c = culling.front_triangles(pos, pose, tri, rows, out=out, counts=counts, work=work)
    assert o is out and c is counts and counts.min() > 0
    assert np.any(work != 0)  # the numba path projected the vertices into it
    alone = culling.front_triangles(pos, pose, tri, rows)[1]
    assert np.array_equal(alone, counts)
    with pytest.raises(RenderError, match="expected work as a C-contiguous float64 array"):
        culling.front_triangles(pos, pose, tri, rows, work=np.zeros((40, 3, 3)))


def test_bad_inputs_are_refused_before_the_kernel_runs():
    pos, pose, tri, models, vp = _scene(2)
    rows = culling.clip_rows(vp, models)
    with pytest.raises(RenderError, match=r"expected out as a C-contiguous uint32 array of shape"):
        culling.front_triangles(pos, pose, tri, rows, out=np.zeros((len(rows), 3), np.uint32))
    with pytest.raises(RenderError, match="pose must index the 3 poses"):
        culling.front_triangles(pos, np.full(len(rows), 3), tri, rows)
    with pytest.raises(RenderError, match="triangles refer to vertex 400 of 400"):
        culling.front_triangles(pos, pose, np.array([[0, 1, 400]]), rows)
    with pytest.raises(RenderError, match=r"expected pose of shape \(6,\)"):
        culling.front_triangles(pos, pose[:2], tri, rows)
