"""numba kernel for the hot IK loop (position FABRIK of single chains), with a numpy path giving the same
answers.  numba is reached only through :mod:`quatrig._kernels` (its threading-layer choice and the
``QUATRIG_NUMBA`` switch); nothing here imports numba at module import time.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .. import _kernels as K

__all__ = [
    "fabrik_chain",
    "fabrik_chain_np",
    "fabrik_chain_rotations",
    "ccd_chain_rotations",
    "two_bone_rows",
    "two_bone_pose",
    "norm2_range",
    "clamp_rows",
    "use_numba",
]

_CHUNK = 256  # frames per scheduling chunk
_built: dict = {}


def use_numba(n: int) -> bool:
    return n >= 256 and K.numba_enabled()


def _numba():
    """numba, imported (and its threading layer chosen) the way :mod:`quatrig._kernels` does it."""
    if "numba" not in K._state:
        K.kernel("mul")  # imports numba, chooses the threading layer, builds the shared types
    return K._state["numba"]


# ----------------------------------------------------------------------------- per-element helpers
# Plain functions, jitted once into module globals by _jit_helpers: kernels reach them as
# globals, which keeps numba's on-disk cache valid across processes (closures over dispatchers do not).
def _py_qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)  # fmt: skip


def _py_qrot(w, x, y, z, vx, vy, vz):
    cx = 2.0 * (y * vz - z * vy)
    cy = 2.0 * (z * vx - x * vz)
    cz = 2.0 * (x * vy - y * vx)
    return vx + w * cx + (y * cz - z * cy), vy + w * cy + (z * cx - x * cz), vz + w * cz + (x * cy - y * cx)


def _py_perp(ux, uy, uz):
    ax, ay, az = abs(ux), abs(uy), abs(uz)
    if ax <= ay and ax <= az:
        bx, by, bz = 1.0, 0.0, 0.0
    elif ay <= az:
        bx, by, bz = 0.0, 1.0, 0.0
    else:
        bx, by, bz = 0.0, 0.0, 1.0
    x, y, z = uy * bz - uz * by, uz * bx - ux * bz, ux * by - uy * bx
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return 1.0, 0.0, 0.0
    return x / n, y / n, z / n


def _py_between(ux, uy, uz, vx, vy, vz):
    nu = math.sqrt(ux * ux + uy * uy + uz * uz)
    nv = math.sqrt(vx * vx + vy * vy + vz * vz)
    if nu < 1e-12 or nv < 1e-12:
        return 1.0, 0.0, 0.0, 0.0
    ux, uy, uz = ux / nu, uy / nu, uz / nu
    vx, vy, vz = vx / nv, vy / nv, vz / nv
    w = 1.0 + (ux * vx + uy * vy + uz * vz)
    x, y, z = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    if w < 1e-12:
        x, y, z = _j_perp(ux, uy, uz)
        w = 0.0
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


def _py_between_unit(ux, uy, uz, vx, vy, vz):
    """:func:`_py_between` of two unit vectors (no normalization of the inputs)."""
    w = 1.0 + (ux * vx + uy * vy + uz * vz)
    x, y, z = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    if w < 1e-12:
        x, y, z = _j_perp(ux, uy, uz)
        w = 0.0
    inv = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return w * inv, x * inv, y * inv, z * inv


def _py_wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def _py_fabrik_frame(pos, f, lengths, bx, by, bz, tx, ty, tz, tol, max_iter):
    nj = pos.shape[1]
    total = 0.0
    for i in range(nj - 1):
        total += lengths[i]
    dx, dy, dz = tx - bx, ty - by, tz - bz
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist >= total:
        # unreachable: straight toward the target
        if dist > 1e-300:
            ux, uy, uz = dx / dist, dy / dist, dz / dist
        else:
            ux, uy, uz = 0.0, 0.0, 0.0
        acc = 0.0
        pos[f, 0, 0], pos[f, 0, 1], pos[f, 0, 2] = bx, by, bz
        for i in range(nj - 1):
            acc += lengths[i]
            pos[f, i + 1, 0] = bx + ux * acc
            pos[f, i + 1, 1] = by + uy * acc
            pos[f, i + 1, 2] = bz + uz * acc
        return 1
    k = 0
    ex, ey, ez = pos[f, nj - 1, 0] - tx, pos[f, nj - 1, 1] - ty, pos[f, nj - 1, 2] - tz
    err = math.sqrt(ex * ex + ey * ey + ez * ez)
    while err > tol and k < max_iter:
        # backward: from the target to the base
        pos[f, nj - 1, 0], pos[f, nj - 1, 1], pos[f, nj - 1, 2] = tx, ty, tz
        for i in range(nj - 2, -1, -1):
            vx = pos[f, i, 0] - pos[f, i + 1, 0]
            vy = pos[f, i, 1] - pos[f, i + 1, 1]
            vz = pos[f, i, 2] - pos[f, i + 1, 2]
            d = math.sqrt(vx * vx + vy * vy + vz * vz)
            s = lengths[i] / d if d > 1e-300 else 0.0
            pos[f, i, 0] = pos[f, i + 1, 0] + vx * s
            pos[f, i, 1] = pos[f, i + 1, 1] + vy * s
            pos[f, i, 2] = pos[f, i + 1, 2] + vz * s
        # forward: from the base to the effector
        pos[f, 0, 0], pos[f, 0, 1], pos[f, 0, 2] = bx, by, bz
        for i in range(nj - 1):
            vx = pos[f, i + 1, 0] - pos[f, i, 0]
            vy = pos[f, i + 1, 1] - pos[f, i, 1]
            vz = pos[f, i + 1, 2] - pos[f, i, 2]
            d = math.sqrt(vx * vx + vy * vy + vz * vz)
            s = lengths[i] / d if d > 1e-300 else 0.0
            pos[f, i + 1, 0] = pos[f, i, 0] + vx * s
            pos[f, i + 1, 1] = pos[f, i, 1] + vy * s
            pos[f, i + 1, 2] = pos[f, i, 2] + vz * s
        k += 1
        ex, ey, ez = pos[f, nj - 1, 0] - tx, pos[f, nj - 1, 1] - ty, pos[f, nj - 1, 2] - tz
        err = math.sqrt(ex * ex + ey * ey + ez * ez)
    return k


def _py_two_bone_core(pr, wr, pm, wm, rm, a, b, c, g, has_pole, pl, hinged, rest_m, axis_m, lo, hi, soft, twist):
    """Two-bone IK of one pose from its world frames: the parent of the root (pr), the root (wr), the
    parent of the mid (pm), the mid (m) world rotations, the mid's local rotation (rm), the root, mid and
    end world positions (a, b, c), the target (g) and pole (pl); returns the new local rotations of the
    root and the mid (8 floats), the steps of :func:`quatrig.ik.two_bone.solve_two_bone`'s numpy path."""
    prw, prx, pry, prz = pr
    wrw, wrx, wry, wrz = wr
    pmw, pmx, pmy, pmz = pm
    mw, mx, my, mz = wm
    rmw, rmx, rmy, rmz = rm
    ax_, ay_, az_ = a
    bx_, by_, bz_ = b
    cx_, cy_, cz_ = c
    gx, gy, gz = g
    plx, ply, plz = pl
    theta = 0.0
    hx, hy, hz = 0.0, 0.0, 0.0
    if hinged:
        # project the mid onto its hinge: d = rest⁻¹ r, twist angle about the axis, clamped
        dw, dx, dy, dz = _j_qmul(rest_m[0], -rest_m[1], -rest_m[2], -rest_m[3], rmw, rmx,
                              rmy, rmz)  # fmt: skip
        if dw < 0:
            dw, dx, dy, dz = -dw, -dx, -dy, -dz
        tau = 2.0 * math.atan2(dx * axis_m[0] + dy * axis_m[1] + dz * axis_m[2], dw)
        if hi - lo < 2 * math.pi - 1e-12:
            if tau < lo - 1e-9 or tau > hi + 1e-9:
                dlo = abs(_j_wrap(tau - lo))
                dhi = abs(_j_wrap(tau - hi))
                tau = lo if dlo <= dhi else hi
            else:
                tau = min(max(tau, lo), hi)
        s, c = math.sin(0.5 * tau), math.cos(0.5 * tau)
        rw, rx, ry, rz = _j_qmul(rest_m[0], rest_m[1], rest_m[2], rest_m[3], c, axis_m[0] * s, axis_m[1] * s,
                              axis_m[2] * s)  # fmt: skip
        m2w, m2x, m2y, m2z = _j_qmul(pmw, pmx, pmy, pmz, rw, rx, ry, rz)
        lx, ly, lz = _j_qrot(mw, -mx, -my, -mz, cx_ - bx_, cy_ - by_, cz_ - bz_)
        ex, ey, ez = _j_qrot(m2w, m2x, m2y, m2z, lx, ly, lz)
        cx_, cy_, cz_ = bx_ + ex, by_ + ey, bz_ + ez
        mw, mx, my, mz = m2w, m2x, m2y, m2z
        fw, fx, fy, fz = _j_qmul(pmw, pmx, pmy, pmz, rest_m[0], rest_m[1], rest_m[2], rest_m[3])
        hx, hy, hz = _j_qrot(fw, fx, fy, fz, axis_m[0], axis_m[1], axis_m[2])
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        if hn < 1e-12:
            hx, hy, hz = 0.0, 0.0, 0.0
        else:
            inv = 1.0 / hn
            hx, hy, hz = hx * inv, hy * inv, hz * inv
        theta = tau
    xx, xy, xz = bx_ - ax_, by_ - ay_, bz_ - az_
    yx, yy, yz = cx_ - bx_, cy_ - by_, cz_ - bz_
    l1 = math.sqrt(xx * xx + xy * xy + xz * xz)
    l2 = math.sqrt(yx * yx + yy * yy + yz * yz)
    if not hinged:
        hx, hy, hz = xy * yz - xz * yy, xz * yx - xx * yz, xx * yy - xy * yx
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        if hn < 1e-12:
            fx, fy, fz = 0.0, 0.0, 0.0
            if has_pole:
                qx, qy, qz = plx - ax_, ply - ay_, plz - az_
                fx, fy, fz = xy * qz - xz * qy, xz * qx - xx * qz, xx * qy - xy * qx
            fn = math.sqrt(fx * fx + fy * fy + fz * fz)
            if fn < 1e-12:
                if l1 < 1e-12:
                    fx, fy, fz = _j_perp(0.0, 1.0, 0.0)
                else:
                    fx, fy, fz = _j_perp(xx / l1, xy / l1, xz / l1)
            else:
                inv = 1.0 / fn
                fx, fy, fz = fx * inv, fy * inv, fz * inv
            hx, hy, hz = fx, fy, fz
        else:
            inv = 1.0 / hn
            hx, hy, hz = hx * inv, hy * inv, hz * inv
    tx, ty, tz = gx - ax_, gy - ay_, gz - az_
    dist = math.sqrt(tx * tx + ty * ty + tz * tz)
    tn = dist
    length = l1 + l2
    if soft > 0:
        ds = soft * length
        da = length - ds
        if dist > da and ds > 0:
            dist = da + ds * (1.0 - math.exp(-(dist - da) / ds))
    d = min(max(dist, abs(l1 - l2)), length)
    yh = yx * hx + yy * hy + yz * hz
    px_, py_, pz_ = yx - yh * hx, yy - yh * hy, yz - yh * hz
    k = (xx * hx + xy * hy + xz * hz) * yh
    big_a = xx * px_ + xy * py_ + xz * pz_
    cx2, cy2, cz2 = hy * pz_ - hz * py_, hz * px_ - hx * pz_, hx * py_ - hy * px_
    big_b = xx * cx2 + xy * cy2 + xz * cz2
    amp = math.sqrt(big_a * big_a + big_b * big_b)
    g = 0.5 * (d * d - l1 * l1 - l2 * l2)
    cosv = min(max((g - k) / (amp if amp > 1e-300 else 1.0), -1.0), 1.0)
    bendable = amp > 1e-12 * max(l1 * l2, 1e-300)
    if hinged:
        phi0 = math.atan2(big_b, big_a)
        spread = 0.0 if d >= length else math.acos(cosv)
        c1 = min(max(theta + _j_wrap(phi0 + spread), lo), hi) - theta
        c2 = min(max(theta + _j_wrap(phi0 - spread), lo), hi) - theta
        r1 = l1 * l1 + l2 * l2 + 2 * (k + big_a * math.cos(c1) + big_b * math.sin(c1))
        r2_ = l1 * l1 + l2 * l2 + 2 * (k + big_a * math.cos(c2) + big_b * math.sin(c2))
        s1 = abs(math.sqrt(max(r1, 0.0)) - d) + 1e-9 * abs(c1)
        s2 = abs(math.sqrt(max(r2_, 0.0)) - d) + 1e-9 * abs(c2)
        phi = c1 if s1 <= s2 else c2
        if not bendable:
            phi = 0.0
        sp, cp = math.sin(0.5 * phi), math.cos(0.5 * phi)
        bw, bx, by, bz = cp, hx * sp, hy * sp, hz * sp
    else:
        inv = 1.0 / (amp if amp > 1e-300 else 1.0)
        c0, s0 = big_a * inv, big_b * inv
        if d >= length:
            cs, ss = 1.0, 0.0
        else:
            cs, ss = cosv, math.sqrt(max(1.0 - cosv * cosv, 0.0))
        cos1, sin1 = c0 * cs - s0 * ss, s0 * cs + c0 * ss
        cos2, sin2 = c0 * cs + s0 * ss, s0 * cs - c0 * ss
        if not bendable:
            cphi, sphi = 1.0, 0.0
        elif cos1 >= cos2:
            cphi, sphi = cos1, sin1
        else:
            cphi, sphi = cos2, sin2
        bw = 1.0 + cphi
        if bw < 1e-12:
            bw, bx, by, bz = 0.0, hx, hy, hz
        else:
            bx, by, bz = sphi * hx, sphi * hy, sphi * hz
        bn = math.sqrt(bw * bw + bx * bx + by * by + bz * bz)
        if bn < 1e-12:
            bw, bx, by, bz = 1.0, 0.0, 0.0, 0.0
        else:
            inv = 1.0 / bn
            bw, bx, by, bz = bw * inv, bx * inv, by * inv, bz * inv
    nw, nx, ny, nz = _j_qmul(bw, bx, by, bz, mw, mx, my, mz)
    nw, nx, ny, nz = _j_qmul(pmw, -pmx, -pmy, -pmz, nw, nx, ny, nz)
    nn = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    inv = 1.0 / nn
    mid_w, mid_x, mid_y, mid_z = nw * inv, nx * inv, ny * inv, nz * inv
    ryx, ryy, ryz = _j_qrot(bw, bx, by, bz, yx, yy, yz)
    ex, ey, ez = bx_ + ryx - ax_, by_ + ryy - ay_, bz_ + ryz - az_
    en = math.sqrt(ex * ex + ey * ey + ez * ez)
    if en < 1e-12:
        if l1 < 1e-12:
            edx, edy, edz = 0.0, 1.0, 0.0
        else:
            edx, edy, edz = xx / l1, xy / l1, xz / l1
    else:
        inv = 1.0 / en
        edx, edy, edz = ex * inv, ey * inv, ez * inv
    if tn < 1e-12:
        ux, uy, uz = edx, edy, edz
    else:
        inv = 1.0 / tn
        ux, uy, uz = tx * inv, ty * inv, tz * inv
    if en < 1e-12:
        qw, qx, qy, qz = 1.0, 0.0, 0.0, 0.0
    else:
        qw, qx, qy, qz = _j_between_unit(edx, edy, edz, ux, uy, uz)
    sw_w, sw_x, sw_y, sw_z = 1.0, 0.0, 0.0, 0.0
    if has_pole:
        b1x, b1y, b1z = _j_qrot(qw, qx, qy, qz, xx, xy, xz)
        bd = b1x * ux + b1y * uy + b1z * uz
        mpx, mpy, mpz = b1x - bd * ux, b1y - bd * uy, b1z - bd * uz
        ppx, ppy, ppz = plx - ax_, ply - ay_, plz - az_
        pd = ppx * ux + ppy * uy + ppz * uz
        ppx, ppy, ppz = ppx - pd * ux, ppy - pd * uy, ppz - pd * uz
        mpn = math.sqrt(mpx * mpx + mpy * mpy + mpz * mpz)
        ppn = math.sqrt(ppx * ppx + ppy * ppy + ppz * ppz)
        if mpn > 1e-9 * max(l1, 1e-300) and ppn > 1e-12:
            crx, cry, crz = mpy * ppz - mpz * ppy, mpz * ppx - mpx * ppz, mpx * ppy - mpy * ppx
            w = mpn * ppn + (mpx * ppx + mpy * ppy + mpz * ppz)
            if w <= 1e-12 * max(mpn * ppn, 1e-300):
                sw_w, ap = 0.0, 1.0
            else:
                sw_w, ap = w, ux * crx + uy * cry + uz * crz
            sw_x, sw_y, sw_z = ap * ux, ap * uy, ap * uz
            sn = math.sqrt(sw_w * sw_w + sw_x * sw_x + sw_y * sw_y + sw_z * sw_z)
            if sn < 1e-12:
                sw_w, sw_x, sw_y, sw_z = 1.0, 0.0, 0.0, 0.0
            else:
                inv = 1.0 / sn
                sw_w, sw_x, sw_y, sw_z = sw_w * inv, sw_x * inv, sw_y * inv, sw_z * inv
    if twist != 0.0:
        sp, cp = math.sin(0.5 * twist), math.cos(0.5 * twist)
        sw_w, sw_x, sw_y, sw_z = _j_qmul(cp, ux * sp, uy * sp, uz * sp, sw_w, sw_x, sw_y, sw_z)
    big_w, big_x, big_y, big_z = _j_qmul(sw_w, sw_x, sw_y, sw_z, qw, qx, qy, qz)
    nw, nx, ny, nz = _j_qmul(big_w, big_x, big_y, big_z, wrw, wrx, wry, wrz)
    nw, nx, ny, nz = _j_qmul(prw, -prx, -pry, -prz, nw, nx, ny, nz)
    nn = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    inv = 1.0 / nn
    return nw * inv, nx * inv, ny * inv, nz * inv, mid_w, mid_x, mid_y, mid_z


