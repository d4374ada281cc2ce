"""Skeleton construction, queries, errors, FK and inverse FK."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from quatrig import Pose, Skeleton, SkeletonError
from quatrig import quat as Q
from quatrig.figures import humanoid
from support import same_rotation


# ---------------------------------------------------------------- the seed's recursive algorithm, as reference
class SeedBone:
    """The seed paper's bone: accumulate rotations down the tree, recursively."""

    def __init__(self, offset, q, children):
        self.offset, self.q, self.children = offset, q, children


def seed_fk(bones, j, parent_q, parent_pos, out_q, out_pos):
    bone = bones[j]
    R = Rotation.from_quat(Q.to_xyzw(parent_q))
    pos = parent_pos + R.apply(bone.offset)
    acc = Q.from_xyzw((R * Rotation.from_quat(Q.to_xyzw(bone.q))).as_quat())
    out_q[j], out_pos[j] = acc, pos
    for c in bone.children:
        seed_fk(bones, c, acc, pos, out_q, out_pos)


def reference_fk(sk, rot, trans):
    bones = [SeedBone(np.array(trans[j]), np.array(rot[j]), sk.children(j)) for j in range(len(sk))]
    out_q = np.zeros((len(sk), 4))
    out_pos = np.zeros((len(sk), 3))
    for r in sk.roots:
        seed_fk(bones, r, np.array([1.0, 0, 0, 0]), np.zeros(3), out_q, out_pos)
    return out_q, out_pos


# ---------------------------------------------------------------- construction
def test_reorders_children_first_input():
    sk = Skeleton(["hand", "arm", "root"], [1, 2, -1], [[0, 1, 0], [1, 0, 0], [0, 0, 0]])
    assert sk.names == ("root", "arm", "hand")
    assert sk.parents.tolist() == [-1, 0, 1]
    assert sk.input_order.tolist() == [2, 1, 0]
    assert np.allclose(sk.offsets, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_keeps_order_when_already_topological():
    sk = Skeleton(["a", "b", "c", "d"], [-1, 0, -1, 0], np.zeros((4, 3)))
    assert sk.names == ("a", "b", "c", "d") and sk.roots == [0, 2]


def test_cycle_detected_with_joint_name():
    with pytest.raises(SkeletonError, match="cycle"):
        Skeleton(["a", "b", "c"], [-1, 2, 1], np.zeros((3, 3)))


@pytest.mark.parametrize(
    "names,parents,match",
    [
        (["a", "a"], [-1, 0], "duplicate joint name 'a'"),
        (["a", "b"], [-1, 5], "joint 'b' has parent index 5"),
        (["a", "b"], [-1, -3], "joint 'b' has parent index -3"),
        (["a", "b"], [-1, 1], "joint 'b' is its own parent"),
        (["a", "b"], [-1], "expected parents as 2 integers"),
    ],
)
def test_bad_skeletons(names, parents, match):
    with pytest.raises(SkeletonError, match=match):
        Skeleton(names, parents, np.zeros((len(names), 3)))


def test_bad_offsets():
    with pytest.raises(SkeletonError, match=r"expected offsets of shape \(2, 3\)"):
        Skeleton(["a", "b"], [-1, 0], np.zeros((2, 2)))
    with pytest.raises(SkeletonError, match="offset of joint 'b' contains NaN"):
        Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [np.nan, 0, 0]])


def test_immutable():
    sk = humanoid()
    with pytest.raises(ValueError):
        sk.offsets[0, 0] = 5
    with pytest.raises(AttributeError):
        sk.foo = 1


# ---------------------------------------------------------------- queries
def test_queries_on_humanoid():
    sk = humanoid()
    assert len(sk) == 31 and sk.n_joints == 31
    h = sk.index("Hips")
    assert sk.roots == [h]
    assert [sk.names[c] for c in sk.children("Chest")] == ["Neck", "LeftShoulder", "RightShoulder"]
    chain = [sk.names[j] for j in sk.chain("LeftHand", "RightHand")]
    assert chain == ["LeftHand", "LeftLowerArm", "LeftUpperArm", "LeftShoulder", "Chest", "RightShoulder",
                     "RightUpperArm", "RightLowerArm", "RightHand"]  # fmt: skip
    assert [sk.names[j] for j in sk.chain("Hips", "Head")] == ["Hips", "Spine", "Spine1", "Chest", "Neck", "Head"]
    sub = {sk.names[j] for j in sk.subtree("LeftUpperArm")}
    assert sub == {"LeftUpperArm", "LeftLowerArm", "LeftHand", "LeftHand_End", "LeftThumb", "LeftThumb_End"}
    assert sk.depth[sk.index("Head_End")] == 6
    assert all(sk.end_sites[j] for j in sk.leaves)
    assert sk.ancestors("Spine") == [h]
    for name in ["Hips", "Spine", "Neck", "Head", "LeftShoulder", "LeftUpperArm", "LeftLowerArm", "LeftHand",
                 "RightUpperLeg", "RightLowerLeg", "RightFoot"]:  # fmt: skip
        sk.index(name)


