"""numba kernels of retargeting (the numpy paths in :mod:`quatrig.retarget.core` give the same answers).

Two kernels, one float64 signature each, ``cache=True``; numba is imported through :mod:`quatrig._kernels`
(its threading-layer choice) on the first large call, never when ``quatrig`` is imported.

- ``retarget_rotations``: target local rotations from source world rotations.  Frames run in parallel
  (``prange``, dynamic chunks of 64 frames); each frame walks the target joints parents first (world
  rotations into ``out``), then children first (local = parent world⁻¹ · world, in place): no scratch.
- ``retarget_clip``: the whole clip in one pass, from the source's *local* rotations and translations:
  per frame the source's world rotations of the joints the target reads (positions only along the root's
  and the feet's chains), the target's rotations as above, its translations (rest offsets, the root
  from the source's scaled position) and both figures' feet positions; unit norms and sign continuity are
  checked on the way, so the result can be a clip without the constructor's passes over the frames.
  Tasks of :data:`CLIP_CHUNK` frames, each with its source pose in a small scratch.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _kernels as _base

__all__ = ["retarget_rotations"]

_state: dict = {}


def _build_target_world(nb):
    """``target_world``: the world rotation of a target joint, inlined into both kernels.  A joint driven by
    two source joints (world rotations u and v) is ``drive2``: slerp(u·Pa[j], v·Pb[j], w[j]) on the shortest
    arc, as ``_kernels.slerp_np`` (θ from atan2 of |a−b| and |a+b|), renormalized, then · K[j]."""

    @nb.njit(inline="always", cache=True, nogil=True)
    def mul_row(uw, ux, uy, uz, Q, j):
        """The Hamilton product u · Q[j] (w, x, y, z)."""
        kw, kx, ky, kz = Q[j, 0], Q[j, 1], Q[j, 2], Q[j, 3]
        return (
            uw * kw - ux * kx - uy * ky - uz * kz,
            uw * kx + ux * kw + uy * kz - uz * ky,
            uw * ky - ux * kz + uy * kw + uz * kx,
            uw * kz + ux * ky - uy * kx + uz * kw,
        )

    @nb.njit(inline="always", cache=True, nogil=True)
    def drive2(uw, ux, uy, uz, vw, vx, vy, vz, Pa, Pb, K, w, j):
        aw, ax, ay, az = mul_row(uw, ux, uy, uz, Pa, j)
        bw, bx, by, bz = mul_row(vw, vx, vy, vz, Pb, j)
        d = aw * bw + ax * bx + ay * by + az * bz
        if d < 0:
            bw, bx, by, bz = -bw, -bx, -by, -bz
        dw, dx, dy, dz = aw - bw, ax - bx, ay - by, az - bz
        sw, sx, sy, sz = aw + bw, ax + bx, ay + by, az + bz
        theta = 2 * math.atan2(math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz),
                               math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz))  # fmt: skip
        t = w[j]
        if theta < 1e-6:
            wa, wb = 1.0 - t, t
        else:
            st = math.sin(theta)
            wa, wb = math.sin((1.0 - t) * theta) / st, math.sin(t * theta) / st
        uw, ux, uy, uz = wa * aw + wb * bw, wa * ax + wb * bx, wa * ay + wb * by, wa * az + wb * bz
        on = math.sqrt(uw * uw + ux * ux + uy * uy + uz * uz)
        return mul_row(uw / on, ux / on, uy / on, uz / on, K, j)

    @nb.njit(inline="always", cache=True, nogil=True)
    def target_world(j, m, p, src, world, a, b, w, K, Pa, Pb, rest):
        """World rotation of target joint ``j`` (mode ``m`` ≥ 0, parent ``p``) from the source's world
        rotations ``src`` (Js, 4) and the target's already found ``world`` (Jt, 4) (parents first):
        0 the parent's world · rest, 1 one source joint · K, 2 two source joints (:func:`drive2`)."""
        if m == 0:
            if p < 0:
                return rest[j, 0], rest[j, 1], rest[j, 2], rest[j, 3]
            return mul_row(world[p, 0], world[p, 1], world[p, 2], world[p, 3], rest, j)
        s = a[j]
        if m == 1:
            return mul_row(src[s, 0], src[s, 1], src[s, 2], src[s, 3], K, j)
        s2 = b[j]  # two source joints, a spine chain spread over the target's
        return drive2(src[s, 0], src[s, 1], src[s, 2], src[s, 3], src[s2, 0], src[s2, 1], src[s2, 2], src[s2, 3],
                      Pa, Pb, K, w, j)  # fmt: skip

    return target_world