# the jitted helpers (set by _jit_helpers before any kernel compiles)
_j_qmul = _j_qrot = _j_perp = _j_between = _j_between_unit = _j_wrap = _j_fabrik_frame = _j_two_bone_core = None
_j_ellipse_project = _j_clamp_one = None


def _jit_helpers(nb) -> None:
    g = globals()
    if g["_j_qmul"] is not None:
        return
    for name in (
        "qmul",
        "qrot",
        "perp",
        "between",
        "between_unit",
        "wrap",
        "fabrik_frame",
        "two_bone_core",
        "ellipse_project",
        "clamp_one",
    ):
        g["_j_" + name] = nb.njit(cache=True)(g["_py_" + name])  # LLVM inlines them; numba's IR inlining
        # (inline="always") made the two-bone kernel take 90 s to compile on a loaded machine, for no speed


def _build_fabrik(nb):
    t = nb.types
    f8, i8 = t.float64, t.int64
    r2 = t.Array(f8, 2, "A", readonly=True)
    w3 = t.Array(f8, 3, "A")
    i1 = t.Array(i8, 1, "A")
    sig = t.void(w3, r2, r2, r2, f8, i8, i1)
    _jit_helpers(nb)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def fabrik_nb(pos, target, lengths, base, tol, max_iter, iters):
        for f in nb.prange(pos.shape[0]):
            iters[f] = _j_fabrik_frame(pos, f, lengths[f], base[f, 0], base[f, 1], base[f, 2], target[f, 0],
                                    target[f, 1], target[f, 2], tol, max_iter)  # fmt: skip

    return fabrik_nb


