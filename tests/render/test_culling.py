"""Back-face culling on the CPU: OpenGL's own test in clip coordinates, against an independent projection."""

from __future__ import annotations

import numpy as np
import pytest

from quatrig.render import culling
from quatrig.render.camera import Camera, perspective


def _scene(seed: int, n_poses: int = 3, n_draws: int = 5, v: int = 400, t: int = 700):
    rng = np.random.default_rng(seed)
    pos = rng.normal(scale=1.0, size=(n_poses, v, 3)).astype(np.float32)
    tri = rng.integers(0, v, (t, 3)).astype(np.uint32)
    pose = rng.integers(0, n_poses, n_draws)
    models = np.tile(np.eye(4), (n_draws, 1, 1))
    models[:, :3, :3] *= rng.uniform(0.5, 2.0, n_draws)[:, None, None]
    models[:, :3, 3] = rng.normal(scale=2.0, size=(n_draws, 3))
    cam = Camera(yaw=rng.uniform(-3, 3), pitch=rng.uniform(-1, 1), target=np.zeros(3), distance=rng.uniform(1.5, 6))
    vp = perspective(np.radians(50), 16 / 9, 0.05, 50.0) @ cam.view()
    return pos, pose, tri, models, vp


def _away_by_projection(pos, pose, tri, models, vp, ccw=True) -> np.ndarray:
    """(N, T) True where the triangle is in front of the eye (w > 0) and clockwise (counter-clockwise when
    ``ccw`` is False) in normalized device coordinates, by a margin: what OpenGL culls as a back face."""
    p = pos[pose].astype(np.float64)
    clip = np.einsum("nab,nvb->nva", vp @ models, np.concatenate([p, np.ones(p.shape[:2] + (1,))], axis=2))
    w = clip[..., 3]
    ndc = clip[..., :2] / w[..., None]
    a, b, c = (ndc[:, tri[:, k]] for k in range(3))
    area = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    in_front = np.all(w[:, tri] > 0, axis=2)
    return in_front & ((area < -1e-6) if ccw else (area > 1e-6)), in_front & (np.abs(area) <= 1e-6)


@pytest.mark.parametrize("ccw", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_culled_triangles_are_the_back_faces_opengl_would_cull(seed, ccw):
    pos, pose, tri, models, vp = _scene(seed)
    rows = culling.clip_rows(vp, models)
    away, edge = _away_by_projection(pos, pose, tri, models, vp, ccw)
    for run in (culling._front_np, culling._front_nb):
        out = np.full((len(models), 3 * len(tri)), 7, np.uint32)
        counts = np.empty(len(models), np.int64)
        run(pos, pose, tri, rows, 1.0 if ccw else -1.0, out, counts)
        for k in range(len(models)):
            kept = out[k, : 3 * counts[k]].reshape(-1, 3)
            want = tri[~away[k]]
            # every triangle OpenGL draws is kept, in order; of the rest only near edge-on ones may stay
            if len(kept) != len(want):
                mask = ~away[k] | edge[k]
                assert len(want) <= len(kept) <= mask.sum()
            else:
                assert np.array_equal(kept, want), run.__name__
        assert 0.2 < counts.mean() / len(tri) < 0.8  # a random camera sees about half of random triangles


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
    pos, pose, tri, models, vp = _scene(9, n_draws=40, t=600)  # 24,000 triangles: the numba path
    out = np.zeros((40, 1800), np.uint32)
    counts = np.zeros(40, np.int64)
    o, c = culling.front_triangles(pos, pose, tri, culling.clip_rows(vp, models), out=out, counts=counts)
    assert o is out and c is counts and counts.min() > 0
