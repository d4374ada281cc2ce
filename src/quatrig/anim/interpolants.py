"""Interpolants: small strategy classes that evaluate a keyframe track at times.

Each takes key times (K,), values (K, C) (C = 4: rotations (w, x, y, z); C = 3:
vectors), optional tangents, and query times (T,), and returns (T, C).
Queries outside the keys clamp to the first/last key.  Vectorized: one
``searchsorted`` over all times, no loop over times or keys.

Registered names (:data:`INTERPOLANTS`):

- ``'step'`` — hold the previous key (glTF STEP);
- ``'step-left'`` — hold the next key (left-continuous; a reversed step track);
- ``'linear'`` — slerp on the shortest arc / lerp (glTF LINEAR);
- ``'cubic'`` — C¹ splines.  With explicit tangents (``Track.tangents``, glTF
  CUBICSPLINE) the glTF cubic Hermite on the 4 components, then renormalized;
  without tangents, automatic Catmull-Rom tangents: for vectors the Hermite
  with m_k = (p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1}); for rotations a spherical
  cubic Bézier (De Casteljau with slerp) whose control points lie along the
  Catmull-Rom angular velocity of each key, which is C¹ on the sphere for any
  key spacing;
- ``'squad'`` — Shoemake's squad with neighbour keys (C¹ for evenly spaced keys).
"""

from __future__ import annotations

import numpy as np

from .. import _kernels


def _slerp_unit(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Slerp of unit quaternions on the shortest arc, broadcasting (trusts its input).

    out ∝ sin((1-t)θ)/sin θ · a + sin(tθ)/sin θ · b, θ = acos|a·b|; lerp weights below θ = 1e-6, where
    they agree with the sines to rounding (the weights depend on θ only at second order).  Large
    inputs run the numba slerp kernel (the same result to ~1e-15).
    """
    out = _kernels.try_slerp(a, b, t, normalize=False, first_use=_kernels.FIRST_USE["sample"])
    if out is not None:
        return out
    return _slerp_unit_np(a, b, t)


def _slerp_unit_np(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """:func:`_slerp_unit` in numpy (for callers whose kernel was just declined: no second try)."""
    d = np.einsum("...i,...i->...", a, b)
    sign = np.where(d < 0, -1.0, 1.0)
    theta = np.arccos(np.minimum(np.abs(d), 1.0))
    st = np.sin(theta)
    small = st < 1e-6
    st = np.where(small, 1.0, st)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / st)
    wb = np.where(small, t, np.sin(t * theta) / st) * sign
    out = wa[..., None] * a + wb[..., None] * b
    out /= np.sqrt(np.einsum("...i,...i->...", out, out))[..., None]
    return out


def locate(times: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index i (keys i, i+1) and fraction u in [0, 1] of each query time.

    Times before the first key give (0, 0); after the last, (K-2, 1).  With one
    key, (0, 0) everywhere.
    """
    k = len(times)
    if k < 2:
        return np.zeros(t.shape, dtype=np.int64), np.zeros(t.shape)
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, k - 2)
    t0 = times[i]
    dt = times[i + 1] - t0
    u = np.clip((t - t0) / dt, 0.0, 1.0)
    return i, u


class Interpolant:
    """Base strategy: ``evaluate(times, values, t, rotation, tangents)`` → (T, C).

    A strategy whose evaluation needs per-track data computed from all keys
    (tangents, control points) overrides :meth:`prepare`, which :class:`Track`
    calls once and caches, and takes the result as ``evaluate(..., prepared=)``.
    """

    name = "base"

    def prepare(self, times, values, rotation: bool, tangents=None):
        """Per-track data for :meth:`evaluate` (computed once per Track); None if there is none."""
        return None

    def evaluate(self, times, values, t, rotation: bool, tangents=None) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class Step(Interpolant):
    """Hold each key's value until the next key (glTF STEP)."""

    name = "step"

    def evaluate(self, times, values, t, rotation: bool, tangents=None) -> np.ndarray:
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        return values[i]


class StepLeft(Interpolant):
    """Left-continuous step: key k's value holds on (t_{k-1}, t_k] (and before the first key).

    What a :class:`Step` track becomes when reversed in time (``clip.reverse()``), so
    reversing twice gives the original back exactly, at key instants too.
    """

    name = "step-left"

    def evaluate(self, times, values, t, rotation: bool, tangents=None) -> np.ndarray:
        i = np.clip(np.searchsorted(times, t, side="left"), 0, len(times) - 1)
        return values[i]