def _build_fabrik_rot(nb):
    """Fused single-chain FABRIK on rotations: chain FK, position FABRIK, then each joint aimed at the
    new positions (shortest arc), as :func:`fabrik_chain_rotations_np`."""
    t = nb.types
    f8, i8 = t.float64, t.int64
    r3 = t.Array(f8, 3, "A", readonly=True)
    r2 = t.Array(f8, 2, "A", readonly=True)
    w3 = t.Array(f8, 3, "A")
    i1 = t.Array(i8, 1, "A")
    sig = t.void(w3, r3, r2, r2, r2, f8, i8, i1, w3)
    _jit_helpers(nb)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def fabrik_rot_nb(local, offs, base_pos, base_pw, target, tol, max_iter, iters, pos):
        n, nj = local.shape[0], local.shape[1]
        scratch = np.empty((n, nj - 1))  # bone lengths, one row per frame (one allocation)
        for f in nb.prange(n):
            lengths = scratch[f]
            for i in range(nj - 1):
                ox, oy, oz = offs[f, i + 1, 0], offs[f, i + 1, 1], offs[f, i + 1, 2]
                lengths[i] = math.sqrt(ox * ox + oy * oy + oz * oz)
            # chain FK
            pw0, pw1, pw2, pw3 = base_pw[f, 0], base_pw[f, 1], base_pw[f, 2], base_pw[f, 3]
            px, py, pz = base_pos[f, 0], base_pos[f, 1], base_pos[f, 2]
            ww, wx, wy, wz = pw0, pw1, pw2, pw3
            for i in range(nj):
                if i > 0:
                    dx, dy, dz = _j_qrot(ww, wx, wy, wz, offs[f, i, 0], offs[f, i, 1], offs[f, i, 2])
                    px, py, pz = px + dx, py + dy, pz + dz
                pos[f, i, 0], pos[f, i, 1], pos[f, i, 2] = px, py, pz
                ww, wx, wy, wz = _j_qmul(ww, wx, wy, wz, local[f, i, 0], local[f, i, 1], local[f, i, 2], local[f, i, 3])
            iters[f] = _j_fabrik_frame(pos, f, lengths, base_pos[f, 0], base_pos[f, 1], base_pos[f, 2], target[f, 0],
                                    target[f, 1], target[f, 2], tol, max_iter)  # fmt: skip
            # aim each joint at the new positions
            pww, pwx, pwy, pwz = base_pw[f, 0], base_pw[f, 1], base_pw[f, 2], base_pw[f, 3]
            px, py, pz = base_pos[f, 0], base_pos[f, 1], base_pos[f, 2]
            for i in range(nj - 1):
                wiw, wix, wiy, wiz = _j_qmul(pww, pwx, pwy, pwz, local[f, i, 0], local[f, i, 1], local[f, i, 2],
                                          local[f, i, 3])  # fmt: skip
                cx, cy, cz = _j_qrot(wiw, wix, wiy, wiz, offs[f, i + 1, 0], offs[f, i + 1, 1], offs[f, i + 1, 2])
                qw, qx, qy, qz = _j_between(cx, cy, cz, pos[f, i + 1, 0] - px, pos[f, i + 1, 1] - py,
                                         pos[f, i + 1, 2] - pz)  # fmt: skip
                nw, nx, ny, nz = _j_qmul(qw, qx, qy, qz, wiw, wix, wiy, wiz)
                lw, lx, ly, lz = _j_qmul(pww, -pwx, -pwy, -pwz, nw, nx, ny, nz)
                ln = math.sqrt(lw * lw + lx * lx + ly * ly + lz * lz)
                if ln < 1e-12:
                    lw, lx, ly, lz = 1.0, 0.0, 0.0, 0.0
                else:
                    lw, lx, ly, lz = lw / ln, lx / ln, ly / ln, lz / ln
                local[f, i, 0], local[f, i, 1], local[f, i, 2], local[f, i, 3] = lw, lx, ly, lz
                pww, pwx, pwy, pwz = _j_qmul(pww, pwx, pwy, pwz, lw, lx, ly, lz)
                dx, dy, dz = _j_qrot(pww, pwx, pwy, pwz, offs[f, i + 1, 0], offs[f, i + 1, 1], offs[f, i + 1, 2])
                px, py, pz = px + dx, py + dy, pz + dz
                pos[f, i + 1, 0], pos[f, i + 1, 1], pos[f, i + 1, 2] = px, py, pz

    return fabrik_rot_nb


