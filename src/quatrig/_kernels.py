"""Hot loops: quaternion product, rotation, slerp, to_matrix and forward kinematics.

Each kernel has two implementations that give the same answers (to rounding):
a numpy one, always available and used for small inputs, and a numba one,
compiled on first use, cached on disk (``cache=True``) and used for inputs of
at least :data:`NUMBA_THRESHOLD` elements.  ``import quatrig`` never imports
numba: it is imported on the first large call.  Set ``QUATRIG_NUMBA=0`` to
force the numpy path (read at every call).

Numba kernels take any strides (numba ``'A'`` layout, read-only inputs), so
broadcast inputs (stride 0, e.g. one set of rest offsets for every frame),
slices and transposes are passed without copying.  Each kernel has exactly
one signature (float64), so each is compiled once.

Validation fused into the kernels: the ``try_*`` functions run a kernel on
inputs that look valid and return None when the kernel saw a non-finite value
(or a zero quaternion where one is not allowed); the caller then runs its
ordinary validation, which raises the usual error.  One pass over memory
instead of two or three.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

__all__ = [
    "NUMBA_THRESHOLD",
    "numba_enabled",
    "numba_worth",
    "FIRST_USE",
    "kernel",
    "run",
    "CHUNK",
    "mul",
    "rotate",
    "fk",
    "try_mul",
    "try_rotate",
    "try_slerp",
    "gather_slerp",
    "bezier_slerp",
    "try_to_matrix",
    "mul_np",
    "rotate_np",
    "fk_np",
    "slerp_np",
    "to_matrix_np",
]

#: Element counts (quaternions, vectors or joint-frames) from which numba kernels are used.
#: Below it the numpy path is faster than starting the kernel's threads, and needs no compilation.
NUMBA_THRESHOLD = 8192

#: Work (elements, joint-frames, vertex-frames or bytes) from which a call imports numba when nothing in the
#: process has yet: importing numba and loading a cached kernel costs ~0.3-0.5 s, compiling one on a cold
#: cache ~1-2 s (the skinning kernels: ~1.2 s to load, ~15 s to compile), while the numpy paths run 2-40 M
#: elements/s (skinning 1-3 M vertex-frames/s).  Below it, a process that has not imported numba
#: stays on numpy (a CLI call on a 10 MB file pays no compilation); once numba is imported (by a large
#: call, or by the user), every call from :data:`NUMBA_THRESHOLD` on uses the kernels.
FIRST_USE = {"fk": 2_000_000, "sample": 1_000_000, "skin": 4_000_000}

_state: dict = {}


def numba_worth(n: int, threshold: int, first_use: int, key: str | None = None) -> bool:
    """Whether work of size ``n`` should run a numba kernel.

    True when ``n >= threshold``, numba is enabled, and either numba is already imported in this
    process or the work is enough to pay for importing it and loading or compiling the kernel:
    ``n >= first_use``, or, with a ``key``, the work of that kind this process has already done on
    numpy (this call included) reaches ``first_use`` (a script of many medium calls pays numba's
    start-up once it has paid as much on numpy).  Never imports numba for a call that answers False.
    """
    if n < threshold:
        return False
    if "numba" not in sys.modules:
        declined = _state.setdefault("declined", {})
        done = n + (declined.get(key, 0) if key is not None else 0)
        if done < first_use:
            if key is not None:
                declined[key] = done
            return False
    return numba_enabled()


def numba_enabled() -> bool:
    """True when numba kernels may be used: numba importable and ``QUATRIG_NUMBA`` is not ``0``.

    The first call imports numba and prepares its threading layer (see :func:`_choose_threading_layer`),
    so every module gates its numba code on this function before it runs a parallel kernel.
    """
    if os.environ.get("QUATRIG_NUMBA", "1") == "0":
        return False
    if "ok" not in _state:
        try:
            import numba

            _choose_threading_layer(numba)
            _state["ok"] = True
        except Exception:  # pragma: no cover - numba missing or broken
            _state["ok"] = False
    return _state["ok"]


def _tbb_library() -> str | None:
    """Path of the TBB runtime shipped by the ``tbb`` wheel (``libtbb.so.12``, ``libtbb.12.dylib``,
    ``tbb12.dll``), or None when that distribution is not installed."""
    from importlib import metadata

    try:
        dist = metadata.distribution("tbb")
    except metadata.PackageNotFoundError:
        return None
    wanted = {"libtbb.so.12", "libtbb.12.dylib", "tbb12.dll"}
    for f in dist.files or ():
        if f.name in wanted:
            path = os.path.realpath(dist.locate_file(f))
            if os.path.isfile(path):
                return path
    return None


def _load_tbb() -> str | None:
    """Load the ``tbb`` wheel's runtime into the process (RTLD_GLOBAL) so numba's TBB layer finds it.

    pip puts ``libtbb.so.12`` in ``<venv>/lib``, which the dynamic loader does not search, so without
    this numba cannot load its TBB layer.  Once a library of that soname is loaded, numba's ``tbbpool``
    extension binds to it.  Returns the path loaded, or None.
    """
    path = _tbb_library()
    if path is None:
        return None
    import ctypes

    try:
        if os.name == "nt":  # pragma: no cover - Windows: numba's extension resolves DLLs from added dirs
            os.add_dll_directory(os.path.dirname(path))
            ctypes.CDLL(path)
        else:
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
    except OSError:  # pragma: no cover - a broken wheel: numba falls back to workqueue
        return None
    _state["tbb_path"] = path
    return path


# ----------------------------------------------------------------------------- numba kernels
# Each builder defines one kernel with one explicit signature (compiled, or loaded from the
# on-disk cache, when the builder runs).  Non-finite detection: x - x is 0 for finite x and NaN
# for NaN/inf (numba keeps IEEE semantics: fastmath is off), so a sum of them is 0 iff all finite.


def _types(nb):
    t = nb.types
    f8 = t.float64
    return {
        "f8": f8,
        "i8": t.int64,
        "b1": t.boolean,
        "R1": t.Array(f8, 1, "A", readonly=True),
        "R2": t.Array(f8, 2, "A", readonly=True),
        "R3": t.Array(f8, 3, "A", readonly=True),
        "W2": t.Array(f8, 2, "A"),
        "W3": t.Array(f8, 3, "A"),
        "I1": t.Array(t.int64, 1, "A", readonly=True),
        "void": t.void,
        "Tuple": t.Tuple,
    }


def _build_mul(nb, T):
    prange = nb.prange

    @nb.njit(T["f8"](T["R2"], T["R2"], T["W2"]), parallel=True, cache=True, nogil=True)
    def mul_nb(a, b, out):
        n = out.shape[0]
        bad = 0.0
        for i in prange(n):
            aw, ax, ay, az = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
            bw, bx, by, bz = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
            bad += ((aw - aw) + (ax - ax) + (ay - ay) + (az - az)) + ((bw - bw) + (bx - bx) + (by - by) + (bz - bz))
            out[i, 0] = aw * bw - ax * bx - ay * by - az * bz
            out[i, 1] = aw * bx + ax * bw + ay * bz - az * by
            out[i, 2] = aw * by - ax * bz + ay * bw + az * bx
            out[i, 3] = aw * bz + ax * by - ay * bx + az * bw
        return bad

    return mul_nb


def _build_rotate(nb, T):
    prange = nb.prange

    @nb.njit(T["Tuple"]((T["f8"], T["i8"]))(T["R2"], T["R2"], T["W2"]), parallel=True, cache=True, nogil=True)
    def rotate_nb(q, v, out):
        n = out.shape[0]
        bad = 0.0
        zeros = 0
        for i in prange(n):
            w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
            vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
            n2 = w * w + x * x + y * y + z * z
            bad += ((w - w) + (x - x) + (y - y) + (z - z)) + ((vx - vx) + (vy - vy) + (vz - vz))
            if not (1e-280 <= n2 <= 1e280):  # zero, or |q|² under/overflows: numpy path rescales
                zeros += 1
            s = 1.0 / n2
            # c = 2 (u x v) / |q|^2 ; v' = v + w c + u x c
            cx = 2.0 * (y * vz - z * vy) * s
            cy = 2.0 * (z * vx - x * vz) * s
            cz = 2.0 * (x * vy - y * vx) * s
            out[i, 0] = vx + w * cx + (y * cz - z * cy)
            out[i, 1] = vy + w * cy + (z * cx - x * cz)
            out[i, 2] = vz + w * cz + (x * cy - y * cx)
        return bad, zeros

    return rotate_nb


def _build_fk(nb, T):
    prange = nb.prange

    @nb.njit(T["void"](T["I1"], T["R3"], T["R3"], T["W3"], T["W3"]), parallel=True, cache=True, nogil=True)
    def fk_nb(parents, rot, trans, out_rot, out_pos):
        n = out_rot.shape[0]
        nj = out_rot.shape[1]
        for f in prange(n):
            for j in range(nj):
                p = parents[j]
                lw, lx, ly, lz = rot[f, j, 0], rot[f, j, 1], rot[f, j, 2], rot[f, j, 3]
                tx, ty, tz = trans[f, j, 0], trans[f, j, 1], trans[f, j, 2]
                if p < 0:
                    out_rot[f, j, 0] = lw
                    out_rot[f, j, 1] = lx
                    out_rot[f, j, 2] = ly
                    out_rot[f, j, 3] = lz
                    out_pos[f, j, 0] = tx
                    out_pos[f, j, 1] = ty
                    out_pos[f, j, 2] = tz
                else:
                    w, x, y, z = out_rot[f, p, 0], out_rot[f, p, 1], out_rot[f, p, 2], out_rot[f, p, 3]
                    out_rot[f, j, 0] = w * lw - x * lx - y * ly - z * lz
                    out_rot[f, j, 1] = w * lx + x * lw + y * lz - z * ly
                    out_rot[f, j, 2] = w * ly - x * lz + y * lw + z * lx
                    out_rot[f, j, 3] = w * lz + x * ly - y * lx + z * lw
                    cx = 2.0 * (y * tz - z * ty)
                    cy = 2.0 * (z * tx - x * tz)
                    cz = 2.0 * (x * ty - y * tx)
                    out_pos[f, j, 0] = out_pos[f, p, 0] + tx + w * cx + (y * cz - z * cy)
                    out_pos[f, j, 1] = out_pos[f, p, 1] + ty + w * cy + (z * cx - x * cz)
                    out_pos[f, j, 2] = out_pos[f, p, 2] + tz + w * cz + (x * cy - y * cx)

    return fk_nb


def _build_to_matrix(nb, T):
    prange = nb.prange

    @nb.njit(T["Tuple"]((T["f8"], T["i8"]))(T["R2"], T["W3"]), parallel=True, cache=True, nogil=True)
    def to_matrix_nb(q, out):
        n = out.shape[0]
        bad = 0.0
        zeros = 0
        for i in prange(n):
            w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
            n2 = w * w + x * x + y * y + z * z
            bad += (w - w) + (x - x) + (y - y) + (z - z)
            if not (1e-280 <= n2 <= 1e280):  # zero, or |q|² under/overflows: numpy path rescales
                zeros += 1
            s = 2.0 / n2
            xx, yy, zz = x * x * s, y * y * s, z * z * s
            xy, xz, yz = x * y * s, x * z * s, y * z * s
            wx, wy, wz = w * x * s, w * y * s, w * z * s
            out[i, 0, 0] = 1 - (yy + zz)
            out[i, 0, 1] = xy - wz
            out[i, 0, 2] = xz + wy
            out[i, 1, 0] = xy + wz
            out[i, 1, 1] = 1 - (xx + zz)
            out[i, 1, 2] = yz - wx
            out[i, 2, 0] = xz - wy
            out[i, 2, 1] = yz + wx
            out[i, 2, 2] = 1 - (xx + yy)
        return bad, zeros

    return to_matrix_nb


# fdlibm's atan polynomial (|z| <= 7/16; error < 1 ulp) and its sin/cos kernels on
# [-π/4, π/4] after a Cody–Waite reduction by π/2: slerp's three libm sines and its atan2 were most of
# its time.  Module-level constants: numba freezes them into the compiled (and cached) kernel.
_ATAN_HI, _ATAN_LO = 7.85398163397448278999e-01, 3.06161699786838301793e-17  # atan(1) = π/4, high and low parts
_ROUND = 6755399441055744.0  # 1.5 * 2**52: (x + _ROUND) - _ROUND rounds x to an integer (|x| < 2**51)
_AT0, _AT1, _AT2 = 3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01
_AT3, _AT4, _AT5 = -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02
_AT6, _AT7, _AT8 = 6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02
_AT9, _AT10 = -3.65315727442169155270e-02, 1.62858201153657823623e-02
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_PIO2_1, _PIO2_1T, _INVPIO2 = 1.57079632673412561417e00, 6.07710050650619224932e-11, 6.36619772367581382433e-01
#: Largest |angle| (radians) for the polynomial sin/cos (past it, and for NaN, libm).
_POLY_MAX = 1e5


_nb_slerp_rows = _nb_pair_rows = None  # numba helpers of the slerp kernels, made by _build_math

#: Elements per block of the blocked kernels (slerp): gathered into (C, SLERP_BLOCK) scratch rows so that
#: the arithmetic loop runs on contiguous lanes, which LLVM turns into SIMD (4 doubles per AVX2 op).
SLERP_BLOCK = 512


def _build_math(nb):
    """The vectorizable block loop of slerp, shared by every slerp-based kernel (inlined into each).

    ``slerp_rows(X, O, m)``: X (9, SLERP_BLOCK) rows aw ax ay az bw bx by bz t of unit quaternions,
    O (4, SLERP_BLOCK) the slerp on the shortest arc, normalized, for the first ``m`` lanes.
    θ = 2 atan2(|a-b|, |a+b|) (the 4-D angle, <= π/2 on the shortest arc, accurate at both ends);
    sin θ = |a-b||a+b|/2, wb = sin tθ/sin θ, wa = sin((1-t)θ)/sin θ = cos tθ - cos θ·wb; lerp weights
    below θ = 1e-6.  atan is fdlibm's polynomial after one reduction (z = y/x below tan(π/8), else
    π/4 + atan((y-x)/(y+x))); sin/cos are fdlibm's kernels after a Cody–Waite reduction by π/2, with
    libm for |tθ| > 1e5 (a fix-up loop after the vector loop).  Only selects, no branches, and
    ``error_model='numpy'`` (no ZeroDivisionError check) keep the loop vectorizable.
    """
    global _nb_slerp_rows, _nb_pair_rows
    if "math" in _state:
        return _state["math"]

    @nb.njit(nogil=True, error_model="numpy", cache=True)
    def slerp_rows(X, O, m):  # pragma: no cover - compiled
        far = 0
        for k in range(m):
            aw, ax, ay, az = X[0, k], X[1, k], X[2, k], X[3, k]
            bw, bx, by, bz = X[4, k], X[5, k], X[6, k], X[7, k]
            t = X[8, k]
            sg = -1.0 if aw * bw + ax * bx + ay * by + az * bz < 0.0 else 1.0
            bw, bx, by, bz = sg * bw, sg * bx, sg * by, sg * bz
            dw, dx, dy, dz = aw - bw, ax - bx, ay - by, az - bz
            sw, sx, sy, sz = aw + bw, ax + bx, ay + by, az + bz
            ld = math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
            ls = math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
            # atan(ld / ls), 0 <= ld <= ls
            near = ld < 0.41421356237309503 * ls
            num = ld if near else ld - ls
            den = ls if near else ld + ls
            hi = 0.0 if near else _ATAN_HI
            lo = 0.0 if near else _ATAN_LO
            z = num / den
            z2 = z * z
            w4 = z2 * z2
            s1 = z2 * (_AT0 + w4 * (_AT2 + w4 * (_AT4 + w4 * (_AT6 + w4 * (_AT8 + w4 * _AT10)))))
            s2 = w4 * (_AT1 + w4 * (_AT3 + w4 * (_AT5 + w4 * (_AT7 + w4 * _AT9))))
            theta = 2.0 * (hi - ((z * (s1 + s2) - lo) - z))
            # sin and cos of tθ: n = round(tθ / (π/2)) (ties to even, exact below 2**51), y = tθ - n π/2
            x = t * theta
            q = (x * _INVPIO2 + _ROUND) - _ROUND
            y = (x - q * _PIO2_1) - q * _PIO2_1T
            yy = y * y
            sy_ = y + yy * y * (_S1 + yy * (_S2 + yy * (_S3 + yy * (_S4 + yy * (_S5 + yy * _S6)))))
            hz = 0.5 * yy
            w = 1.0 - hz
            cy = w + (((1.0 - w) - hz) + yy * yy * (_C1 + yy * (_C2 + yy * (_C3 + yy * (_C4 + yy * (_C5 + yy * _C6))))))
            r4 = q - 4.0 * np.floor(q * 0.25)  # n mod 4
            odd = (r4 == 1.0) | (r4 == 3.0)
            sa = cy if odd else sy_
            ca = sy_ if odd else cy
            sn = -sa if r4 >= 2.0 else sa
            cs = -ca if (r4 == 1.0) | (r4 == 2.0) else ca
            far += 0 if abs(x) <= _POLY_MAX else 1
            st = 0.5 * ld * ls
            small = theta < 1e-6
            wb_big = sn / st
            wa_big = cs - (0.25 * (ls * ls - ld * ld)) * wb_big
            wb = t if small else wb_big
            wa = 1.0 - t if small else wa_big
            ow, ox, oy, oz = wa * aw + wb * bw, wa * ax + wb * bx, wa * ay + wb * by, wa * az + wb * bz
            r = 1.0 / math.sqrt(ow * ow + ox * ox + oy * oy + oz * oz)
            O[0, k] = ow * r
            O[1, k] = ox * r
            O[2, k] = oy * r
            O[3, k] = oz * r
        if far:  # huge |tθ| (extrapolation far past the keys) or NaN: libm sines, as the numpy path
            for k in range(m):
                aw, ax, ay, az = X[0, k], X[1, k], X[2, k], X[3, k]
                bw, bx, by, bz = X[4, k], X[5, k], X[6, k], X[7, k]
                t = X[8, k]
                if aw * bw + ax * bx + ay * by + az * bz < 0.0:
                    bw, bx, by, bz = -bw, -bx, -by, -bz
                dw, dx, dy, dz = aw - bw, ax - bx, ay - by, az - bz
                sw, sx, sy, sz = aw + bw, ax + bx, ay + by, az + bz
                theta = 2 * math.atan2(
                    math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz), math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz)
                )
                if abs(t * theta) <= _POLY_MAX:
                    continue
                st = math.sin(theta)
                wa = math.sin((1.0 - t) * theta) / st
                wb = math.sin(t * theta) / st
                ow, ox, oy, oz = wa * aw + wb * bw, wa * ax + wb * bx, wa * ay + wb * by, wa * az + wb * bz
                on = math.sqrt(ow * ow + ox * ox + oy * oy + oz * oz)
                O[0, k], O[1, k], O[2, k], O[3, k] = ow / on, ox / on, oy / on, oz / on

    @nb.njit(nogil=True, cache=True)
    def pair_rows(P, x, y, u, X, m):  # pragma: no cover - compiled
        # X rows <- points x and y of P (n, 4, SB) and fractions u
        for c in range(4):
            for k in range(m):
                X[c, k] = P[x, c, k]
                X[4 + c, k] = P[y, c, k]
        for k in range(m):
            X[8, k] = u[k]

    # module globals, not closure variables: a cached kernel's key includes its closure's contents,
    # and a dispatcher pickles differently in every process (the cache would never be reused)
    _nb_slerp_rows, _nb_pair_rows = slerp_rows, pair_rows
    _state["math"] = slerp_rows
    return slerp_rows


def _build_slerp(nb, T):
    prange = nb.prange
    _build_math(nb)
    SB = SLERP_BLOCK

    sig = T["Tuple"]((T["f8"], T["i8"]))(T["R2"], T["R2"], T["R1"], T["W2"], T["b1"])

    @nb.njit(sig, parallel=True, cache=True, nogil=True, error_model="numpy")
    def slerp_nb(a, b, t, out, normalize):
        n = out.shape[0]
        bad = 0.0
        zeros = 0
        for blk in prange((n + SB - 1) // SB):
            s0 = blk * SB
            m = min(SB, n - s0)
            X = np.empty((9, SB))
            O = np.empty((4, SB))
            lbad = 0.0
            lzero = 0
            for k in range(m):
                i = s0 + k
                aw, ax, ay, az = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
                bw, bx, by, bz = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
                ti = t[i]
                lbad += (aw - aw) + (ax - ax) + (ay - ay) + (az - az)
                lbad += (bw - bw) + (bx - bx) + (by - by) + (bz - bz) + (ti - ti)
                if normalize:
                    na2 = aw * aw + ax * ax + ay * ay + az * az
                    nb2 = bw * bw + bx * bx + by * by + bz * bz
                    if not (1e-280 <= na2 <= 1e280 and 1e-280 <= nb2 <= 1e280):
                        lzero += 1
                    ra = 1.0 / math.sqrt(na2)
                    rb = 1.0 / math.sqrt(nb2)
                    aw, ax, ay, az = aw * ra, ax * ra, ay * ra, az * ra
                    bw, bx, by, bz = bw * rb, bx * rb, by * rb, bz * rb
                X[0, k], X[1, k], X[2, k], X[3, k] = aw, ax, ay, az
                X[4, k], X[5, k], X[6, k], X[7, k] = bw, bx, by, bz
                X[8, k] = ti
            _nb_slerp_rows(X, O, m)
            for k in range(m):
                i = s0 + k
                out[i, 0], out[i, 1], out[i, 2], out[i, 3] = O[0, k], O[1, k], O[2, k], O[3, k]
            bad += lbad
            zeros += lzero
        return bad, zeros

    return slerp_nb


def _build_gather_slerp(nb, T):
    prange = nb.prange
    _build_math(nb)
    SB = SLERP_BLOCK

    @nb.njit(T["void"](T["R2"], T["I1"], T["R1"], T["W2"]), parallel=True, cache=True, nogil=True,
             error_model="numpy")  # fmt: skip
    def gather_slerp_nb(q, i0, u, out):
        # out[k] = slerp(q[i0[k]], q[i0[k] + 1], u[k]) for unit keys q (K, 4), 0 <= i0 < K - 1
        n = out.shape[0]
        for blk in prange((n + SB - 1) // SB):
            s0 = blk * SB
            m = min(SB, n - s0)
            X = np.empty((9, SB))
            O = np.empty((4, SB))
            for k in range(m):
                i = i0[s0 + k]
                X[0, k], X[1, k], X[2, k], X[3, k] = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
                X[4, k], X[5, k], X[6, k], X[7, k] = q[i + 1, 0], q[i + 1, 1], q[i + 1, 2], q[i + 1, 3]
                X[8, k] = u[s0 + k]
            _nb_slerp_rows(X, O, m)
            for k in range(m):
                j = s0 + k
                out[j, 0], out[j, 1], out[j, 2], out[j, 3] = O[0, k], O[1, k], O[2, k], O[3, k]

    return gather_slerp_nb


def _build_bezier_slerp(nb, T):
    prange = nb.prange
    _build_math(nb)
    SB = SLERP_BLOCK

    @nb.njit(T["void"](T["R2"], T["R2"], T["R2"], T["I1"], T["R1"], T["W2"]), parallel=True, cache=True,
             nogil=True, error_model="numpy")  # fmt: skip
    def bezier_slerp_nb(q, b1, b2, i0, u, out):
        # spherical cubic Bézier (De Casteljau with slerp) through q[i], b1[i], b2[i], q[i + 1] at u
        n = out.shape[0]
        for blk in prange((n + SB - 1) // SB):
            s0 = blk * SB
            m = min(SB, n - s0)
            P = np.empty((9, 4, SB))  # p0 p1 p2 p3, then a b c, then d e
            X = np.empty((9, SB))
            U = np.empty(SB)
            for k in range(m):
                i = i0[s0 + k]
                for c in range(4):
                    P[0, c, k] = q[i, c]
                    P[1, c, k] = b1[i, c]
                    P[2, c, k] = b2[i, c]
                    P[3, c, k] = q[i + 1, c]
                U[k] = u[s0 + k]
            for x, y, z in ((0, 1, 4), (1, 2, 5), (2, 3, 6), (4, 5, 7), (5, 6, 8)):
                _nb_pair_rows(P, x, y, U, X, m)
                _nb_slerp_rows(X, P[z], m)
            _nb_pair_rows(P, 7, 8, U, X, m)
            O = P[0]  # p0 is no longer needed
            _nb_slerp_rows(X, O, m)
            for k in range(m):
                j = s0 + k
                out[j, 0], out[j, 1], out[j, 2], out[j, 3] = O[0, k], O[1, k], O[2, k], O[3, k]

    return bezier_slerp_nb


_BUILDERS = {
    "mul": _build_mul,
    "rotate": _build_rotate,
    "fk": _build_fk,
    "to_matrix": _build_to_matrix,
    "slerp": _build_slerp,
    "gather_slerp": _build_gather_slerp,
    "bezier_slerp": _build_bezier_slerp,
}


#: Dynamic scheduling: threads take chunks of this many iterations (frames for FK, elements otherwise)
#: instead of one static half each, so a thread that the OS pauses (2 cores shared with other work)
#: delays one chunk, not half of the call.  FK with 64-frame chunks measured ~1.3x faster here.
CHUNK = {"fk": 64, "mul": 16384, "rotate": 16384, "to_matrix": 16384, "slerp": 8, "gather_slerp": 8, "bezier_slerp": 2}


def run(name: str, *args):
    """Run kernel ``name`` on ``args`` with its chunk size (see :data:`CHUNK`)."""
    k = kernel(name)
    nb = _state["numba"]
    old = nb.set_parallel_chunksize(CHUNK[name])
    try:
        return k(*args)
    finally:
        nb.set_parallel_chunksize(old)


def _choose_threading_layer(numba) -> None:
    """Make numba's threading layer fork-safe: TBB (loaded from the ``tbb`` wheel), else workqueue.

    quatrig runs inside PyTorch DataLoader workers and multiprocessing pools, and GNU OpenMP (the
    OpenMP numba finds on Linux) aborts any child forked after a parallel region ("fork() called from
    a process already using GNU OpenMP").  TBB is thread- and fork-safe; the ``tbb`` wheel is a
    dependency on x86-64 and is loaded from wherever pip put it (:func:`_load_tbb`).  Where there is
    no TBB (macOS arm64, aarch64, a broken wheel) numba's own ``workqueue`` layer is used: fork-safe
    too, but it runs one parallel region at a time.  OpenMP is never chosen by quatrig; a user who
    sets ``NUMBA_THREADING_LAYER`` (or ``..._PRIORITY``) keeps that choice, and then idle OpenMP
    threads wait passively (``OMP_WAIT_POLICY=PASSIVE`` if unset: spinning threads collapse on a busy
    machine).  Takes effect only before the first parallel numba region of the process runs.
    """
    if _state.get("layer_chosen"):
        return
    _state["layer_chosen"] = True
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        return
    if numba.config.THREADING_LAYER == "default":
        _load_tbb()
        # numba's "forksafe" request: TBB when it loads, else workqueue (on Linux it never takes GNU
        # OpenMP; on macOS/Windows it may take their OpenMP runtimes, which are fork-safe)
        numba.config.THREADING_LAYER = "forksafe"


def kernel(name: str):
    """The numba kernel ``name`` ('mul', 'rotate', 'fk', 'to_matrix', 'slerp'), built once per process.

    The first call in a process imports numba and compiles the kernel, or loads it from
    numba's on-disk cache (``__pycache__`` beside this file, or ``NUMBA_CACHE_DIR``).
    """
    k = _state.get(name)
    if k is None:
        import numba

        if "types" not in _state:
            _choose_threading_layer(numba)
            _state["types"] = _types(numba)
            _state["numba"] = numba
        k = _state[name] = _BUILDERS[name](numba, _state["types"])
    return k


# ----------------------------------------------------------------------------- numpy paths


def mul_np(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Hamilton product into ``out`` (numpy; broadcasting)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 0] = w
    out[..., 1] = x
    out[..., 2] = y
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def rotate_np(q: np.ndarray, v: np.ndarray, out: np.ndarray, unit: bool = False) -> np.ndarray:
    """q v q⁻¹ into ``out`` (numpy; broadcasting); ``unit=True`` skips dividing by |q|²."""
    u = q[..., 1:]
    w = q[..., :1]
    c = 2.0 * _cross(u, v)
    if not unit:
        c /= np.einsum("...i,...i->...", q, q)[..., None]
    out[...] = v + w * c + _cross(u, c)
    return out


def fk_np(parents: np.ndarray, levels: list[np.ndarray], rot, trans, out_rot, out_pos):
    """FK level by level: every joint of one tree depth at once (parents first).

    ``rot`` (N, J, 4) and ``trans`` (N, J, 3) may be broadcast views; outputs are (N, J, ·).
    """
    for js in levels:
        ps = parents[js]
        if ps[0] < 0:
            out_rot[:, js] = rot[:, js]
            out_pos[:, js] = trans[:, js]
            continue
        pr = out_rot[:, ps]
        out_rot[:, js] = mul_np(pr, rot[:, js], np.empty_like(pr))
        out_pos[:, js] = out_pos[:, ps] + rotate_np(pr, trans[:, js], np.empty(pr.shape[:-1] + (3,)), unit=True)
    return out_rot, out_pos


def slerp_np(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Slerp of unit quaternions on the shortest arc (numpy; broadcasting; trusts its input)."""
    d = np.sum(a * b, axis=-1)
    b = np.where((d < 0)[..., None], -b, b)
    # angle between via atan2 of |a-b| and |a+b|: accurate for tiny and large angles
    theta = 2 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    small = theta < 1e-6
    st = np.sin(np.where(small, 1.0, theta))
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / st)
    wb = np.where(small, t, np.sin(t * theta) / st)
    out = wa[..., None] * a + wb[..., None] * b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def to_matrix_np(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of non-zero quaternions (numpy; trusts its input)."""
    s = 2.0 / np.einsum("...i,...i->...", q, q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - (yy + zz)
    m[..., 0, 1] = xy - wz
    m[..., 0, 2] = xz + wy
    m[..., 1, 0] = xy + wz
    m[..., 1, 1] = 1 - (xx + zz)
    m[..., 1, 2] = yz - wx
    m[..., 2, 0] = xz - wy
    m[..., 2, 1] = yz + wx
    m[..., 2, 2] = 1 - (xx + yy)
    return m


# ----------------------------------------------------------------------------- layout helpers


def _broadcast_rows(x: np.ndarray, inner_ndim: int, lead: tuple[int, ...], n: int) -> np.ndarray:
    """``x`` of shape (..., *inner) (``inner_ndim`` trailing axes) broadcast to ``lead + inner``
    and seen as (n, *inner): a view when possible (stride 0 on broadcast axes), else a copy."""
    inner = x.shape[x.ndim - inner_ndim :] if inner_ndim else ()
    # always through broadcast_to: a read-only view (also for np.broadcast_arrays results, whose
    # writeable flag numba would otherwise query with a FutureWarning)
    return np.broadcast_to(x, lead + inner).reshape((n,) + inner)


def _writable_rows(out: np.ndarray, n: int, inner: tuple[int, ...]) -> np.ndarray | None:
    """``out`` seen as a float64 (n, *inner) view the kernels may write, or None (then write a temporary)."""
    if out.dtype != np.float64 or not out.flags.writeable:
        return None
    r = out.reshape((n,) + inner)
    if r.size and not np.may_share_memory(r, out):  # reshape had to copy
        return None
    return r


def _use_numba(n: int) -> bool:
    return n >= NUMBA_THRESHOLD and numba_enabled()


# ----------------------------------------------------------------------------- dispatch (validated input)


def _run_rows(name: str, x: np.ndarray, y: np.ndarray, lead: tuple, n: int, wo: int, out: np.ndarray):
    """Kernel ``name`` on x and y broadcast to ``lead`` as n rows, written into out (..., wo).

    Writes straight into ``out`` when it can be viewed as (n, wo) rows, else through a temporary.
    Returns the kernel's flags (bad-input markers).
    """
    rows = _writable_rows(out, n, (wo,))
    target = rows if rows is not None else np.empty((n, wo))
    flags = run(name, _broadcast_rows(x, 1, lead, n), _broadcast_rows(y, 1, lead, n), target)
    if rows is None:
        out[...] = target.reshape(out.shape)
    return flags


def mul(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Hamilton product of validated float64 (..., 4) arrays, broadcasting, into ``out`` if given."""
    shape = np.broadcast_shapes(a.shape, b.shape)
    if out is None:
        out = np.empty(shape)
    lead = shape[:-1]
    n = math.prod(lead)
    if _use_numba(n):
        _run_rows("mul", a, b, lead, n, 4, out)
        return out
    return mul_np(a, b, out)


def rotate(q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """q v q⁻¹ for validated arrays q (..., 4) and v (..., 3), broadcasting, into ``out`` if given."""
    lead = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    shape = lead + (3,)
    if out is None:
        out = np.empty(shape)
    n = math.prod(lead)
    if _use_numba(n):
        _run_rows("rotate", q, v, lead, n, 3, out)
        return out
    return rotate_np(q, v, out)


def fk(parents, levels, rot, trans, out_rot=None, out_pos=None):
    """Forward kinematics of validated float64 rotations (..., J, 4) and translations (..., J, 3).

    Leading axes broadcast against each other; broadcast inputs (e.g. one set of rest offsets)
    are passed to the kernel as stride-0 views, never copied.  ``out_rot`` (..., J, 4) and
    ``out_pos`` (..., J, 3), when given, must have the broadcast shape: they are written in place
    (through a temporary only when they cannot be seen as float64 (N, J, ·) views).

    Returns
    -------
    (world rotations (..., J, 4), world positions (..., J, 3))
    """
    nj = rot.shape[-2]
    lead = np.broadcast_shapes(rot.shape[:-2], trans.shape[:-2])
    n = math.prod(lead)
    r = _broadcast_rows(rot, 2, lead, n)
    t = _broadcast_rows(trans, 2, lead, n)
    fresh = out_rot is None
    if fresh:
        out_rot = np.empty(lead + (nj, 4))
        out_pos = np.empty(lead + (nj, 3))
    rows_r = _writable_rows(out_rot, n, (nj, 4))
    rows_p = _writable_rows(out_pos, n, (nj, 3))
    direct = rows_r is not None and rows_p is not None
    if not direct:
        rows_r, rows_p = np.empty((n, nj, 4)), np.empty((n, nj, 3))
    if numba_worth(n * nj, NUMBA_THRESHOLD, FIRST_USE["fk"], "fk"):
        run("fk", parents, r, t, rows_r, rows_p)
    else:
        fk_np(parents, levels, r, t, rows_r, rows_p)
    if not direct:
        out_rot[...] = rows_r.reshape(out_rot.shape)
        out_pos[...] = rows_p.reshape(out_pos.shape)
    return out_rot, out_pos


# ----------------------------------------------------------------------------- fused validation


def _float_array(x) -> np.ndarray | None:
    """``x`` as float64 if it is a float ndarray (cheap), else None (not for the fast path)."""
    if isinstance(x, np.ndarray) and x.dtype.kind == "f":
        return x if x.dtype == np.float64 else x.astype(np.float64)
    return None


def _try_pairwise(name: str, x, y, widths: tuple[int, int, int], out: np.ndarray | None) -> np.ndarray | None:
    """Shared body of :func:`try_mul` and :func:`try_rotate`: kernel ``name`` on x (..., wx) and
    y (..., wy), broadcast, into (..., wo); None when not eligible or the kernel flagged bad input."""
    wx, wy, wo = widths
    x, y = _float_array(x), _float_array(y)
    if x is None or y is None or x.ndim == 0 or y.ndim == 0 or x.shape[-1] != wx or y.shape[-1] != wy:
        return None
    try:
        lead = np.broadcast_shapes(x.shape[:-1], y.shape[:-1])
    except ValueError:
        return None
    n = math.prod(lead)
    if not _use_numba(n):
        return None
    if out is None:
        out = np.empty(lead + (wo,))
    elif out.shape != lead + (wo,):
        return None
    flags = _run_rows(name, x, y, lead, n, wo, out)
    bad, zeros = flags if isinstance(flags, tuple) else (flags, 0)
    if bad != 0.0 or zeros:
        return None
    return out


def try_mul(a, b, out: np.ndarray | None = None) -> np.ndarray | None:
    """Validate-and-multiply in one pass for large float arrays.

    Returns the product, or None when the inputs are not large float (..., 4) arrays, numba is
    off, or the kernel met a NaN/infinity; the caller then validates (raising its usual error)
    and calls :func:`mul`.  ``out``, when given, may have been written even when None is returned.
    """
    return _try_pairwise("mul", a, b, (4, 4, 4), out)


def try_rotate(q, v, out: np.ndarray | None = None) -> np.ndarray | None:
    """Validate-and-rotate in one pass (q finite, |q|² in range, v finite); None as in :func:`try_mul`."""
    return _try_pairwise("rotate", q, v, (4, 3, 3), out)


def try_to_matrix(q) -> np.ndarray | None:
    """(..., 3, 3) matrices of a large float (..., 4) array checked finite and non-zero in the same
    pass; None when not eligible or invalid (the caller validates and raises)."""
    q = _float_array(q)
    if q is None or q.ndim == 0 or q.shape[-1] != 4:
        return None
    lead = q.shape[:-1]
    n = math.prod(lead)
    if not _use_numba(n):
        return None
    m = np.empty(lead + (3, 3))
    bad, zeros = run("to_matrix", q.reshape(n, 4), m.reshape(n, 3, 3))
    if bad != 0.0 or zeros:
        return None
    return m


def try_slerp(a, b, t, normalize: bool, first_use: int = 0) -> np.ndarray | None:
    """Slerp of large float arrays in one pass (inputs checked finite, and non-zero when
    ``normalize``; a and b normalized first when ``normalize``); None when not eligible or invalid.

    ``t`` may be a float ndarray or a Python/numpy real number.  ``first_use``: as for
    :func:`numba_worth` (0: numba is imported for any call from :data:`NUMBA_THRESHOLD` on).
    """
    a, b = _float_array(a), _float_array(b)
    if isinstance(t, (float, int, np.floating, np.integer)) and not isinstance(t, bool):
        t = np.asarray(t, dtype=np.float64)
    else:
        t = _float_array(t)
    if a is None or b is None or t is None or a.ndim == 0 or b.ndim == 0 or a.shape[-1] != 4 or b.shape[-1] != 4:
        return None
    try:
        lead = np.broadcast_shapes(a.shape[:-1], b.shape[:-1], t.shape)
    except ValueError:
        return None
    n = math.prod(lead)
    if not numba_worth(n, NUMBA_THRESHOLD, first_use, "sample" if first_use else None):
        return None
    out = np.empty(lead + (4,))
    a_rows, b_rows, t_rows = (
        _broadcast_rows(a, 1, lead, n),
        _broadcast_rows(b, 1, lead, n),
        _broadcast_rows(t, 0, lead, n),
    )
    bad, zeros = run("slerp", a_rows, b_rows, t_rows, out.reshape(n, 4), normalize)
    if bad != 0.0 or zeros:
        return None
    return out


def gather_slerp(q: np.ndarray, i0: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray | None:
    """slerp(q[i0], q[i0 + 1], u) of unit keys in one pass (no gathered copies), or None (numpy's turn).

    ``q`` (K, 4) float64 unit quaternions (trusted: a track's validated keys; any strides), ``i0``
    (T,) int64 segment indices with 0 <= i0 < K - 1, ``u`` (T,) float64 fractions; ``out`` (T, 4)
    float64, any strides (e.g. one joint's column of a (T, J, 4) pose).  None when T is below
    :data:`NUMBA_THRESHOLD` or numba is off (or not imported yet and T < ``FIRST_USE['sample']``):
    the caller gathers and runs its numpy slerp.
    """
    n = len(i0)
    if (
        q.dtype != np.float64
        or q.ndim != 2
        or q.shape[1] != 4
        or not numba_worth(n, NUMBA_THRESHOLD, FIRST_USE["sample"], "sample")
    ):
        return None
    if out is None:
        out = np.empty((n, 4))
    i0 = np.ascontiguousarray(i0, dtype=np.int64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    run("gather_slerp", np.broadcast_to(q, q.shape), i0, u, out)
    return out


def bezier_slerp(q, b1, b2, i0, u) -> np.ndarray | None:
    """The spherical cubic Bézier of :class:`quatrig.anim.interpolants.Cubic` in one pass, or None.

    Segment i0 (T,) runs from key ``q[i0]`` through control points ``b1[i0]``, ``b2[i0]`` to
    ``q[i0 + 1]`` (all unit, float64, (K, 4) and (K - 1, 4)); De Casteljau with slerp at fractions
    u (T,).  None below :data:`NUMBA_THRESHOLD` or with numba off.
    """
    n = len(i0)
    if not numba_worth(n, NUMBA_THRESHOLD, FIRST_USE["sample"], "sample"):
        return None
    if any(x.dtype != np.float64 or x.ndim != 2 for x in (q, b1, b2)):
        return None
    out = np.empty((n, 4))
    i0 = np.ascontiguousarray(i0, dtype=np.int64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    run("bezier_slerp", *(np.broadcast_to(x, x.shape) for x in (q, b1, b2)), i0, u, out)
    return out