def test_index_errors():
    sk = humanoid()
    with pytest.raises(SkeletonError, match="no joint named 'hand'.*LeftHand"):
        sk.index("hand")
    with pytest.raises(SkeletonError, match="outside"):
        sk.index(99)
    assert sk.index(-1) == 30


def test_chain_between_trees_is_error():
    sk = Skeleton(["a", "b"], [-1, -1], np.zeros((2, 3)))
    with pytest.raises(SkeletonError, match="different trees"):
        sk.chain("a", "b")


def test_printable_tree():
    text = str(humanoid())
    assert text.splitlines()[1].startswith("Hips")
    assert "└─ RightToe_End" in text and "(end site)" in text


def test_equality_and_replace():
    sk = humanoid()
    assert sk == humanoid()
    moved = sk.replace(offsets=sk.offsets * 2)
    assert moved != sk and np.allclose(moved.offsets, 2 * sk.offsets)


# ---------------------------------------------------------------- FK
def test_fk_rest_pose_of_humanoid():
    sk = humanoid()
    pos = sk.fk().positions
    assert np.isclose(pos[:, 1].max(), 1.72)
    assert np.isclose(pos[sk.index("LeftHand"), 0], 0.03 + 0.15 + 0.28 + 0.25)
    assert pos[sk.index("LeftHand"), 0] > 0 > pos[sk.index("RightHand"), 0]


def test_fk_hand_computed_two_bone_arm():
    # shoulder at origin, elbow 1 along x, wrist 1 further; shoulder 90° about z, elbow 90° about z
    sk = Skeleton(["shoulder", "elbow", "wrist"], [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [1, 0, 0]])
    z90 = Q.from_axis_angle([0, 0, 1], np.pi / 2)
    rot = np.stack([z90, z90, Q.identity()])
    world = sk.fk(rot)
    assert np.allclose(world.positions, [[0, 0, 0], [0, 1, 0], [-1, 1, 0]])
    assert same_rotation(world.rotations[2], Q.from_axis_angle([0, 0, 1], np.pi))


def test_fk_root_translation_moves_figure():
    sk = humanoid()
    trans = np.array(sk.offsets)
    trans[0] += [1.0, 0.0, -2.0]
    moved = sk.fk(None, trans).positions
    assert np.allclose(moved - sk.fk().positions, [1.0, 0.0, -2.0])


def test_fk_matches_recursive_seed_reference(rng):
    sk = humanoid()
    rot = Q.random(31, rng)
    trans = np.asarray(sk.offsets) + rng.normal(scale=0.01, size=(31, 3))
    world = sk.fk(rot, trans)
    ref_q, ref_pos = reference_fk(sk, rot, trans)
    assert same_rotation(world.rotations, ref_q)
    assert np.allclose(world.positions, ref_pos, atol=1e-12)


def test_fk_batches_and_broadcasts(rng):
    sk = humanoid()
    rot = Q.random((4, 6, 31), rng)
    world = sk.fk(rot)
    assert world.rotations.shape == (4, 6, 31, 4) and world.positions.shape == (4, 6, 31, 3)
    one = sk.fk(rot[2, 3])
    assert np.allclose(world.positions[2, 3], one.positions)
    # a large batch (compiled path) agrees with single poses (numpy path)
    big = Q.random((3000, 31), rng)
    wb = sk.fk(big)
    for f in (0, 1234, 2999):
        assert np.allclose(wb.positions[f], sk.fk(big[f]).positions, atol=1e-13)


def test_fk_accepts_pose_and_out(rng):
    sk = humanoid()
    pose = Pose(Q.random((5, 31), rng), np.broadcast_to(sk.offsets, (5, 31, 3)))
    a = sk.fk(pose)
    b = sk.fk(*pose)
    assert np.array_equal(a.positions, b.positions)
    out = type(a)(np.empty((5, 31, 4)), np.empty((5, 31, 3)))
    c = sk.fk(pose, out=out)
    assert c.positions is out.positions and np.array_equal(c.positions, a.positions)


def test_fk_rest_rotations_are_the_default():
    z90 = Q.from_axis_angle([0, 0, 1], np.pi / 2)
    sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [1, 0, 0]], rest_rotations=[z90, [1, 0, 0, 0]])
    assert np.allclose(sk.fk().positions[1], [0, 1, 0])