def _kernel():
    k = _built.get("fabrik")
    if k is None:
        k = _built["fabrik"] = _build_fabrik(_numba())
    return k


def fabrik_chain_np(pos, target, lengths, base, tol: float, max_iter: int, iters) -> None:
    """Position FABRIK of N single chains in place (numpy, vectorized over chains; same answers as the
    kernel).  pos (N, n, 3) current joint positions, target (N, 3), lengths (N, n-1), base (N, 3),
    iters (N,) int64 written: iterations used (1 for an unreachable target, set straight)."""
    nj = pos.shape[1]
    total = lengths.sum(axis=1)
    to_t = target - base
    dist = np.sqrt(np.sum(to_t * to_t, axis=1))
    far = dist >= total
    if np.any(far):
        u = np.where((dist > 1e-300)[:, None], to_t / np.where(dist > 1e-300, dist, 1.0)[:, None], 0.0)
        acc = np.concatenate([np.zeros((len(dist), 1)), np.cumsum(lengths, axis=1)], axis=1)
        straight = base[:, None, :] + u[:, None, :] * acc[:, :, None]
        pos[far] = straight[far]
        iters[far] = 1
    act = np.flatnonzero(~far)
    iters[act] = 0
    err = np.sqrt(np.sum((pos[act, -1] - target[act]) ** 2, axis=1))
    act = act[err > tol]
    k = 0
    while len(act) and k < max_iter:
        p, t, ln = pos[act], target[act], lengths[act]
        p[:, -1] = t
        for i in range(nj - 2, -1, -1):
            v = p[:, i] - p[:, i + 1]
            d = np.sqrt(np.sum(v * v, axis=1))
            s = np.where(d > 1e-300, ln[:, i] / np.where(d > 1e-300, d, 1.0), 0.0)
            p[:, i] = p[:, i + 1] + v * s[:, None]
        p[:, 0] = base[act]
        for i in range(nj - 1):
            v = p[:, i + 1] - p[:, i]
            d = np.sqrt(np.sum(v * v, axis=1))
            s = np.where(d > 1e-300, ln[:, i] / np.where(d > 1e-300, d, 1.0), 0.0)
            p[:, i + 1] = p[:, i] + v * s[:, None]
        pos[act] = p
        k += 1
        iters[act] = k
        err = np.sqrt(np.sum((p[:, -1] - t) ** 2, axis=1))
        act = act[err > tol]