class Linear(Interpolant):
    """Linear interpolation: slerp on the shortest arc for rotations, lerp for vectors (glTF LINEAR)."""

    name = "linear"

    def evaluate(self, times, values, t, rotation: bool, tangents=None) -> np.ndarray:
        i, u = locate(times, t)
        if len(times) < 2:
            return values[i]
        if rotation and i.ndim == 1:  # many times: one pass, no gathered copies
            out = _kernels.gather_slerp(values, i, u)
            return out if out is not None else _slerp_unit_np(values[i], values[i + 1], u)
        a, b = values[i], values[i + 1]
        if rotation:
            return _slerp_unit(a, b, u)
        return a + (b - a) * u[..., None]


def hermite_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cubic Hermite basis (h00, h10, h01, h11) at fractions u: p = h00 p0 + h10 Δt m0 + h01 p1 + h11 Δt m1."""
    u2 = u * u
    u3 = u2 * u
    return 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
         aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw],
        axis=-1,
    )  # fmt: skip


def _qlog_vec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, radians) of unit quaternions, the short way round."""
    q = np.where((q[..., :1] < 0), -q, q)
    v = q[..., 1:]
    vn = np.linalg.norm(v, axis=-1)
    ang = 2 * np.arctan2(vn, q[..., 0])
    scale = np.where(vn < 1e-12, 2.0, ang / np.where(vn < 1e-12, 1.0, vn))
    return v * scale[..., None]


def _qexp_vec(r: np.ndarray) -> np.ndarray:
    """Unit quaternion of rotation vectors r (..., 3) (radians)."""
    half = 0.5 * np.linalg.norm(r, axis=-1)
    sinc = np.where(half < 1e-8, 0.5 - half**2 / 12.0, np.sin(half) / np.where(half < 1e-8, 1.0, 2 * half))
    return np.concatenate([np.cos(half)[..., None], r * sinc[..., None]], axis=-1)


def catmull_rom_tangents(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(K, C) Catmull-Rom tangents m_k = (p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1}), one-sided at the ends."""
    m = np.empty_like(values)
    m[1:-1] = (values[2:] - values[:-2]) / (times[2:] - times[:-2])[:, None]
    m[0] = (values[1] - values[0]) / (times[1] - times[0])
    m[-1] = (values[-1] - values[-2]) / (times[-1] - times[-2])
    return m


def angular_velocity_tangents(times: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(K, 3) body angular velocities (rad/s) at rotation keys, the Catmull-Rom analogue.

    ω_k = (Δt_{k-1} v_{k-1} + Δt_k v_k) / (Δt_{k-1} + Δt_k) with segment velocities
    v_i = log(q_i⁻¹ q_{i+1}) / Δt_i (rotation vectors); one-sided at the ends.
    """
    dt = np.diff(times)
    conj = q[:-1] * np.array([1.0, -1.0, -1.0, -1.0])
    rel = _qlog_vec(_qmul(conj, q[1:]))  # (K-1, 3): rotation over each segment
    w = np.empty((len(times), 3))
    w[1:-1] = (rel[:-1] + rel[1:]) / (dt[:-1] + dt[1:])[:, None]
    w[0] = rel[0] / dt[0]
    w[-1] = rel[-1] / dt[-1]
    return w


