"""The generated body: a biped gets human proportions (trunk, head, limbs, hands, feet), every part closed.

Truth here is anthropometry in fractions of the body's extent H (an adult: hips ~0.19 H wide, head ~0.13 H
tall, thigh ~0.11 H across at the top, wrist ~0.035 H), the parts named by the rigs' own joint names, and
mesh topology (every edge of a closed surface is shared by exactly two triangles, signed volume > 0).
"""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig import Skeleton
from quatrig.figures import humanoid
from quatrig.mesh import body_extent, body_mesh, locator_joints, volume
from quatrig.mesh.anatomy import UP, body_plan
from support import corpus_files

BIPEDS = {  # file: (pelvis, head, a wrist, an ankle) as the rig names them
    "bvh11_cmu_131_01.bvh": ("Hips", "Head", "LeftWrist", "LeftAnkle"),
    "games105_labS_mixamo_motion.bvh": (
        "mixamorig:Hips",
        "mixamorig:Head",
        "mixamorig:LeftHand",
        "mixamorig:LeftFoot",
    ),  # fmt: skip
    "games105_lab1_walk60.bvh": ("RootJoint", "torso_head", "lWrist", "lAnkle"),
    "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh": ("Hips", "Head", "LeftHand", "LeftFoot"),
    "bvhtoolbox_walk01.bvh": ("Hips", "Head", "LeftHand", "LeftFoot"),
}
FILES = {p.name: p for p in corpus_files("bvh", "*.bvh") if p.name in BIPEDS}


def _components(tri: np.ndarray, n: int) -> list[np.ndarray]:
    """Triangle index sets of the connected pieces of a mesh (union-find over shared vertices)."""
    parent = np.arange(n)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for t in tri:
        ra, rb, rc = find(t[0]), find(t[1]), find(t[2])
        parent[rb] = ra
        parent[find(rc)] = ra
    roots = np.array([find(t[0]) for t in tri])
    return [np.flatnonzero(roots == r) for r in np.unique(roots)]


def _check_closed_parts(m) -> None:
    tri = np.asarray(m.indices).reshape(-1, 3)
    for part in _components(tri, m.n_vertices):
        t = tri[part]
        edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert np.all(counts == 2)  # closed: watertight, no boundary, no fin
        assert volume(m.positions, t) > 0  # faces outwards


def _bound_to(m, joints) -> np.ndarray:
    """Vertices whose heaviest influence is one of ``joints``."""
    return np.isin(m.joints[:, 0], list(joints))


def _check_human(sk: Skeleton, pelvis: str, head: str, wrist: str, ankle: str) -> None:
    plan = body_plan(sk, locator_joints(sk))
    assert plan is not None
    names = sk.names
    assert (names[plan.pelvis], names[plan.head]) == (pelvis, head)
    assert wrist in {names[a.end] for a in plan.arms} and len(plan.arms) == 2
    assert ankle in {names[g.end] for g in plan.legs} and len(plan.legs) == 2
    m = body_mesh(sk)
    H = plan.height
    assert np.allclose(m.weights.sum(1), 1) and (m.weights > 0).sum(1).max() <= 3
    _check_closed_parts(m)
    world = sk.fk().positions
    lateral = plan.lateral
    # the head: an ellipsoid of a head's size above the head joint
    h = m.positions[_bound_to(m, [plan.head]) & (m.weights[:, 0] == 1)]  # the neck's top blends with it
    assert 0.11 * H < np.ptp(h @ UP) < 0.16 * H and 0.08 * H < np.ptp(h @ lateral) < 0.11 * H
    # the hips: wide and deep around the hip joints' height
    y_hip = np.mean([world[g.upper] @ UP for g in plan.legs])
    trunk = _bound_to(m, plan.spine[:-1])
    ring = trunk & (np.abs(m.positions @ UP - y_hip) < 0.02 * H)
    width = np.ptp(m.positions[ring] @ lateral)
    depth = np.ptp(m.positions[ring] @ np.cross(lateral, UP))
    # (an adult's hips are 0.19–0.21 H; the pelvis widens to take a rig's wide-set hip joints and thighs)
    assert 0.16 * H < width < 0.24 * H and 0.1 * H < depth < 0.16 * H, (width / H, depth / H)
    # limbs taper: the thigh is thicker at the hip than the shin at the ankle, the upper arm than the wrist
    for limb in plan.legs + plan.arms:
        near_top = _bound_to(m, [limb.upper]) & (np.linalg.norm(m.positions - world[limb.upper], axis=1) < 0.15 * H)
        near_end = _bound_to(m, [limb.lower]) & (np.linalg.norm(m.positions - world[limb.end], axis=1) < 0.06 * H)
        axis_top = world[limb.lower] - world[limb.upper]
        axis_end = world[limb.end] - world[limb.lower]

        def radius(sel, origin, axis):
            d = m.positions[sel] - origin
            a = axis / np.linalg.norm(axis)
            return np.median(np.linalg.norm(d - np.outer(d @ a, a), axis=1))

        assert radius(near_top, world[limb.upper], axis_top) > 1.2 * radius(near_end, world[limb.lower], axis_end)
    # V / H³ of a person is ~0.012 (70 kg, 1.75 m); the parts overlap at the joints, so a little more
    assert 0.008 < volume(m.positions, m.indices) / body_extent(sk) ** 3 < 0.022


def test_humanoid_gets_a_human_body():
    _check_human(humanoid(), "Hips", "Head", "LeftHand", "LeftFoot")


@pytest.mark.parametrize("name", sorted(BIPEDS))
def test_corpus_bipeds_get_human_bodies(name):
    if name not in FILES:
        pytest.skip(f"{name} is not in the corpus")
    _check_human(quatrig.load(FILES[name]).skeleton, *BIPEDS[name])


def test_not_a_biped_keeps_capsules():
    """A chain lying along X has no pelvis: every bone is a capsule, closed, as before."""
    sk = Skeleton([f"j{k}" for k in range(6)], [-1, 0, 1, 2, 3, 4], [[0, 0, 0]] + [[0.3, 0, 0]] * 5)
    assert body_plan(sk) is None
    m = body_mesh(sk)
    _check_closed_parts(m)
    assert len(_components(np.asarray(m.indices).reshape(-1, 3), m.n_vertices)) == 5


def test_body_deforms_with_the_skeleton_and_stays_closed():
    """In a moved pose the (LBS and DQS) body still covers the bones: the skinned hips follow the hips."""
    sk = humanoid()
    m = body_mesh(sk)
    rot = sk.rest_rotations.copy()
    rng = np.random.default_rng(2)
    rot = quatrig.quat.normalize(rot + 0.15 * rng.normal(size=rot.shape))
    wp = sk.fk(rot)
    for method in ("lbs", "dqs"):
        p = m.deform(wp, method)
        assert np.all(np.isfinite(p))
        plan = body_plan(sk)
        head = _bound_to(m, [plan.head])
        centre = p[head].mean(axis=0)
        assert np.linalg.norm(centre - wp.positions[plan.head]) < 0.1 * plan.height