def _kernel_rot():
    k = _built.get("fabrik_rot")
    if k is None:
        k = _built["fabrik_rot"] = _build_fabrik_rot(_numba())
    return k


def fabrik_chain_rotations(local, offs, base_pos, base_pw, target, tol, max_iter, iters, pos) -> None:
    """Fused numba path of single-chain FABRIK on rotations, in place: ``local`` (N, n, 4) local rotations
    of the chain's joints, ``offs`` (N, n, 3) their local translations, ``base_pos`` (N, 3), ``base_pw``
    (N, 4) the base's parent world rotation, ``target`` (N, 3); writes ``iters`` (N,) and ``pos`` (N, n, 3)
    (final world positions).  Same answers as position FABRIK followed by ``fabrik.forward_pass``."""
    nb = _numba()
    old = nb.set_parallel_chunksize(_CHUNK)
    try:
        ro = [np.broadcast_to(x, x.shape) for x in (offs, base_pos, base_pw, target)]
        _kernel_rot()(local, ro[0], ro[1], ro[2], ro[3], float(tol), int(max_iter), iters, pos)
    finally:
        nb.set_parallel_chunksize(old)


def fabrik_chain(pos, target, lengths, base, tol: float, max_iter: int, iters, numba: bool | None = None) -> None:
    """:func:`fabrik_chain_np`, through the numba kernel for large batches (``numba`` forces either)."""
    n = pos.shape[0]
    if numba is None:
        numba = use_numba(n)
    if numba and K.numba_enabled():
        nb = _numba()
        old = nb.set_parallel_chunksize(_CHUNK)
        try:
            ro = [np.broadcast_to(x, x.shape) for x in (target, lengths, base)]  # read-only views
            _kernel()(pos, ro[0], ro[1], ro[2], float(tol), int(max_iter), iters)
        finally:
            nb.set_parallel_chunksize(old)
    else:
        fabrik_chain_np(pos, target, lengths, base, tol, max_iter, iters)


def _build_two_bone(nb):
    """Two-bone IK per frame, the same steps as :func:`quatrig.ik.two_bone.solve_two_bone`'s numpy path."""
    t = nb.types
    f8, b1 = t.float64, t.boolean
    r1 = t.Array(f8, 1, "A", readonly=True)
    r2 = t.Array(f8, 2, "A", readonly=True)
    w2 = t.Array(f8, 2, "A")
    sig = t.void(r2, r2, r2, r2, r2, r2, r2, r2, r2, r2, b1, b1, r1, r1, f8, f8, f8, f8, w2, w2)
    _jit_helpers(nb)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def two_bone_nb(w_pr, w_r, w_pm, w_m, r_mid, pa, pb, pc, tgt, pole, has_pole, hinged, rest_m, axis_m,
                    lo, hi, soft, twist, out_root, out_mid):  # fmt: skip
        n = out_root.shape[0]
        for f in nb.prange(n):
            rw_, rx_, ry_, rz_, mw_, mx_, my_, mz_ = _j_two_bone_core(
                (w_pr[f, 0], w_pr[f, 1], w_pr[f, 2], w_pr[f, 3]), (w_r[f, 0], w_r[f, 1], w_r[f, 2], w_r[f, 3]),
                (w_pm[f, 0], w_pm[f, 1], w_pm[f, 2], w_pm[f, 3]), (w_m[f, 0], w_m[f, 1], w_m[f, 2], w_m[f, 3]),
                (r_mid[f, 0], r_mid[f, 1], r_mid[f, 2], r_mid[f, 3]), (pa[f, 0], pa[f, 1], pa[f, 2]),
                (pb[f, 0], pb[f, 1], pb[f, 2]), (pc[f, 0], pc[f, 1], pc[f, 2]), (tgt[f, 0], tgt[f, 1], tgt[f, 2]),
                has_pole, (pole[f, 0], pole[f, 1], pole[f, 2]), hinged, rest_m, axis_m, lo, hi, soft, twist,
            )  # fmt: skip
            out_root[f, 0], out_root[f, 1], out_root[f, 2], out_root[f, 3] = rw_, rx_, ry_, rz_
            out_mid[f, 0], out_mid[f, 1], out_mid[f, 2], out_mid[f, 3] = mw_, mx_, my_, mz_

    return two_bone_nb


def two_bone_rows(w_pr, w_r, w_pm, w_m, r_mid, a, b, c, tgt, pole, hinge, soft: float, twist: float):
    """Two-bone IK of N rows through the numba kernel: (new root, new mid) local rotations (N, 4) each.

    ``hinge`` is None or (rest (4,), axis (3,), lo, hi) of the mid joint's hinge limit."""
    k = _built.get("two_bone")
    if k is None:
        k = _built["two_bone"] = _build_two_bone(_numba())
    n = w_r.shape[0]
    out_root, out_mid = np.empty((n, 4)), np.empty((n, 4))
    ro = [np.broadcast_to(x, x.shape) for x in (w_pr, w_r, w_pm, w_m, r_mid, a, b, c, tgt)]
    has_pole = pole is not None
    pole_ro = np.broadcast_to(pole if has_pole else np.zeros(3), (n, 3))
    if hinge is None:
        rest, axis, lo, hi = np.array([1.0, 0, 0, 0]), np.array([1.0, 0, 0]), -math.pi, math.pi
    else:
        rest, axis, lo, hi = hinge
    nb = _numba()
    old = nb.set_parallel_chunksize(4096)
    try:
        k(*ro, pole_ro, has_pole, hinge is not None, np.broadcast_to(rest, (4,)), np.broadcast_to(axis, (3,)),
          float(lo), float(hi), float(soft), float(twist), out_root, out_mid)  # fmt: skip
    finally:
        nb.set_parallel_chunksize(old)
    return out_root, out_mid