class Cubic(Interpolant):
    """C¹ cubic splines (glTF CUBICSPLINE when tangents are given, Catmull-Rom otherwise).

    With tangents (K, 2, C) — ``[:, 0]`` in-tangents, ``[:, 1]`` out-tangents, in
    value units per second — each segment is the glTF Hermite
    p(u) = h00 v_k + h10 Δt b_k + h01 v_{k+1} + h11 Δt a_{k+1}; rotations are then
    renormalized.  Without tangents, vectors use Catmull-Rom tangents and
    rotations a spherical cubic Bézier evaluated by De Casteljau with slerp,
    control points b1 = q_k exp(ω_k Δt/3), b2 = q_{k+1} exp(-ω_{k+1} Δt/3) (ω the
    Catmull-Rom angular velocity): the curve passes through the keys, has angular
    velocity ω_k at each key from both sides (C¹), and two keys give plain slerp.
    """

    name = "cubic"

    def prepare(self, times, values, rotation: bool, tangents=None):
        """Catmull-Rom tangents m (K, 3) for vectors, Bézier control points (b1, b2) (K-1, 4) for rotations."""
        if tangents is not None or len(times) < 2:
            return None
        if not rotation:
            return catmull_rom_tangents(times, values)
        w = angular_velocity_tangents(times, values)
        seg = np.diff(times)[:, None]
        return _qmul(values[:-1], _qexp_vec(w[:-1] * seg / 3)), _qmul(values[1:], _qexp_vec(-w[1:] * seg / 3))

    def evaluate(self, times, values, t, rotation: bool, tangents=None, prepared=None) -> np.ndarray:
        i, u = locate(times, t)
        if len(times) < 2:
            return values[i]
        dt = (times[i + 1] - times[i])[..., None]
        if tangents is not None:
            h00, h10, h01, h11 = (h[..., None] for h in hermite_basis(u))
            out = h00 * values[i] + h10 * dt * tangents[i, 1] + h01 * values[i + 1] + h11 * dt * tangents[i + 1, 0]
            if rotation:
                out /= np.linalg.norm(out, axis=-1, keepdims=True)
            return out
        if prepared is None:
            prepared = self.prepare(times, values, rotation)
        if not rotation:
            m = prepared
            h00, h10, h01, h11 = (h[..., None] for h in hermite_basis(u))
            return h00 * values[i] + h10 * dt * m[i] + h01 * values[i + 1] + h11 * dt * m[i + 1]
        b1, b2 = prepared
        slerp = _slerp_unit
        if i.ndim == 1:
            out = _kernels.bezier_slerp(values, b1, b2, i, u)  # many times: one fused pass
            if out is not None:
                return out
            slerp = _slerp_unit_np  # the kernels were declined for this work: not six more tries
        p0, p1, p2, p3 = values[i], b1[i], b2[i], values[i + 1]
        a = slerp(p0, p1, u)
        b = slerp(p1, p2, u)
        c = slerp(p2, p3, u)
        return slerp(slerp(a, b, u), slerp(b, c, u), u)


class Squad(Interpolant):
    """Shoemake's squad between keys k and k+1 with neighbours k-1 and k+2 (clamped at the ends).

    squad = slerp(slerp(q_k, q_{k+1}, u), slerp(s_k, s_{k+1}, u), 2u(1-u)); C¹ when keys
    are evenly spaced in time.  Vectors fall back to Catmull-Rom (like :class:`Cubic`).
    """

    name = "squad"

    def prepare(self, times, values, rotation: bool, tangents=None):
        """Squad control points s (K, 4) for rotations; Catmull-Rom tangents for vectors."""
        if not rotation or len(times) < 2:
            return Cubic().prepare(times, values, rotation, None)
        from ..quat.interp import squad_control

        k = len(times)
        prev = values[np.maximum(np.arange(k) - 1, 0)]
        nxt = values[np.minimum(np.arange(k) + 1, k - 1)]
        return squad_control(prev, values, nxt)

    def evaluate(self, times, values, t, rotation: bool, tangents=None, prepared=None) -> np.ndarray:
        if prepared is None:
            prepared = self.prepare(times, values, rotation)
        if not rotation or len(times) < 2:
            return Cubic().evaluate(times, values, t, rotation, None, prepared)
        s = prepared
        i, u = locate(times, t)
        q1, q2 = values[i], values[i + 1]
        return _slerp_unit(_slerp_unit(q1, q2, u), _slerp_unit(s[i], s[i + 1], u), 2 * u * (1 - u))


#: name → interpolant class.
INTERPOLANTS: dict[str, type[Interpolant]] = {"step": Step, "step-left": StepLeft, "linear": Linear, "cubic": Cubic,
                                              "squad": Squad}  # fmt: skip


def get_interpolant(spec) -> Interpolant:
    """An interpolant instance from a name ('step', 'linear', 'cubic', …) or an instance."""
    if isinstance(spec, Interpolant):
        return spec
    if isinstance(spec, str) and spec.lower() in INTERPOLANTS:
        return INTERPOLANTS[spec.lower()]()
    from ..errors import QuatrigError

    raise QuatrigError(f"unknown interpolation {spec!r}; expected one of {sorted(INTERPOLANTS)}")