def _build(nb, T):
    prange = nb.prange
    target_world = _build_target_world(nb)
    sig = T["void"](T["R3"], T["I1"], T["I1"], T["I1"], T["R1"], T["R2"], T["R2"], T["R2"], T["I1"], T["R2"],
                    T["W3"])  # fmt: skip

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def retarget_nb(S, mode, a, b, w, K, Pa, Pb, parents, rest, out):
        nf = S.shape[0]
        nt = out.shape[1]
        for f in prange(nf):
            # pass 1, parents first: the world rotation of every target joint, written into out[f]
            src, world = S[f], out[f]
            for j in range(nt):
                tw, tx, ty, tz = target_world(j, mode[j], parents[j], src, world, a, b, w, K, Pa, Pb, rest)
                world[j, 0], world[j, 1], world[j, 2], world[j, 3] = tw, tx, ty, tz
            # pass 2, children first: local = parent world⁻¹ · world (the parent's world is still there)
            for j in range(nt - 1, -1, -1):
                p = parents[j]
                if mode[j] == 0:
                    for c in range(4):
                        out[f, j, c] = rest[j, c]
                elif p >= 0:
                    uw, ux, uy, uz = out[f, p, 0], -out[f, p, 1], -out[f, p, 2], -out[f, p, 3]
                    kw, kx, ky, kz = out[f, j, 0], out[f, j, 1], out[f, j, 2], out[f, j, 3]
                    out[f, j, 0] = uw * kw - ux * kx - uy * ky - uz * kz
                    out[f, j, 1] = uw * kx + ux * kw + uy * kz - uz * ky
                    out[f, j, 2] = uw * ky - ux * kz + uy * kw + uz * kx
                    out[f, j, 3] = uw * kz + ux * ky - uy * kx + uz * kw

    return retarget_nb


def _kernel():
    k = _state.get("k")
    if k is None:
        _base.kernel("mul")  # imports numba the project's way (threading layer) and builds the type table
        k = _state["k"] = _build(_base._state["numba"], _base._state["types"])
    return k


def retarget_rotations(S, mode, a, b, w, K, Pa, Pb, parents, rest, out) -> np.ndarray:
    """Target local rotations ``out`` (F, Jt, 4) from source world rotations ``S`` (F, Js, 4) (numba)."""
    k = _kernel()
    nb = _base._state["numba"]
    old = nb.set_parallel_chunksize(64)
    try:
        k(S, mode, a, b, w, K, Pa, Pb, parents, rest, out)
    finally:
        nb.set_parallel_chunksize(old)
    return out


def _c_types(nb):
    """C-contiguous array types (the innermost stride known to the compiler): the fused kernel's inputs are
    made contiguous by its caller and its outputs are fresh arrays."""
    t = nb.types
    return {"R1": t.Array(t.float64, 1, "C", readonly=True), "R2": t.Array(t.float64, 2, "C", readonly=True),
            "R3": t.Array(t.float64, 3, "C", readonly=True), "W3": t.Array(t.float64, 3, "C"),
            "I1": t.Array(t.int64, 1, "C", readonly=True)}  # fmt: skip