def _build_two_bone_fk(nb):
    """Two-bone IK of whole poses: FK along the end joint's ancestor path, the two-bone step, and (optionally)
    the copy of the pose into the output, in one pass per frame."""
    t = nb.types
    f8, b1, i8 = t.float64, t.boolean, t.int64
    r1 = t.Array(f8, 1, "A", readonly=True)
    r2 = t.Array(f8, 2, "A", readonly=True)
    r3 = t.Array(f8, 3, "A", readonly=True)
    ri = t.Array(i8, 1, "A", readonly=True)
    w2 = t.Array(f8, 2, "A")
    w3 = t.Array(f8, 3, "A")
    sig = t.void(r3, r3, ri, i8, i8, r2, r2, b1, b1, r1, r1, f8, f8, f8, f8, b1, w3, w2, w2)
    _jit_helpers(nb)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def two_bone_fk_nb(rot, trans, path, ir, im, tgt, pole, has_pole, hinged, rest_m, axis_m, lo, hi, soft, twist,
                       copy, out, out_root, out_mid):  # fmt: skip
        n, nj, npath = rot.shape[0], rot.shape[1], path.shape[0]
        for f in nb.prange(n):
            # FK along the path (parents first; path[0] is a root): W_k = W_{k-1} r_k, P_k = P_{k-1} + W_{k-1} t_k
            j = path[0]
            ww, wx, wy, wz = rot[f, j, 0], rot[f, j, 1], rot[f, j, 2], rot[f, j, 3]
            px, py, pz = trans[f, j, 0], trans[f, j, 1], trans[f, j, 2]
            pr = (1.0, 0.0, 0.0, 0.0)
            wr = pm = wm = rm = pr
            a = b = (px, py, pz)
            for k in range(npath):
                j = path[k]
                if k > 0:
                    dx, dy, dz = _j_qrot(ww, wx, wy, wz, trans[f, j, 0], trans[f, j, 1], trans[f, j, 2])
                    px, py, pz = px + dx, py + dy, pz + dz
                    if k == ir:
                        pr = (ww, wx, wy, wz)
                    if k == im:
                        pm = (ww, wx, wy, wz)
                    ww, wx, wy, wz = _j_qmul(ww, wx, wy, wz, rot[f, j, 0], rot[f, j, 1], rot[f, j, 2], rot[f, j, 3])
                if k == ir:
                    wr, a = (ww, wx, wy, wz), (px, py, pz)
                if k == im:
                    wm, b = (ww, wx, wy, wz), (px, py, pz)
                    rm = (rot[f, j, 0], rot[f, j, 1], rot[f, j, 2], rot[f, j, 3])
            rw_, rx_, ry_, rz_, mw_, mx_, my_, mz_ = _j_two_bone_core(
                pr, wr, pm, wm, rm, a, b, (px, py, pz), (tgt[f, 0], tgt[f, 1], tgt[f, 2]), has_pole,
                (pole[f, 0], pole[f, 1], pole[f, 2]), hinged, rest_m, axis_m, lo, hi, soft, twist,
            )  # fmt: skip
            if copy:  # every input of this frame is read: the output may be the input itself
                for j in range(nj):
                    for c in range(4):
                        out[f, j, c] = rot[f, j, c]
            out_root[f, 0], out_root[f, 1], out_root[f, 2], out_root[f, 3] = rw_, rx_, ry_, rz_
            out_mid[f, 0], out_mid[f, 1], out_mid[f, 2], out_mid[f, 3] = mw_, mx_, my_, mz_

    return two_bone_fk_nb


def two_bone_pose(rot, trans, path, ir: int, im: int, tgt, pole, hinge, soft: float, twist: float, copy: bool, out,
                  out_root, out_mid) -> None:  # fmt: skip
    """Two-bone IK of N whole poses through the numba kernel, in place.

    ``rot`` (N, J, 4) and ``trans`` (N, J, 3) the local pose (any strides), ``path`` (P,) the joints from a root
    down to the end joint, ``ir``/``im`` the positions of the root and mid joints in it, ``tgt``/``pole``
    (N, 3) (pole None: none), ``hinge`` None or (rest, axis, lo, hi) of the mid's hinge.  Writes the new
    root and mid local rotations into ``out_root``/``out_mid`` (N, 4) (views into ``out`` or separate
    arrays) and, when ``copy``, the input pose into ``out`` (N, J, 4) first, frame by frame: ``out`` may be
    ``rot`` itself (then ``copy`` is False)."""
    k = _built.get("two_bone_fk")
    if k is None:
        k = _built["two_bone_fk"] = _build_two_bone_fk(_numba())
    n = rot.shape[0]
    has_pole = pole is not None
    pole_ro = np.broadcast_to(pole if has_pole else np.zeros(3), (n, 3))
    if hinge is None:
        rest, axis, lo, hi = np.array([1.0, 0, 0, 0]), np.array([1.0, 0, 0]), -math.pi, math.pi
    else:
        rest, axis, lo, hi = hinge
    ro = [np.broadcast_to(x, x.shape) for x in (rot, trans, np.asarray(path, dtype=np.int64), tgt)]
    nb = _numba()
    old = nb.set_parallel_chunksize(4096)
    try:
        k(ro[0], ro[1], ro[2], int(ir), int(im), ro[3], pole_ro, has_pole, hinge is not None,
          np.broadcast_to(rest, (4,)), np.broadcast_to(axis, (3,)), float(lo), float(hi), float(soft), float(twist),
          bool(copy), out, out_root, out_mid)  # fmt: skip
    finally:
        nb.set_parallel_chunksize(old)


def _build_norm2(nb):
    t = nb.types
    f8 = t.float64
    sig = t.UniTuple(f8, 3)(t.Array(f8, 2, "A", readonly=True))

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def norm2_nb(q):
        lo, hi, total = math.inf, -math.inf, 0.0
        for i in nb.prange(q.shape[0]):
            v = q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2] + q[i, 3] * q[i, 3]
            lo = min(lo, v)
            hi = max(hi, v)
            total += v
        return lo, hi, total

    return norm2_nb


def norm2_range(q: np.ndarray) -> tuple[float, float, float] | None:
    """(min, max, sum) of the squared norms of the quaternions ``q`` (..., 4) in one parallel pass (the sum is
    not finite when any value is NaN or infinite), or None below the size where numba pays off, or when numba
    is not imported yet (validation alone never imports it)."""
    n = q.size // 4
    if n < 4096 or "numba" not in sys.modules or not K.numba_enabled():
        return None
    k = _built.get("norm2")
    if k is None:
        k = _built["norm2"] = _build_norm2(_numba())
    rows = np.reshape(q, (n, 4))
    nb = _numba()
    old = nb.set_parallel_chunksize(8192)
    try:
        lo, hi, total = k(np.broadcast_to(rows, rows.shape))
    finally:
        nb.set_parallel_chunksize(old)
    return float(lo), float(hi), float(total)


