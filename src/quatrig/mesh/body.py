"""A skinned body around a skeleton, in human proportions where the skeleton is a biped.

The parts come from :func:`quatrig.mesh.anatomy.body_plan`; their sizes are fractions of the body's
extent H (an adult's proportions: hips 0.19 H wide, chest 0.18 H, head 0.13 H tall):

- the **trunk** — pelvis, abdomen, chest, shoulders and neck — is one closed tube lofted along the spine with
  elliptical cross-sections, wide and deep at the hips and chest, narrower at the waist, narrowing to the
  neck; the pelvis widens where a rig's hip joints are set wider (thighs flush with the hips);
- the **head** an ellipsoid (0.13 H tall, 0.095 H wide, 0.11 H deep) above the head joint, along the head bone;
- **arms** and **legs** tapered round tubes with the muscles' profile (thigh 0.053 H → 0.034 H at the knee,
  calf bulge, upper arm 0.032 H → forearm → 0.017 H at the wrist), a clavicle and a ball on the shoulder;
- **hands** flat paddles (0.048 H wide) along the hand, finger bones thin tubes; **feet** flat-soled wedges along
  the foot (heel behind the ankle, toes ahead), sole under the lowest foot joint.

Every part is a closed surface.  Each is bound to the joints driving its bones: a vertex's weights blend
its bone's driver with the neighbouring drivers near the joints (the trunk over half of each spine bone),
so hips, elbows and knees bend smoothly — at most 3 influences, summing to 1.  Bones of no part (a tail, a
prop, any skeleton that is no biped) keep a plain tapered capsule: radius 0.12 × its length, clipped to
1.2–4.5 % of H.  Locator roots (see :mod:`quatrig.mesh.figure`) get nothing and do not count in H.
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from .figure import locator_joints
from .skinned import Material, SkinnedMesh

__all__ = ["body_mesh", "body_for", "capsule", "BODY_MATERIAL"]

#: The generated body's material: a matte skin tone (linear RGBA), opaque, no texture
BODY_MATERIAL = Material(base_color=(0.78, 0.66, 0.55, 1.0), name="body")


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v with u × v = axis (axis unit)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, axis)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    return u, v


def _smooth_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted average of the face normals around each vertex, unit length."""
    p0, p1, p2 = positions[indices[:, 0]], positions[indices[:, 1]], positions[indices[:, 2]]
    face = np.cross(p1 - p0, p2 - p0)  # length = 2 × area
    acc = np.zeros_like(positions)
    for k in range(3):
        np.add.at(acc, indices[:, k], face)
    n = np.linalg.norm(acc, axis=1, keepdims=True)
    return acc / np.where(n > 0, n, 1.0)