def test_fk_bad_shapes():
    sk = humanoid()
    with pytest.raises(SkeletonError, match=r"expected rotations of shape \(\.\.\., 31, 4\)"):
        sk.fk(np.zeros((10, 30, 4)))
    with pytest.raises(SkeletonError, match=r"expected translations of shape"):
        sk.fk(None, np.zeros((31, 4)))


def test_fk_ten_thousand_joint_chain():
    n = 10_000
    sk = Skeleton([f"j{i}" for i in range(n)], np.arange(n) - 1, np.tile([0.0, 0.001, 0.0], (n, 1)))
    rot = np.tile(Q.from_axis_angle([0, 0, 1], 2 * np.pi / n), (n, 1))
    pos = sk.fk(rot).positions
    # a closed circle of circumference n * 0.001 = 10: the chain comes back near the start
    assert np.linalg.norm(pos[-1] - pos[0]) < 0.01
    assert sk.depth[-1] == n - 1
    assert len(str(sk).splitlines()) == n + 1
    assert sk.chain(0, n - 1)[-1] == n - 1


def test_inverse_fk_round_trip(rng):
    sk = humanoid()
    rot = Q.random((7, 31), rng)
    trans = np.asarray(sk.offsets) + rng.normal(scale=0.05, size=(7, 31, 3))
    world = sk.fk(rot, trans)
    local = sk.inverse_fk(world.rotations, world.positions)
    assert same_rotation(local.rotations, rot)
    assert np.allclose(local.translations, trans, atol=1e-12)
    assert np.allclose(sk.fk(*local).positions, world.positions, atol=1e-12)


@given(st.integers(1, 40), st.integers(0, 2**31 - 1))
@settings(max_examples=40, deadline=None)
def test_random_trees_fk_matches_reference(n, seed):
    r = np.random.default_rng(seed)
    parents = np.array([-1] + [int(r.integers(0, i)) for i in range(1, n)])
    perm = r.permutation(n)  # shuffled input order is accepted
    inv = np.argsort(perm)
    shuffled_parents = np.where(parents[perm] < 0, -1, inv[np.maximum(parents[perm], 0)])
    offsets = r.normal(size=(n, 3))
    sk = Skeleton([f"j{k}" for k in perm], shuffled_parents, offsets[perm])
    assert all(sk.parents[j] < j for j in range(n))
    rot = Q.random(n, r)
    world = sk.fk(rot)
    ref_q, ref_pos = reference_fk(sk, rot, np.array(sk.offsets))
    assert np.allclose(world.positions, ref_pos, atol=1e-9)
    assert same_rotation(world.rotations, ref_q)


# ---------------------------------------------------------------- from_bones (the seed's way)
def test_from_bones_seed_style():
    bones = [
        {"name": "spine", "parent": None, "direction": [0, 1, 0], "length": 0.5, "start": [0, 1, 0]},
        {"name": "neck", "parent": "spine", "direction": [0, 2, 0], "length": 0.1},
        {"name": "l_arm", "parent": "spine", "direction": [1, 0, 0], "length": 0.3},
        {"name": "l_forearm", "parent": "l_arm", "direction": [1, -1, 0], "length": np.sqrt(2) * 0.1},
        {"name": "l_leg", "parent": "spine", "direction": [0, -1, 0], "length": 0.9, "attach": "start"},
    ]
    sk = Skeleton.from_bones(bones)
    pos = dict(zip(sk.names, sk.world_positions(), strict=True))
    assert np.allclose(pos["spine"], [0, 1, 0])
    assert np.allclose(pos["neck"], [0, 1.5, 0])
    assert np.allclose(pos["l_forearm"], [0.3, 1.5, 0])
    assert np.allclose(pos["l_forearm_End"], [0.4, 1.4, 0])
    assert np.allclose(pos["l_leg"], [0, 1, 0]) and np.allclose(pos["l_leg_End"], [0, 0.1, 0])
    assert sk.end_sites[sk.index("neck_End")] and not sk.end_sites[sk.index("neck")]


@pytest.mark.parametrize(
    "bones,match",
    [
        ([{"name": "a", "parent": "zz", "direction": [0, 1, 0], "length": 1}], "parent 'zz'"),
        ([{"name": "a", "parent": None, "direction": [0, 0, 0], "length": 1}], "not all zero"),
        ([{"name": "a", "parent": None, "direction": [0, 1, 0], "length": -1}], "length must be"),
        ([{"name": "a", "parent": "b", "direction": [0, 1, 0], "length": 1},
          {"name": "b", "parent": "a", "direction": [0, 1, 0], "length": 1}], "cycle"),
        ([{"parent": None}], "must be a dict"),
    ],
)  # fmt: skip
def test_from_bones_errors(bones, match):
    with pytest.raises(SkeletonError, match=match):
        Skeleton.from_bones(bones)