def _build_clip(nb, T):
    """The whole clip in one pass: source FK (rotations; positions only where asked), target rotations, root."""
    prange = nb.prange
    target_world = _build_target_world(nb)
    C = _c_types(nb)
    sig = T["void"](C["R3"], C["R3"], C["I1"], C["I1"], C["I1"], C["I1"], C["I1"], C["R1"], C["R2"], C["R2"],
                    C["R2"], C["I1"], C["R2"], C["R2"], C["I1"], C["R1"], C["I1"], C["I1"], C["I1"], C["W3"], C["W3"],
                    C["W3"], C["W3"], nb.types.Array(nb.types.int64, 1, "C"), T["i8"])  # fmt: skip

    @nb.njit(sig, parallel=True, cache=True, nogil=True, fastmath={"contract"})  # fused multiply-adds
    def retarget_clip_nb(R, Tr, sparents, need, mode, a, b, w, K, Pa, Pb, parents, rest, offsets, ri, rf, sfeet,
                         tchain, tfeet, out, out_t, feet_s, feet_t, bad, chunk):  # fmt: skip
        nf = R.shape[0]
        ns = R.shape[1]
        nt = out.shape[1]
        nchunks = (nf + chunk - 1) // chunk
        root, rpar, an0, an1, rsrc = ri[0], ri[1], ri[2], ri[3], ri[4]
        scale = rf[0]
        for c in prange(nchunks):
            W = np.empty((ns, 4))
            P = np.empty((ns, 3))
            PT = np.empty((nt, 3))
            f0 = c * chunk
            f1 = min(nf, f0 + chunk)
            flag = 0
            dev = 0.0  # the largest | |q|² − 1 | and the smallest dot with the previous frame, checked per task
            mind = 1.0
            for f in range(f0, f1):
                # source FK, parents first: world rotations of the joints the target reads, positions of the
                # few the root and the feet need (need 1: rotation, 2: rotation and position)
                for j in range(ns):
                    nd = need[j]
                    if nd == 0:
                        continue
                    p = sparents[j]
                    lw, lx, ly, lz = R[f, j, 0], R[f, j, 1], R[f, j, 2], R[f, j, 3]
                    if p < 0:
                        W[j, 0], W[j, 1], W[j, 2], W[j, 3] = lw, lx, ly, lz
                        if nd == 2:
                            P[j, 0], P[j, 1], P[j, 2] = Tr[f, j, 0], Tr[f, j, 1], Tr[f, j, 2]
                        continue
                    uw, ux, uy, uz = W[p, 0], W[p, 1], W[p, 2], W[p, 3]
                    W[j, 0] = uw * lw - ux * lx - uy * ly - uz * lz
                    W[j, 1] = uw * lx + ux * lw + uy * lz - uz * ly
                    W[j, 2] = uw * ly - ux * lz + uy * lw + uz * lx
                    W[j, 3] = uw * lz + ux * ly - uy * lx + uz * lw
                    if nd == 2:
                        tx, ty, tz = Tr[f, j, 0], Tr[f, j, 1], Tr[f, j, 2]
                        cx = 2.0 * (uy * tz - uz * ty)
                        cy = 2.0 * (uz * tx - ux * tz)
                        cz = 2.0 * (ux * ty - uy * tx)
                        P[j, 0] = P[p, 0] + tx + uw * cx + (uy * cz - uz * cy)
                        P[j, 1] = P[p, 1] + ty + uw * cy + (uz * cx - ux * cz)
                        P[j, 2] = P[p, 2] + tz + uw * cz + (ux * cy - uy * cx)
                # target world rotations, parents first, into out[f] (mode −1: an unmapped joint whose world
                # rotation nothing reads, skipped)
                world = out[f]
                for j in range(nt):
                    m = mode[j]
                    if m >= 0:
                        tw, tx, ty, tz = target_world(j, m, parents[j], W, world, a, b, w, K, Pa, Pb, rest)
                        world[j, 0], world[j, 1], world[j, 2], world[j, 3] = tw, tx, ty, tz
                # translations: the rest offsets, and the root from the source's scaled position
                for j in range(nt):
                    out_t[f, j, 0], out_t[f, j, 1], out_t[f, j, 2] = offsets[j, 0], offsets[j, 1], offsets[j, 2]
                if root >= 0:
                    if an0 >= 0:  # 'legs': scale·(source hip joints' midpoint) − hips world · legs offset
                        uw, ux, uy, uz = out[f, root, 0], out[f, root, 1], out[f, root, 2], out[f, root, 3]
                        tx, ty, tz = rf[1], rf[2], rf[3]
                        cx = 2.0 * (uy * tz - uz * ty)
                        cy = 2.0 * (uz * tx - ux * tz)
                        cz = 2.0 * (ux * ty - uy * tx)
                        px = scale * 0.5 * (P[an0, 0] + P[an1, 0]) - (tx + uw * cx + (uy * cz - uz * cy))
                        py = scale * 0.5 * (P[an0, 1] + P[an1, 1]) - (ty + uw * cy + (uz * cx - ux * cz))
                        pz = scale * 0.5 * (P[an0, 2] + P[an1, 2]) - (tz + uw * cz + (ux * cy - uy * cx))
                    else:  # 'hips': the source joint's position, scaled
                        px, py, pz = scale * P[rsrc, 0], scale * P[rsrc, 1], scale * P[rsrc, 2]
                    if rpar >= 0:  # into the (rest) parent's frame
                        uw, ux, uy, uz = rf[4], rf[5], rf[6], rf[7]
                        tx, ty, tz = px - rf[8], py - rf[9], pz - rf[10]
                        cx = 2.0 * (uy * tz - uz * ty)
                        cy = 2.0 * (uz * tx - ux * tz)
                        cz = 2.0 * (ux * ty - uy * tx)
                        px = tx + uw * cx + (uy * cz - uz * cy)
                        py = ty + uw * cy + (uz * cx - ux * cz)
                        pz = tz + uw * cz + (ux * cy - uy * cx)
                    out_t[f, root, 0], out_t[f, root, 1], out_t[f, root, 2] = px, py, pz
                # the feet: the source's positions, and the target's along its feet chains
                for k in range(sfeet.shape[0]):
                    s = sfeet[k]
                    feet_s[f, k, 0], feet_s[f, k, 1], feet_s[f, k, 2] = P[s, 0], P[s, 1], P[s, 2]
                for j in tchain:
                    p = parents[j]
                    tx, ty, tz = out_t[f, j, 0], out_t[f, j, 1], out_t[f, j, 2]
                    if p < 0:
                        PT[j, 0], PT[j, 1], PT[j, 2] = tx, ty, tz
                        continue
                    uw, ux, uy, uz = out[f, p, 0], out[f, p, 1], out[f, p, 2], out[f, p, 3]
                    cx = 2.0 * (uy * tz - uz * ty)
                    cy = 2.0 * (uz * tx - ux * tz)
                    cz = 2.0 * (ux * ty - uy * tx)
                    PT[j, 0] = PT[p, 0] + tx + uw * cx + (uy * cz - uz * cy)
                    PT[j, 1] = PT[p, 1] + ty + uw * cy + (uz * cx - ux * cz)
                    PT[j, 2] = PT[p, 2] + tz + uw * cz + (ux * cy - uy * cx)
                for k in range(tfeet.shape[0]):
                    s = tfeet[k]
                    feet_t[f, k, 0], feet_t[f, k, 1], feet_t[f, k, 2] = PT[s, 0], PT[s, 1], PT[s, 2]
                # local = parent world⁻¹ · world, children first (in place); unit norms (to the clip
                # constructor's 2e-12 on |q|²) and sign continuity with the previous frame of the chunk are
                # checked on the way (flags 2 and 1: the caller normalizes or unrolls, which is rare)
                for j in range(nt - 1, -1, -1):
                    p = parents[j]
                    if mode[j] <= 0:
                        kw, kx, ky, kz = rest[j, 0], rest[j, 1], rest[j, 2], rest[j, 3]
                    else:
                        kw, kx, ky, kz = out[f, j, 0], out[f, j, 1], out[f, j, 2], out[f, j, 3]
                        if p >= 0:
                            uw, ux, uy, uz = out[f, p, 0], -out[f, p, 1], -out[f, p, 2], -out[f, p, 3]
                            kw, kx, ky, kz = (
                                uw * kw - ux * kx - uy * ky - uz * kz,
                                uw * kx + ux * kw + uy * kz - uz * ky,
                                uw * ky - ux * kz + uy * kw + uz * kx,
                                uw * kz + ux * ky - uy * kx + uz * kw,
                            )
                        dev = max(dev, abs(kw * kw + kx * kx + ky * ky + kz * kz - 1.0))
                    out[f, j, 0], out[f, j, 1], out[f, j, 2], out[f, j, 3] = kw, kx, ky, kz
                    if f > f0:
                        g = f - 1
                        mind = min(mind, kw * out[g, j, 0] + kx * out[g, j, 1] + ky * out[g, j, 2] + kz * out[g, j, 3])
            if dev > 2e-12:
                flag |= 2
            if mind < 0:
                flag |= 1
            bad[c] = flag

    return retarget_clip_nb