def capsule(a, b, r0: float, r1: float | None = None, sides: int = 12, cap_rings: int = 3, segments: int = 4):
    """A closed tapered capsule from point a (radius r0) to point b (radius r1).

    Parameters
    ----------
    a, b : (3,) array_like
        Centres of the two end caps; a == b gives a sphere of radius r0.
    r0, r1 : float
        Radii at a and b (r1 defaults to r0).
    sides : int
        Vertices around the axis (≥ 3).
    cap_rings, segments : int
        Rings in each hemispherical cap (≥ 1) and cylinder segments (≥ 1).

    Returns
    -------
    positions : (V, 3) ndarray
    normals : (V, 3) ndarray
        Smooth unit normals (area-weighted face normals), pointing out.
    indices : (T, 3) int64 ndarray
        Counter-clockwise seen from outside.
    along : (V,) ndarray
        Position along the axis, 0 at a and 1 at b (caps reach below 0 / above 1);
        0 everywhere for a sphere.

    Examples
    --------
    >>> pos, nrm, tri, along = capsule([0, 0, 0], [0, 1, 0], 0.1, sides=8)
    >>> pos.shape, tri.shape, bool(np.allclose(np.linalg.norm(nrm, axis=1), 1))
    ((74, 3), (144, 3), True)
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    r1 = r0 if r1 is None else r1
    if sides < 3 or cap_rings < 1 or segments < 1 or not (r0 > 0 and r1 > 0):
        raise QuatrigError("capsule needs sides ≥ 3, cap_rings ≥ 1, segments ≥ 1 and positive radii")
    d = b - a
    length = float(np.linalg.norm(d))
    if length > 0:
        axis = d / length
    else:
        axis, r1 = np.array([0.0, 1.0, 0.0]), r0
    u, v = _frame(axis)
    phi = np.arange(1, cap_rings + 1) / cap_rings * (np.pi / 2)  # pole → equator
    z = [-r0 * np.cos(phi)]
    rho = [r0 * np.sin(phi)]
    if length > 0:
        s = np.arange(1, segments) / segments
        z += [length * s, length + r1 * np.cos(phi[::-1])]
        rho += [r0 + (r1 - r0) * s, r1 * np.sin(phi[::-1])]
    else:  # a sphere: the second cap shares the equator ring
        z.append(r0 * np.cos(phi[::-1][1:]))
        rho.append(r0 * np.sin(phi[::-1][1:]))
    z = np.concatenate(z)
    rho = np.concatenate(rho)
    theta = np.arange(sides) / sides * (2 * np.pi)
    radial = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v  # (S, 3)
    rings = a + z[:, None, None] * axis + rho[:, None, None] * radial  # (R, S, 3)
    n_rings = len(z)
    pole0 = a - r0 * axis
    pole1 = a + (length + r1) * axis
    positions = np.concatenate([pole0[None], rings.reshape(-1, 3), pole1[None]])
    along = np.concatenate([[-r0], z, [length + r1]]) / length if length > 0 else np.zeros(n_rings + 2)
    along = np.concatenate([along[:1], np.repeat(along[1:-1], sides), along[-1:]])

    ring = 1 + np.arange(n_rings)[:, None] * sides + np.arange(sides)[None, :]  # vertex index (R, S)
    nxt = np.roll(ring, -1, axis=1)
    lo, lo_n, hi, hi_n = ring[:-1], nxt[:-1], ring[1:], nxt[1:]
    quads = np.concatenate([np.stack([lo, lo_n, hi_n], -1).reshape(-1, 3), np.stack([lo, hi_n, hi], -1).reshape(-1, 3)])
    last = len(positions) - 1
    fan0 = np.stack([np.zeros(sides, np.int64), nxt[0], ring[0]], -1)
    fan1 = np.stack([ring[-1], nxt[-1], np.full(sides, last)], -1)
    indices = np.concatenate([fan0, quads, fan1]).astype(np.int64)
    return positions, _smooth_normals(positions, indices), indices, along


def _blend_weights(along: np.ndarray, driver: int, prev: int, nxt: int, blend: float) -> tuple:
    """(V, 3) joints and weights of vertices at ``along`` (0 at the bone's start, 1 at its end) on a bone
    driven by ``driver``: blended with ``prev`` (the parent bone's driver, −1 none) near the start and ``nxt``
    (the next bone's driver, −1 none) near the end, ½ each at the joint itself."""
    n = len(along)
    w_start = 0.5 * np.clip(1.0 - along / blend, 0.0, 1.0) if prev >= 0 else np.zeros(n)
    w_end = 0.5 * np.clip(1.0 - (1.0 - along) / blend, 0.0, 1.0) if nxt >= 0 else np.zeros(n)
    joints = np.array([driver, max(prev, 0), max(nxt, 0)])[None, :].repeat(n, 0)
    return joints, np.stack([1.0 - w_start - w_end, w_start, w_end], axis=1)


def _ring_mesh(rings: np.ndarray, pole0: np.ndarray, pole1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed surface through (R, S, 3) rings between two poles (rings counter-clockwise seen from pole1)."""
    n_rings, sides = rings.shape[:2]
    positions = np.concatenate([pole0[None], rings.reshape(-1, 3), pole1[None]])
    ring = 1 + np.arange(n_rings)[:, None] * sides + np.arange(sides)[None, :]
    nxt = np.roll(ring, -1, axis=1)
    lo, lo_n, hi, hi_n = ring[:-1], nxt[:-1], ring[1:], nxt[1:]
    quads = np.concatenate([np.stack([lo, lo_n, hi_n], -1).reshape(-1, 3), np.stack([lo, hi_n, hi], -1).reshape(-1, 3)])
    last = len(positions) - 1
    fan0 = np.stack([np.zeros(sides, np.int64), nxt[0], ring[0]], -1)
    fan1 = np.stack([ring[-1], nxt[-1], np.full(sides, last)], -1)
    return positions, np.concatenate([fan0, quads, fan1]).astype(np.int64)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _loft(centres, tangents, side, semi_a, semi_b, sides: int, caps: int = 3):
    """A closed tube through ``centres`` (R, 3): elliptical sections ⟂ ``tangents`` with semi-axes ``semi_a``
    along ``side`` (a reference direction, made ⟂ to each tangent) and ``semi_b`` across, rounded ends
    (quarter ellipses of ``caps`` rings).  Returns positions, indices, and each vertex's ring parameter
    (0 … R − 1, caps below 0 / above R − 1)."""
    c = np.asarray(centres, dtype=np.float64)
    t = _unit(np.asarray(tangents, dtype=np.float64))
    a = np.asarray(semi_a, dtype=np.float64)
    b = np.asarray(semi_b, dtype=np.float64)
    s = np.broadcast_to(np.asarray(side, dtype=np.float64), c.shape)
    u = _unit(s - np.einsum("ri,ri->r", s, t)[:, None] * t)
    v = np.cross(t, u)  # u × v = t: rings counter-clockwise seen from the end
    phi = np.arange(1, caps + 1) / (caps + 1) * (np.pi / 2)
    cap0 = 0.5 * min(a[0], b[0])
    cap1 = 0.5 * min(a[-1], b[-1])
    # (centre, t, a, b, parameter) of every ring: cap rings, then the sections, then the end cap
    rc = [c[0] - t[0] * cap0 * np.cos(phi)[:, None], c, c[-1] + t[-1] * cap1 * np.cos(phi[::-1])[:, None]]
    ra = [a[0] * np.sin(phi), a, a[-1] * np.sin(phi[::-1])]
    rb = [b[0] * np.sin(phi), b, b[-1] * np.sin(phi[::-1])]
    ru = [np.repeat(u[:1], caps, 0), u, np.repeat(u[-1:], caps, 0)]
    rv = [np.repeat(v[:1], caps, 0), v, np.repeat(v[-1:], caps, 0)]
    n = len(c)
    par = [-np.cos(phi) * 0.5, np.arange(n, dtype=np.float64), n - 1 + np.cos(phi[::-1]) * 0.5]
    rc, ra, rb, ru, rv, par = (np.concatenate(x) for x in (rc, ra, rb, ru, rv, par))
    theta = np.arange(sides) / sides * (2 * np.pi)
    rings = (rc[:, None] + (ra[:, None] * np.cos(theta))[..., None] * ru[:, None]
             + (rb[:, None] * np.sin(theta))[..., None] * rv[:, None])  # fmt: skip
    pos, idx = _ring_mesh(rings, c[0] - t[0] * cap0, c[-1] + t[-1] * cap1)
    ring_par = np.concatenate([[-0.5], np.repeat(par, sides), [n - 0.5]])
    return pos, idx, ring_par


def _profile(x: np.ndarray, knots) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes (a, b) at ``x`` from knots [(x, a, b), ...], linear between them (smoothstep eased)."""
    k = np.asarray(knots, dtype=np.float64)
    i = np.clip(np.searchsorted(k[:, 0], x) - 1, 0, len(k) - 2)
    f = np.clip((x - k[i, 0]) / (k[i + 1, 0] - k[i, 0]), 0.0, 1.0)
    f = f * f * (3 - 2 * f)
    return k[i, 1] + f * (k[i + 1, 1] - k[i, 1]), k[i, 2] + f * (k[i + 1, 2] - k[i, 2])


#: trunk sections: (height along the torso, 0 at the pelvis joint, 1 at the shoulders; half width, half depth
#: in units of H) — an adult's hips 0.19 H wide, waist 0.15 H, chest 0.18 H, neck 0.06 H
TRUNK = ((-0.36, 0.055, 0.045), (-0.27, 0.085, 0.063), (-0.12, 0.097, 0.070), (0.05, 0.094, 0.066),
         (0.30, 0.080, 0.058), (0.50, 0.080, 0.060), (0.72, 0.090, 0.066), (0.88, 0.093, 0.064),
         (0.98, 0.078, 0.054), (1.06, 0.040, 0.038), (1.14, 0.030, 0.032))  # fmt: skip
#: limbs: (fraction along the bone, radius in units of H)
THIGH = ((0.0, 0.053), (0.25, 0.051), (0.8, 0.037), (1.0, 0.034))
SHIN = ((0.0, 0.034), (0.25, 0.037), (0.75, 0.024), (1.0, 0.021))
UPPER_ARM = ((0.0, 0.032), (0.35, 0.030), (1.0, 0.023))
FOREARM = ((0.0, 0.024), (0.3, 0.025), (1.0, 0.017))
CLAVICLE = 0.026
SHOULDER = 0.036
NECK = 0.03
FINGER = 0.0075


class _Builder:
    """Collects closed parts with their joints and weights."""

    def __init__(self) -> None:
        self.pos, self.idx, self.joints, self.weights = [], [], [], []
        self.n = 0

    def add(self, pos, idx, joints, weights) -> None:
        self.pos.append(pos)
        self.idx.append(idx + self.n)
        self.joints.append(joints)
        self.weights.append(weights)
        self.n += len(pos)


def _limb_tube(a, b, knots, scale: float, sides: int, segments: int = 8):
    """A round tube from a to b with radius profile ``knots`` (fraction along, radius / scale)."""
    x = np.linspace(0.0, 1.0, segments + 1)
    r, _ = _profile(x, [(k[0], k[1], k[1]) for k in knots])
    d = np.asarray(b, float) - np.asarray(a, float)
    centres = np.asarray(a, float) + x[:, None] * d
    side = _frame(_unit(d))[0]
    pos, idx, par = _loft(centres, np.broadcast_to(d, centres.shape), side, r * scale, r * scale, sides)
    return pos, idx, par / segments


def _human(b: _Builder, skeleton, plan, world, parents, driven: np.ndarray, sides: int, thick: float,
           blend: float) -> set[int]:  # fmt: skip
    """Add the biped's parts to ``b``; returns the bones (child joint indices) they cover."""
    from .anatomy import UP

    H = plan.height * thick
    covered: set[int] = set()

    def prev_driver(j: int) -> int:
        p = int(parents[j])
        return p if p >= 0 and driven[p] else -1

    # trunk: sections along the spine from below the pelvis to the head joint
    spine = plan.spine[: plan.spine.index(plan.head) + 1]
    pts = world[spine]
    y_hip = float(np.mean([world[g.upper] @ UP for g in plan.legs]))  # the hip joints (femur heads)
    shoulders = [world[a.upper] @ UP for a in plan.arms]
    y_sh = float(np.mean(shoulders)) if shoulders else y_hip + 0.3 * plan.height
    torso = max(y_sh - y_hip, 0.1 * plan.height)
    y_head = float(world[plan.head] @ UP)
    top = max(1.14, (y_head - y_hip) / torso + 0.01)
    knots = list(TRUNK)
    if top > knots[-1][0]:
        knots.append((top, NECK, NECK + 0.002))
    hs = np.concatenate([np.linspace(-0.36, 1.14, 26), np.linspace(1.14, top, 5)[1:]]) if top > 1.14 else \
        np.linspace(-0.36, top, 26)  # fmt: skip
    heights = y_hip + hs * torso
    # the spine polyline, extended straight down below the pelvis; points at each section's height
    py = pts @ UP
    py = np.maximum.accumulate(py)
    ext = np.concatenate([[min(heights[0], py[0]) - 1.0], py])
    ext_pts = np.concatenate([pts[:1] - UP * (py[0] - ext[0]), pts])
    k = np.clip(np.searchsorted(ext, heights, side="right") - 1, 0, len(ext) - 2)
    f = np.clip((heights - ext[k]) / np.maximum(ext[k + 1] - ext[k], 1e-12), 0.0, 1.0)
    centres = ext_pts[k] + f[:, None] * (ext_pts[k + 1] - ext_pts[k])
    above = hs > (y_head - y_hip) / torso
    centres[above] = world[plan.head] + np.outer((hs[above] - (y_head - y_hip) / torso) * torso, UP)
    tang = np.gradient(centres, axis=0)
    tang[np.linalg.norm(tang, axis=1) < 1e-9 * plan.height] = UP
    sa, sb = _profile(hs, knots)
    # the hips are as wide as the rig's hip joints and the thighs on them (flush, as the greater trochanter)
    hip_half = max(abs((world[g.upper] - world[plan.pelvis]) @ plan.lateral) for g in plan.legs) / thick + 0.048 * H
    widen = max(1.0, hip_half / (0.097 * H))
    sa = sa * np.where(hs < 0.4, 1.0 + (widen - 1.0) * np.clip((0.4 - hs) / 0.25, 0.0, 1.0), 1.0)
    pos, idx, par = _loft(centres, tang, plan.lateral, sa * H, sb * H, 2 * sides)
    # weights: the spine bone each section is on (its driver), blended over half of each bone
    vy = np.interp(par, np.arange(len(heights)), heights)
    seg = np.clip(np.searchsorted(py, vy, side="right") - 1, 0, max(len(spine) - 2, 0))
    if len(spine) >= 2:
        lo, hi = py[seg], py[np.minimum(seg + 1, len(spine) - 1)]
        along = np.clip((vy - lo) / np.maximum(hi - lo, 1e-12), 0.0, 1.0)
    else:
        along = np.zeros(len(vy))
    joints = np.zeros((len(pos), 3), np.int64)
    weights = np.zeros((len(pos), 3))
    for s in range(max(len(spine) - 1, 1)):
        sel = seg == s
        if not sel.any():
            continue
        nxt = spine[s + 1] if s + 1 < len(spine) else -1
        prev = spine[s - 1] if s >= 1 else -1
        jj, ww = _blend_weights(along[sel], spine[s], prev, nxt, max(blend, 0.5))
        joints[sel], weights[sel] = jj, ww
    below = vy < py[0]
    joints[below] = [plan.pelvis, 0, 0]
    weights[below] = [1.0, 0.0, 0.0]
    at_head = vy >= py[spine.index(plan.head)] if plan.head in spine else np.zeros(len(vy), bool)
    joints[at_head] = [plan.head, spine[-2] if len(spine) >= 2 else 0, 0]
    weights[at_head] = [0.5, 0.5, 0.0] if len(spine) >= 2 else [1.0, 0.0, 0.0]
    b.add(pos, idx, joints, weights)
    covered.update(spine[1:])

    # head: an ellipsoid above the head joint, along the head bone
    hp = world[plan.head]
    hup = UP if plan.head_top is None else _unit(world[plan.head_top] - hp)
    if plan.head_top is not None and np.linalg.norm(world[plan.head_top] - hp) < 0.02 * plan.height:
        hup = UP
    semi = np.array([0.047, 0.055, 0.066]) * H  # lateral, depth, height
    centre = hp + hup * (semi[2] - 0.03 * H)
    n_r = sides
    th = np.arange(1, n_r) / n_r * np.pi  # pole → pole
    cen = centre - np.outer(np.cos(th) * semi[2], hup)
    pos, idx, _ = _loft(cen, np.broadcast_to(hup, cen.shape), plan.lateral, semi[0] * np.sin(th), semi[1] * np.sin(th),
                        2 * sides, caps=1)  # fmt: skip
    b.add(pos, idx, np.tile([plan.head, 0, 0], (len(pos), 1)), np.tile([1.0, 0.0, 0.0], (len(pos), 1)))
    above = {plan.head_top} if plan.head_top is not None else set()
    for j in range(len(parents)):  # the head top and whatever is above it (end markers): inside the head
        if int(parents[j]) in above:
            above.add(j)
    covered.update(above)

    # limbs
    for limb, kind in [(a, "arm") for a in plan.arms] + [(g, "leg") for g in plan.legs]:
        chain = [*limb.root, limb.upper, limb.lower, limb.end]
        for i in range(len(limb.root)):  # clavicle (arms) / hip offset (legs, inside the pelvis: no shape)
            j0_, j1_ = chain[i], chain[i + 1]
            covered.add(j1_)
            if kind == "leg" or i == 0 and len(limb.root) > 1:
                continue
            length = np.linalg.norm(world[j1_] - world[j0_])
            if length <= 1e-6 * plan.height:
                continue
            p, ix, al = _limb_tube(world[j0_], world[j1_], ((0.0, CLAVICLE * 0.8), (1.0, CLAVICLE)), H, sides, 3)
            jj, ww = _blend_weights(al, j0_, prev_driver(j0_), j1_, blend)
            b.add(p, ix, jj, ww)
        if kind == "arm":  # the shoulder: a ball on the joint, bound to it (a sphere about a pivot stays put)
            ball, _, ix, _ = capsule(world[limb.upper], world[limb.upper], SHOULDER * H, sides=sides)
            b.add(ball, ix, np.tile([limb.upper, 0, 0], (len(ball), 1)), np.tile([1.0, 0.0, 0.0], (len(ball), 1)))
        profiles = (UPPER_ARM, FOREARM) if kind == "arm" else (THIGH, SHIN)
        for j0_, j1_, prof in ((limb.upper, limb.lower, profiles[0]), (limb.lower, limb.end, profiles[1])):
            covered.add(j1_)
            if np.linalg.norm(world[j1_] - world[j0_]) <= 1e-6 * plan.height:
                continue
            p, ix, al = _limb_tube(world[j0_], world[j1_], prof, H, sides)
            jj, ww = _blend_weights(al, j0_, prev_driver(j0_), j1_, blend)
            b.add(p, ix, jj, ww)
        if kind == "arm":
            covered.update(_hand(b, limb, world, parents, plan, H, sides, blend))
        else:
            covered.update(_foot(b, limb, world, parents, plan, H, sides))
    return covered


def _hand(b: _Builder, arm, world, parents, plan, H: float, sides: int, blend: float) -> set[int]:
    """A flat paddle from the wrist along the hand; finger bones (below the hand's first joints) thin tubes."""
    from .anatomy import UP

    w = arm.end
    ext = [j for j in arm.extremity if j != w]
    kids = [j for j in ext if parents[j] == w]
    forearm = _unit(world[w] - world[arm.lower])
    reach = np.array([np.linalg.norm(world[j] - world[w]) for j in ext]) if ext else np.zeros(0)
    fingers = [j for j in ext if parents[j] != w and np.linalg.norm(world[j] - world[int(parents[j])]) > 0]
    d = _unit(np.mean(world[kids], axis=0) - world[w]) if kids else forearm
    if not np.linalg.norm(d) > 0 or (kids and reach.max() < 0.01 * plan.height):
        d = forearm
    length = (0.055 if len(fingers) >= 2 else 0.1) * H
    ref = UP if abs(d @ UP) < 0.7 else plan.lateral
    thick = _unit(ref - (ref @ d) * d)
    side = np.cross(d, thick)
    x = np.linspace(0.0, 1.0, 6)
    sa, sb = _profile(x, ((0.0, 0.018, 0.011), (0.35, 0.024, 0.011), (1.0, 0.022, 0.008)))
    centres = world[w] + np.outer(x * length, d)
    pos, idx, _ = _loft(centres, np.broadcast_to(d, centres.shape), side, sa * H, sb * H, sides)
    b.add(pos, idx, np.tile([w, 0, 0], (len(pos), 1)), np.tile([1.0, 0.0, 0.0], (len(pos), 1)))
    for j in fingers:
        p = int(parents[j])
        q, ix, al = _limb_tube(world[p], world[j], ((0.0, FINGER), (1.0, 0.8 * FINGER)), H, max(6, sides // 2), 2)
        jj, ww = _blend_weights(al, p, -1, -1, blend)
        b.add(q, ix, jj, ww)
    return set(ext)


def _foot(b: _Builder, leg, world, parents, plan, H: float, sides: int) -> set[int]:
    """A flat-soled foot along the foot: heel behind the ankle, the toes ahead, the sole 0.045 H under the
    ankle and 0.012 H under the furthest foot joint (the toe) — level in a standing pose, along the foot in a
    pointed one (a body bound in a running frame)."""
    from .anatomy import UP

    a = leg.end
    ext = [j for j in leg.extremity if j != a]
    pa = world[a]
    far = max(ext, key=lambda j: np.linalg.norm(world[j] - pa)) if ext else None
    if far is not None and np.linalg.norm(world[far] - pa) < 0.02 * plan.height:
        far = None
    tip = world[far] if far is not None else pa + 0.1 * H * np.cross(plan.lateral, UP)
    n = UP
    for _ in range(3):  # the sole line under the ankle and the toe, and its normal in the plane of the foot
        f = _unit(tip - 0.012 * H * n - (pa - 0.045 * H * n))
        m = UP - (UP @ f) * f
        n = _unit(m) if np.linalg.norm(m) > 1e-6 else np.cross(f, plan.lateral)
    toe = max(0.11 * H, (tip - pa) @ f + 0.015 * H)
    heel = 0.04 * H
    x = np.linspace(-heel, toe, 10)
    u = (x + heel) / (heel + toe)
    ha, hb = _profile(u, ((0.0, 0.021, 0.02), (0.25, 0.024, 0.03), (0.6, 0.03, 0.019), (1.0, 0.024, 0.009)))
    ground = pa - 0.045 * H * n - ((-0.045 * H * n) @ f) * f
    centres = ground + np.outer(x, f) + np.outer(hb * H, n)
    pos, idx, _ = _loft(centres, np.broadcast_to(f, centres.shape), n, hb * H, ha * H, sides)
    # the ankle drives the foot; past the first foot joint ahead (the ball), its own joint, blended
    along = (pos - pa) @ f
    joints = np.tile([a, 0, 0], (len(pos), 1))
    weights = np.tile([1.0, 0.0, 0.0], (len(pos), 1))
    kids = [j for j in ext if parents[j] == a]
    ball = next((j for j in kids if np.any(parents[ext] == j)), None) if kids else None
    if ball is not None:
        xb = (world[ball] - pa) @ f
        if xb > 0.02 * H:
            t = np.clip((along - (xb - 0.02 * H)) / (0.04 * H), 0.0, 1.0)
            joints[:, 1] = ball
            weights[:, 0], weights[:, 1] = 1.0 - 0.999 * t, 0.999 * t
    b.add(pos, idx, joints, weights)
    return set(ext)


def body_mesh(skeleton, *, sides: int = 12, thickness: float = 1.0, blend: float = 0.25, pose=None) -> SkinnedMesh:
    """A skinned body for ``skeleton`` in its rest pose: human proportions for a biped, capsules otherwise.

    Parameters
    ----------
    skeleton : Skeleton
    sides : int
        Vertices around each limb (the trunk and the head get twice as many).
    thickness : float
        Multiplies every width.  Part sizes are fractions of H, the largest rest extent of the body joints
        (locator roots left out): see the module notes.  A bone of no body part gets a capsule of radius
        r = clip(0.12 L, 0.012 H, 0.045 H) · thickness at its parent end and 0.8 r at its child end.
    blend : float
        Fraction of a limb bone (0 < blend ≤ 0.5) over which it blends with the neighbouring joints; at the
        joint itself the two are weighted 1/2 each (the trunk blends over half of each spine bone).
    pose : WorldPose, optional
        One pose (rotations (J, 4), positions (J, 3), e.g. ``clip.fk([t])[0]``) to build and bind the body in
        instead of the rest pose — for rigs whose rest pose is no stance (Bandai-Namco's lies along X).

    Returns
    -------
    SkinnedMesh
        Positions in the skeleton's units at its rest pose, inverse bind matrices the inverse rest world
        matrices (so ``deform(skeleton.fk())`` is the rest mesh), joints are skeleton indices, ≤ 3
        influences per vertex (4 slots), weights summing to 1, a skin-coloured :data:`BODY_MATERIAL`; every
        part a closed surface.  A skeleton without any bone of non-zero length gets a sphere on each joint.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> m = body_mesh(humanoid())
    >>> bool(np.allclose(m.weights.sum(1), 1)), int((m.weights > 0).sum(1).max()) <= 4
    (True, True)
    """
    from .anatomy import body_plan

    if not 0 < blend <= 0.5:
        raise QuatrigError(f"blend must be in (0, 0.5], got {blend}")
    if not thickness > 0:
        raise QuatrigError(f"thickness must be positive, got {thickness}")
    nj = len(skeleton)
    bind = skeleton.fk() if pose is None else pose
    world = np.asarray(bind.positions, dtype=np.float64)
    if world.shape != (nj, 3) or np.asarray(bind.rotations).shape != (nj, 4):
        raise QuatrigError(f"expected pose as one WorldPose of the skeleton ({nj} joints), got positions of shape "
                           f"{world.shape}")  # fmt: skip
    parents = np.asarray(skeleton.parents)
    locators = set(locator_joints(skeleton))
    body = [j for j in range(nj) if j not in locators]
    extent = float(np.max(np.ptp(world[body], axis=0))) if len(body) > 1 else 0.0
    height = extent if extent > 0 else 1.0
    has_child = np.zeros(nj, dtype=bool)
    has_child[parents[parents >= 0]] = True
    # a joint drives geometry when it starts a bone of the body (it has a child, it is no locator)
    driven = has_child & ~np.isin(np.arange(nj), list(locators))
    b = _Builder()
    plan = body_plan(skeleton, locators, world)
    covered = _human(b, skeleton, plan, world, parents, driven, sides, thickness, blend) if plan else set()

    for j in range(nj):
        p = int(parents[j])
        if p < 0 or p in locators or j in covered:
            continue
        a, c = world[p], world[j]
        length = float(np.linalg.norm(c - a))
        if length <= 1e-6 * height:
            continue
        r0 = float(np.clip(0.12 * length, 0.012 * height, 0.045 * height)) * thickness
        pos, _, idx, along = capsule(a, c, r0, 0.8 * r0, sides=sides)
        gp = int(parents[p])
        gp = -1 if gp in locators else gp
        jj, ww = _blend_weights(along, p, gp, j if has_child[j] else -1, blend)
        b.add(pos, idx, jj, ww)

    if not b.pos:  # no bones: a small sphere on every joint
        for j in body:
            pos, _, idx, _ = capsule(world[j], world[j], 0.03 * height * thickness, sides=sides)
            b.add(pos, idx, np.full((len(pos), 3), j), np.tile([1.0, 0.0, 0.0], (len(pos), 1)))

    positions = np.concatenate(b.pos)
    indices = np.concatenate(b.idx)
    joints3 = np.concatenate(b.joints)
    weights3 = np.concatenate(b.weights)
    order = np.argsort(-weights3, axis=1, kind="stable")  # heaviest influence first
    joints3 = np.take_along_axis(joints3, order, 1)
    weights3 = np.take_along_axis(weights3, order, 1)
    joints3 = np.where(weights3 > 0, joints3, 0)
    v = len(joints3)
    joints = np.concatenate([joints3, np.zeros((v, 1), np.int64)], axis=1)
    weights = np.concatenate([weights3, np.zeros((v, 1))], axis=1)
    return SkinnedMesh.from_bind_pose(
        positions,
        _smooth_normals(positions, indices),
        indices,
        joints,
        weights,
        bind,
        name="body",
        material=BODY_MATERIAL,
    )


def body_for(skeleton, first=None, *, clip=None) -> SkinnedMesh:
    """The generated body of ``skeleton`` for a motion: bound in the rest pose, or — when the rest pose is no
    biped's stance and the motion's first pose is (Bandai-Namco's rigs lie along X at rest) — in that pose.

    Parameters
    ----------
    skeleton : Skeleton
    first : WorldPose, optional
        World rotations (J, 4), (w, x, y, z), and positions (J, 3) of the motion's first frame.
    clip : Clip, optional
        The motion, when ``first`` is not given: its pose at ``clip.start``.  Without either, the rest pose.

    Returns
    -------
    SkinnedMesh
        ``body_mesh(skeleton)``, or ``body_mesh(skeleton, pose=first)``; the renderer, the web player and the
        glTF writer all dress a motion with it.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> body_for(humanoid()).n_vertices == body_mesh(humanoid()).n_vertices
    True
    """
    from ..skeleton.skeleton import WorldPose
    from .anatomy import body_plan

    if first is None and clip is not None:
        wp = clip.fk([clip.start])
        first = WorldPose(wp.rotations[0], wp.positions[0])
    skip = locator_joints(skeleton)
    if first is not None and body_plan(skeleton, skip) is None:
        if body_plan(skeleton, skip, np.asarray(first.positions)) is not None:
            return body_mesh(skeleton, pose=first)
    return body_mesh(skeleton)