def _py_ellipse_project(pu, pv, eu, ev):
    """Nearest point of the ellipse (x/eu)² + (y/ev)² ≤ 1 to (pu, pv), as :func:`quatrig.ik.limits._ellipse_project`."""
    if (pu / eu) ** 2 + (pv / ev) ** 2 <= 1.0 + 1e-9:
        return pu, pv
    if eu == ev:
        s = (1.0 - 1e-12) * eu / math.sqrt(pu * pu + pv * pv)
        return pu * s, pv * s
    a2, b2 = eu * eu, ev * ev
    t = 0.0
    for _ in range(60):
        ta, tb = t + a2, t + b2
        fu, fv = eu * pu / ta, ev * pv / tb
        big_f = fu * fu + fv * fv
        if abs(big_f - 1.0) < 1e-14:
            break
        d_f = -2.0 * (fu * fu / ta + fv * fv / tb)
        phi = 1.0 / math.sqrt(big_f) - 1.0
        d_phi = -0.5 * d_f / (big_f * math.sqrt(big_f))
        t = t + max(-phi / (d_phi if d_phi > 0 else 1.0), 0.0)
    xu, xv = a2 * pu / (t + a2), b2 * pv / (t + b2)
    scale = (1.0 - 1e-12) / math.sqrt((xu / eu) ** 2 + (xv / ev) ** 2)
    return xu * scale, xv * scale


def _py_clamp_one(rw, rx, ry, rz, rest, a, u, v, kind, half, center, twist):
    """:meth:`quatrig.ik.Limits.clamp_joints` of one rotation (kind 1 cone, 2 hinge, 3 fixed)."""
    tol = 1e-9
    dw, dx, dy, dz = _j_qmul(rest[0], -rest[1], -rest[2], -rest[3], rw, rx, ry, rz)
    if dw < 0:
        dw, dx, dy, dz = -dw, -dx, -dy, -dz
    ta = dx * a[0] + dy * a[1] + dz * a[2]
    tau = 2.0 * math.atan2(ta, dw)
    tn = math.sqrt(dw * dw + (ta * a[0]) ** 2 + (ta * a[1]) ** 2 + (ta * a[2]) ** 2)
    if tn < 1e-12:
        tw, tx, ty, tz = 1.0, 0.0, 0.0, 0.0
    else:
        tw, tx, ty, tz = dw / tn, ta * a[0] / tn, ta * a[1] / tn, ta * a[2] / tn
    sw, sx, sy, sz = _j_qmul(dw, dx, dy, dz, tw, -tx, -ty, -tz)
    if sw < 0:
        sw, sx, sy, sz = -sw, -sx, -sy, -sz
    sn = math.sqrt(sx * sx + sy * sy + sz * sz)
    theta = 2.0 * math.atan2(sn, sw)
    k = 2.0 if sn < 1e-12 else theta / (sn if sn >= 1e-12 else 1.0)
    s0, s1, s2 = sx * k, sy * k, sz * k
    su = s0 * u[0] + s1 * u[1] + s2 * u[2]
    sv = s0 * v[0] + s1 * v[1] + s2 * v[2]
    is_cone = kind == 1
    if is_cone:
        pu, pv = su - center[0], sv - center[1]
        qu, qv = _j_ellipse_project(pu, pv, half[0], half[1])
        su2, sv2 = qu + center[0], qv + center[1]
        swing_ok = qu == pu and qv == pv
    else:
        su2, sv2 = 0.0, 0.0
        swing_ok = abs(su) + abs(sv) <= tol
    lo, hi = twist[0], twist[1]
    full = hi - lo >= 2 * math.pi - 1e-12
    inside_t = full or (tau >= lo - tol and tau <= hi + tol)
    if inside_t:
        tau2 = min(max(tau, lo), hi)
    else:
        dlo = abs(math.atan2(math.sin(tau - lo), math.cos(tau - lo)))
        dhi = abs(math.atan2(math.sin(tau - hi), math.cos(tau - hi)))
        tau2 = lo if dlo <= dhi else hi
    if kind == 3:
        tau2 = 0.0
        ok = 2.0 * math.atan2(math.sqrt(dx * dx + dy * dy + dz * dz), abs(dw)) <= tol
    else:
        ok = swing_ok and inside_t
    if ok:
        return rw, rx, ry, rz
    e0, e1, e2 = su2 * u[0] + sv2 * v[0], su2 * u[1] + sv2 * v[1], su2 * u[2] + sv2 * v[2]
    th = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if th < 1e-8:
        ke = 0.5 - th * th / 48.0
    else:
        ke = math.sin(0.5 * th) / th
    h = 0.5 * tau2
    ch, shh = math.cos(h), math.sin(h)
    nw, nx, ny, nz = _j_qmul(math.cos(0.5 * th), e0 * ke, e1 * ke, e2 * ke, ch, a[0] * shh, a[1] * shh, a[2] * shh)
    return _j_qmul(rest[0], rest[1], rest[2], rest[3], nw, nx, ny, nz)


def _build_clamp(nb):
    t = nb.types
    f8, i8 = t.float64, t.int64
    r1i = t.Array(i8, 1, "A", readonly=True)
    r2 = t.Array(f8, 2, "A", readonly=True)
    r3 = t.Array(f8, 3, "A", readonly=True)
    w3 = t.Array(f8, 3, "A")
    sig = t.void(r3, r2, r2, r2, r2, r1i, r2, r2, r2, w3)
    _jit_helpers(nb)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def clamp_nb(r, rest, a, u, v, kind, half, center, twist, out):
        n, k = r.shape[0], r.shape[1]
        for f in nb.prange(n):
            for j in range(k):
                q = _j_clamp_one(r[f, j, 0], r[f, j, 1], r[f, j, 2], r[f, j, 3], rest[j], a[j], u[j], v[j], kind[j],
                                 half[j], center[j], twist[j])  # fmt: skip
                out[f, j, 0], out[f, j, 1], out[f, j, 2], out[f, j, 3] = q[0], q[1], q[2], q[3]

    return clamp_nb