#: Frames per parallel task of :func:`retarget_clip` (each task keeps its source pose in a small scratch).
CLIP_CHUNK = 64


def retarget_clip(R, Tr, sparents, need, mode, a, b, w, K, Pa, Pb, parents, rest, offsets, ri, rf, sfeet, tchain,
                  tfeet, out, out_t, feet_s, feet_t) -> tuple[bool, bool]:  # fmt: skip
    """Fused retargeting of a clip (numba): ``out`` (F, Jt, 4) local rotations, ``out_t`` (F, Jt, 3), and the
    world positions of the source's feet ``feet_s`` (F, Ks, 3) and of the target's ``feet_t`` (F, Kt, 3).

    Returns (unit, continuous): whether every rotation's |q|² is within 2e-12 of 1, and whether they are
    sign-continuous along frames (else the caller normalizes or unrolls them).
    """
    k = _state.get("clip")
    if k is None:
        _base.kernel("mul")
        k = _state["clip"] = _build_clip(_base._state["numba"], _base._state["types"])
    c = np.ascontiguousarray  # the kernel's types are C-contiguous (a no-op on what the plan holds)
    R, Tr, sparents, need, mode, a, b, w, K, Pa, Pb, parents, rest, offsets, ri, rf, sfeet, tchain, tfeet = (
        c(x) for x in (R, Tr, sparents, need, mode, a, b, w, K, Pa, Pb, parents, rest, offsets, ri, rf, sfeet, tchain,
                       tfeet))  # fmt: skip
    nf = R.shape[0]
    bad = np.zeros(max(1, -(-nf // CLIP_CHUNK)), dtype=np.int64)
    k(R, Tr, sparents, need, mode, a, b, w, K, Pa, Pb, parents, rest, offsets, ri, rf, sfeet, tchain, tfeet, out,
      out_t, feet_s, feet_t, bad, CLIP_CHUNK)  # fmt: skip
    flags = int(np.bitwise_or.reduce(bad))
    starts = np.arange(CLIP_CHUNK, nf, CLIP_CHUNK)
    continuous = not (flags & 1 or (len(starts) and np.any(np.einsum("fji,fji->fj", out[starts], out[starts - 1]) < 0)))
    return not flags & 2, continuous


def _build_stance(nb, T):
    """Contacts of the source's ankles (one thread per ankle) and the stance correction, serial over frames,
    no temporaries."""
    prange = nb.prange
    sig = T["i8"](T["R3"], T["R3"], T["I1"], T["I1"], T["R1"], T["f8"], T["R1"], T["f8"], T["f8"], T["f8"],
                  T["i8"], T["f8"], T["W2"], nb.types.Array(nb.types.boolean, 2, "A"))  # fmt: skip

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def stance_nb(feet_s, feet_t, ks, kt, t, dx, level, height, speed, hyst, min_frames, scale, out, mask):
        nf = feet_s.shape[0]
        nk = ks.shape[0]
        # contacts as quatrig.anim.contacts detects them: low and slow (3-D speed by np.gradient's formulas on
        # the frame times: uniform spacing dx when dx > 0), with hysteresis, runs shorter than min_frames dropped
        for k in prange(nk):  # one ankle per thread (mask is (K, F): no two threads write one cache line)
            s = ks[k]
            state = False
            run = 0
            for f in range(nf):
                if nf < 2:
                    v = 0.0
                else:
                    if dx > 0 and 0 < f < nf - 1:
                        d2 = 2.0 * dx
                        vx = (feet_s[f + 1, s, 0] - feet_s[f - 1, s, 0]) / d2
                        vy = (feet_s[f + 1, s, 1] - feet_s[f - 1, s, 1]) / d2
                        vz = (feet_s[f + 1, s, 2] - feet_s[f - 1, s, 2]) / d2
                    elif f == 0:
                        d0 = dx if dx > 0 else t[1] - t[0]
                        vx = (feet_s[1, s, 0] - feet_s[0, s, 0]) / d0
                        vy = (feet_s[1, s, 1] - feet_s[0, s, 1]) / d0
                        vz = (feet_s[1, s, 2] - feet_s[0, s, 2]) / d0
                    elif f == nf - 1:
                        d0 = dx if dx > 0 else t[f] - t[f - 1]
                        vx = (feet_s[f, s, 0] - feet_s[f - 1, s, 0]) / d0
                        vy = (feet_s[f, s, 1] - feet_s[f - 1, s, 1]) / d0
                        vz = (feet_s[f, s, 2] - feet_s[f - 1, s, 2]) / d0
                    else:
                        dx1 = t[f] - t[f - 1]
                        dx2 = t[f + 1] - t[f]
                        a = -dx2 / (dx1 * (dx1 + dx2))
                        b = (dx2 - dx1) / (dx1 * dx2)
                        c = dx1 / (dx2 * (dx1 + dx2))
                        vx = a * feet_s[f - 1, s, 0] + b * feet_s[f, s, 0] + c * feet_s[f + 1, s, 0]
                        vy = a * feet_s[f - 1, s, 1] + b * feet_s[f, s, 1] + c * feet_s[f + 1, s, 1]
                        vz = a * feet_s[f - 1, s, 2] + b * feet_s[f, s, 2] + c * feet_s[f + 1, s, 2]
                    v = math.sqrt(vx * vx + vy * vy + vz * vz)
                above = feet_s[f, s, 1] - level[k]
                if above < height and v < speed:
                    state = True
                elif above > height * (1 + hyst) or v > speed * (1 + hyst):
                    state = False
                mask[k, f] = state
                if state:
                    run += 1
                else:
                    if 0 < run < min_frames:
                        for g in range(f - run, f):
                            mask[k, g] = False
                    run = 0
            if 0 < run < min_frames:
                for g in range(nf - run, nf):
                    mask[k, g] = False
        # the correction: between two frames where ankles are planted in both, the root moves by the mean of
        # (scaled source step − target step) over those ankles; summed over frames
        out[0, 0] = 0.0
        out[0, 1] = 0.0
        pairs = 0
        for f in range(1, nf):
            n = 0
            for k in range(nk):
                if mask[k, f - 1] and mask[k, f]:
                    n += 1
            sx, sz = 0.0, 0.0
            if n:
                pairs += 1
                w = 1.0 / n
                for k in range(nk):
                    if mask[k, f - 1] and mask[k, f]:
                        s, r = ks[k], kt[k]
                        ex = (feet_s[f, s, 0] - feet_s[f - 1, s, 0]) * scale - feet_t[f, r, 0] + feet_t[f - 1, r, 0]
                        ez = (feet_s[f, s, 2] - feet_s[f - 1, s, 2]) * scale - feet_t[f, r, 2] + feet_t[f - 1, r, 2]
                        sx += ex * w
                        sz += ez * w
            out[f, 0] = out[f - 1, 0] + sx
            out[f, 1] = out[f - 1, 1] + sz
        return pairs

    return stance_nb


def stance(feet_s, feet_t, ks, kt, t, dx, level, height, speed, hyst, min_frames, scale, out, mask) -> int:
    """The stance correction ``out`` (F, 2) and the ankles' contacts ``mask`` (K, F) (numba, a thread per ankle);
    returns the number of frame pairs with a planted ankle."""
    k = _state.get("stance")
    if k is None:
        _base.kernel("mul")
        k = _state["stance"] = _build_stance(_base._state["numba"], _base._state["types"])
    return k(feet_s, feet_t, ks, kt, t, dx, level, height, speed, hyst, min_frames, scale, out, mask)
