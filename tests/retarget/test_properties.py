"""Properties over random rests, proportions, poses and schemes (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quatrig.anim import FrameClip
from quatrig.quat import random
from quatrig.retarget import joint_side, retarget
from quatrig.retarget.figures import SCHEMES, scheme_skeleton
from quatrig.retarget.mirror import mirror, twins

_schemes = st.sampled_from(sorted(SCHEMES))
_factor = st.floats(0.7, 1.4)


def _clip(sk, seed, frames=6):
    rng = np.random.default_rng(seed)
    rot = random((frames, len(sk)), rng)
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    trans[:, 0] += rng.normal(size=(frames, 3))
    return FrameClip(sk, rot, trans, fps=30)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_schemes, _schemes, st.floats(0, 60), st.floats(0, 60), st.integers(0, 10**6), _factor, _factor,
       st.booleans(), st.booleans())  # fmt: skip
def test_there_and_back_and_bone_directions(sa, sb, pa, pb, seed, f1, f2, ra, rb):
    a = scheme_skeleton(sa, a_pose=pa, rest_rotations=ra, seed=seed)
    b = scheme_skeleton(sb, a_pose=pb, units=100, rest_rotations=rb, seed=seed + 1,
                        proportions={"upper_leg": f1, "lower_arm": f2})  # fmt: skip
    clip = _clip(a, seed)
    there = retarget(clip, b, verbose=False, ground=False)
    back = retarget(there, a, verbose=False, ground=False)
    m = there.metadata["retarget"]["mapping"]
    # limb bones (mapped one to one) point the way the source's do
    pa_, pb_ = clip.world_positions(), there.world_positions()
    for j in (j for j, n in enumerate(b.names) if n in m and joint_side(n) is not None):
        for c in (c for c in b.children(j) if b.names[c] in m):
            bt = pb_[:, c] - pb_[:, j]
            bs = pa_[:, a.index(m[b.names[c]])] - pa_[:, a.index(m[b.names[j]])]
            cos = np.sum(bt * bs, axis=-1) / np.linalg.norm(bt, axis=-1) / np.linalg.norm(bs, axis=-1)
            assert np.all(cos > 1 - 1e-12), (sa, sb, b.names[j], b.names[c])
    # there and back: the world rotations of the joints mapped one to one both ways come back (a local
    # rotation does too unless an unmapped parent moved: a root joint above the hips folds into the hips)
    if len(SCHEMES[sa]["spine"]) == len(SCHEMES[sb]["spine"]):
        mapped = [a.index(n) for n in back.metadata["retarget"]["mapping"]]
        d = np.abs(np.sum(back.fk().rotations[:, mapped] * clip.fk().rotations[:, mapped], axis=-1))
        assert np.all(np.abs(d - 1) < 1e-9)


@settings(max_examples=15, deadline=None)
@given(_schemes, st.integers(0, 10**6), st.booleans())
def test_mirror_reflects_and_is_an_involution(scheme, seed, rest):
    sk = scheme_skeleton(scheme, rest_rotations=rest, seed=seed)
    clip = _clip(sk, seed)
    out = mirror(clip)
    tw = twins(sk)
    np.testing.assert_allclose(out.world_positions(), clip.world_positions()[:, tw] * [-1, 1, 1], atol=1e-9)
    np.testing.assert_allclose(mirror(out).world_positions(), clip.world_positions(), atol=1e-9)