def clamp_rows(r, rest, a, u, v, kind, half, center, twist) -> np.ndarray | None:
    """:meth:`quatrig.ik.Limits.clamp_joints` of ``r`` (..., k, 4) through numba (per-joint parameters (k, ·)),
    or None when the batch is small or numba is not imported yet."""
    k = r.shape[-2]
    n = r.size // 4
    if n < 4096 or "numba" not in sys.modules or not K.numba_enabled():
        return None
    kern = _built.get("clamp")
    if kern is None:
        kern = _built["clamp"] = _build_clamp(_numba())
    rows = np.reshape(r, (n // k, k, 4))
    out = np.empty(rows.shape)
    ro = [np.broadcast_to(x, x.shape) for x in (rows, rest, a, u, v, np.asarray(kind, dtype=np.int64), half, center,
                                               twist)]  # fmt: skip
    nb = _numba()
    old = nb.set_parallel_chunksize(1024)
    try:
        kern(*ro, out)
    finally:
        nb.set_parallel_chunksize(old)
    return out.reshape(r.shape)


def _build_ccd(nb):
    """Single-chain CCD without limits per frame, the same steps as ``solve``'s numpy CCD."""
    t = nb.types
    f8, i8 = t.float64, t.int64
    r3 = t.Array(f8, 3, "A", readonly=True)
    r2 = t.Array(f8, 2, "A", readonly=True)
    w3 = t.Array(f8, 3, "A")
    i1 = t.Array(i8, 1, "A")
    sig = t.void(w3, r3, r2, r2, r2, f8, i8, i1, w3, w3)
    _jit_helpers(nb)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def ccd_nb(local, offs, base_pos, base_pw, target, tol, max_iter, iters, pos, world):
        n, nj = local.shape[0], local.shape[1]
        for f in nb.prange(n):
            ww, wx, wy, wz = base_pw[f, 0], base_pw[f, 1], base_pw[f, 2], base_pw[f, 3]
            px, py, pz = base_pos[f, 0], base_pos[f, 1], base_pos[f, 2]
            for i in range(nj):
                if i > 0:
                    dx, dy, dz = _j_qrot(ww, wx, wy, wz, offs[f, i, 0], offs[f, i, 1], offs[f, i, 2])
                    px, py, pz = px + dx, py + dy, pz + dz
                pos[f, i, 0], pos[f, i, 1], pos[f, i, 2] = px, py, pz
                ww, wx, wy, wz = _j_qmul(ww, wx, wy, wz, local[f, i, 0], local[f, i, 1], local[f, i, 2], local[f, i, 3])
                world[f, i, 0], world[f, i, 1], world[f, i, 2], world[f, i, 3] = ww, wx, wy, wz
            tx, ty, tz = target[f, 0], target[f, 1], target[f, 2]
            e = nj - 1
            ex, ey, ez = pos[f, e, 0] - tx, pos[f, e, 1] - ty, pos[f, e, 2] - tz
            err = math.sqrt(ex * ex + ey * ey + ez * ez)
            k = 0
            while err > tol and k < max_iter:
                for i in range(nj - 2, -1, -1):
                    if i == 0:
                        pw, px_, py_, pz_ = base_pw[f, 0], base_pw[f, 1], base_pw[f, 2], base_pw[f, 3]
                    else:
                        pw, px_, py_, pz_ = (
                            world[f, i - 1, 0],
                            world[f, i - 1, 1],
                            world[f, i - 1, 2],
                            world[f, i - 1, 3],
                        )
                    cx, cy, cz = pos[f, i, 0], pos[f, i, 1], pos[f, i, 2]
                    qw, qx, qy, qz = _j_between(pos[f, e, 0] - cx, pos[f, e, 1] - cy, pos[f, e, 2] - cz, tx - cx,
                                                ty - cy, tz - cz)  # fmt: skip
                    ow, ox, oy, oz = world[f, i, 0], world[f, i, 1], world[f, i, 2], world[f, i, 3]
                    nw, nx, ny, nz = _j_qmul(qw, qx, qy, qz, ow, ox, oy, oz)
                    lw, lx, ly, lz = _j_qmul(pw, -px_, -py_, -pz_, nw, nx, ny, nz)
                    ln = math.sqrt(lw * lw + lx * lx + ly * ly + lz * lz)
                    if ln < 1e-12:
                        lw, lx, ly, lz = 1.0, 0.0, 0.0, 0.0
                    else:
                        lw, lx, ly, lz = lw / ln, lx / ln, ly / ln, lz / ln
                    local[f, i, 0], local[f, i, 1], local[f, i, 2], local[f, i, 3] = lw, lx, ly, lz
                    nw, nx, ny, nz = _j_qmul(pw, px_, py_, pz_, lw, lx, ly, lz)
                    dw, dx, dy, dz = _j_qmul(nw, nx, ny, nz, ow, -ox, -oy, -oz)  # the turn made
                    for c in range(i + 1, nj):
                        rx, ry, rz = _j_qrot(dw, dx, dy, dz, pos[f, c, 0] - cx, pos[f, c, 1] - cy, pos[f, c, 2] - cz)
                        pos[f, c, 0], pos[f, c, 1], pos[f, c, 2] = cx + rx, cy + ry, cz + rz
                        aw, ax, ay, az = _j_qmul(dw, dx, dy, dz, world[f, c, 0], world[f, c, 1], world[f, c, 2],
                                                 world[f, c, 3])  # fmt: skip
                        an = math.sqrt(aw * aw + ax * ax + ay * ay + az * az)
                        if an < 1e-12:
                            aw, ax, ay, az, an = 1.0, 0.0, 0.0, 0.0, 1.0
                        world[f, c, 0], world[f, c, 1], world[f, c, 2], world[f, c, 3] = (
                            aw / an,
                            ax / an,
                            ay / an,
                            az / an,
                        )
                    world[f, i, 0], world[f, i, 1], world[f, i, 2], world[f, i, 3] = nw, nx, ny, nz
                k += 1
                ex, ey, ez = pos[f, e, 0] - tx, pos[f, e, 1] - ty, pos[f, e, 2] - tz
                new_err = math.sqrt(ex * ex + ey * ey + ez * ez)
                stalled = (err - new_err) <= 1e-6 * tol
                err = new_err
                if stalled:
                    break
            iters[f] = k

    return ccd_nb


def ccd_chain_rotations(local, offs, base_pos, base_pw, target, tol, max_iter, iters, pos, world) -> None:
    """Single-chain CCD without limits through numba, in place (as :func:`fabrik_chain_rotations`; also writes
    the chain's world rotations ``world`` (N, n, 4))."""
    k = _built.get("ccd")
    if k is None:
        k = _built["ccd"] = _build_ccd(_numba())
    nb = _numba()
    old = nb.set_parallel_chunksize(_CHUNK)
    try:
        ro = [np.broadcast_to(x, x.shape) for x in (offs, base_pos, base_pw, target)]
        k(local, ro[0], ro[1], ro[2], ro[3], float(tol), int(max_iter), iters, pos, world)
    finally:
        nb.set_parallel_chunksize(old)
