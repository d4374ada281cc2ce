"""Joint limits on the rest-relative rotation, split as swing · twist.

For joint j with local rotation r and rest rotation ``rest``, the limited rotation is
d = rest⁻¹ · r, in the joint's own rest frame (the frame in which its children's offsets are written).
d is split as d = swing · twist, twist about the limit's ``axis`` a and swing about an axis
perpendicular to a.  A limit is one of:

- **cone** — the swing's rotation vector s (⊥ a), written in a basis (u, v) of the plane ⊥ a, lies in
  an ellipse: ((s·u − c_u)/α_u)² + ((s·v − c_v)/α_v)² ≤ 1 (a circular cone when α_u = α_v and c = 0);
  the twist angle τ lies in [lo, hi].  Positive swing about v moves the bone toward u; positive swing
  about u moves it toward −v = u × a.
- **hinge** — d is a rotation about a only (no swing), by an angle in [lo, hi].
- **fixed** — d is the identity (r = rest).

:meth:`Limits.clamp` returns the nearest allowed rotation (swing and twist projected separately:
the swing to the nearest point of its ellipse, the twist into its range), :meth:`Limits.violations`
the angle (radians) between a rotation and its clamp — 0 exactly when the rotation is allowed.
Both are vectorized over any batch of poses (..., J, 4).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError
from . import _kernels
from . import _math as m

__all__ = ["JointLimit", "Limits", "cone", "hinge", "fixed", "FREE", "CONE", "HINGE", "FIXED"]

FREE, CONE, HINGE, FIXED = 0, 1, 2, 3
_KIND_NAMES = {CONE: "cone", HINGE: "hinge", FIXED: "fixed"}
_INSIDE_TOL = 1e-9  # radians (twist) and relative (ellipse) slack when testing "inside"


def _vec3(x, what: str) -> tuple[float, float, float] | None:
    if x is None:
        return None
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise QuatrigError(f"{what}: expected 3 numbers, got {x!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
        raise QuatrigError(f"{what}: expected 3 finite numbers, not all zero, got {x!r}")
    a = a / np.linalg.norm(a)
    return (float(a[0]), float(a[1]), float(a[2]))


def _pair(x, what: str) -> tuple[float, float]:
    try:
        a = np.asarray(x, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise QuatrigError(f"{what}: expected 1 or 2 numbers, got {x!r}") from None
    if a.size == 1:
        a = np.array([a[0], a[0]])
    if a.size != 2 or not np.all(np.isfinite(a)):
        raise QuatrigError(f"{what}: expected 1 or 2 finite numbers, got {x!r}")
    return (float(a[0]), float(a[1]))


@dataclass(frozen=True)
class JointLimit:
    """The limit of one joint (make one with :func:`cone`, :func:`hinge` or :func:`fixed`).

    Angles in radians.  ``axis`` and ``ref`` are unit vectors in the joint's rest frame (None: derived
    from the skeleton when the :class:`Limits` is built).
    """

    kind: str
    axis: tuple[float, float, float] | None = None
    half_angle: tuple[float, float] = (math.pi, math.pi)
    center: tuple[float, float] = (0.0, 0.0)
    twist: tuple[float, float] = (-math.pi, math.pi)
    ref: tuple[float, float, float] | None = None

    def to_dict(self, degrees: bool = False) -> dict:
        """A plain dict (as in the ``[limits]`` table of timeline files)."""
        k = math.degrees if degrees else float
        out: dict = {"type": self.kind}
        if self.axis is not None:
            out["axis"] = list(self.axis)
        if self.kind == "cone":
            out["half_angle"] = [k(a) for a in self.half_angle]
            out["twist"] = [k(a) for a in self.twist]
            if self.center != (0.0, 0.0):
                out["center"] = [k(a) for a in self.center]
            if self.ref is not None:
                out["ref"] = list(self.ref)
        elif self.kind == "hinge":
            out["range"] = [k(a) for a in self.twist]
        if degrees:
            out["degrees"] = True
        return out


def cone(half_angle, twist=(-math.pi, math.pi), axis=None, *, ref=None, center=(0.0, 0.0)) -> JointLimit:
    """A swing cone (circular, or elliptical with two half angles) with a twist range.

    Parameters
    ----------
    half_angle : float or (float, float)
        Half angle of the cone in radians, in (0, π]; two values (α_u, α_v) give an elliptical cone:
        the swing's rotation vector s satisfies ((s·u − c_u)/α_u)² + ((s·v − c_v)/α_v)² ≤ 1.
    twist : (lo, hi)
        Allowed twist about ``axis`` in radians, −π ≤ lo ≤ hi ≤ π (default: free).
    axis : (3,) array_like, optional
        Twist axis in the joint's rest frame; default the bone's rest direction toward its child.
    ref : (3,) array_like, optional
        Direction of u (projected ⊥ axis); default the rest-frame basis axis (X, Y, Z in that order)
        least aligned with ``axis``.  v = axis × u.
    center : (float, float)
        Centre (c_u, c_v) of the ellipse in the swing plane, radians (a cone leaning to one side).

    Examples
    --------
    >>> lim = cone(0.5, twist=(-0.2, 0.2))
    >>> lim.kind, lim.half_angle
    ('cone', (0.5, 0.5))
    """
    half = _pair(half_angle, "cone half_angle")
    cen = _pair(center, "cone center")
    tw = _pair(twist, "cone twist")
    if not (0 < half[0] <= math.pi and 0 < half[1] <= math.pi):
        raise QuatrigError(f"cone half_angle must be in (0, π] radians, got {half}; use fixed() for none")
    if abs(cen[0]) + half[0] > math.pi + 1e-9 or abs(cen[1]) + half[1] > math.pi + 1e-9:
        raise QuatrigError(f"cone center {cen} + half_angle {half} reaches past π")
    if not (-math.pi - 1e-9 <= tw[0] <= tw[1] <= math.pi + 1e-9):
        raise QuatrigError(f"cone twist must be (lo, hi) with -π ≤ lo ≤ hi ≤ π radians, got {tw}")
    return JointLimit("cone", _vec3(axis, "cone axis"), half, cen, tw, _vec3(ref, "cone ref"))


def hinge(axis, lo: float, hi: float) -> JointLimit:
    """A hinge: rotation about ``axis`` (joint rest frame) only, by an angle in [lo, hi] radians.

    Examples
    --------
    >>> hinge([1, 0, 0], 0.0, 2.4).twist
    (0.0, 2.4)
    """
    lo, hi = float(lo), float(hi)
    if not (-math.pi - 1e-9 <= lo <= hi <= math.pi + 1e-9):
        raise QuatrigError(f"hinge range must satisfy -π ≤ lo ≤ hi ≤ π radians, got ({lo}, {hi})")
    ax = _vec3(axis, "hinge axis")
    return JointLimit("hinge", ax, (0.0, 0.0), (0.0, 0.0), (lo, hi))


def fixed() -> JointLimit:
    """No rotation away from the rest rotation."""
    return JointLimit("fixed", None, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))


def limit_from_dict(d: Mapping, what: str = "limit") -> JointLimit:
    """A :class:`JointLimit` from its dict form (see :meth:`JointLimit.to_dict`); angles in radians unless
    ``degrees`` is true."""
    if not isinstance(d, Mapping):
        raise QuatrigError(f"{what}: expected a table, got {type(d).__name__}")
    kind = d.get("type")
    if kind is None:
        kinds = [k for k in ("cone", "hinge", "fixed") if k in d]
        kind = kinds[0] if len(kinds) == 1 else None
    allowed = {"type", "degrees", "axis", "cone", "hinge", "fixed", "half_angle", "twist", "ref", "center", "range"}
    extra = sorted(set(d) - allowed)
    if extra:
        raise QuatrigError(f"{what}: unknown key {extra[0]!r} (allowed: {', '.join(sorted(allowed))})")
    deg = bool(d.get("degrees", False))

    def ang(x):
        a = np.asarray(_pair(x, what) if not isinstance(x, (int, float)) else (x, x), dtype=np.float64)
        return tuple(np.radians(a).tolist()) if deg else tuple(a.tolist())

    if kind == "fixed":
        return fixed()
    if kind == "hinge":
        rng = d.get("range")
        if rng is None:
            raise QuatrigError(f"{what}: a hinge needs range = [lo, hi]")
        axis = d.get("axis", d.get("hinge") if not isinstance(d.get("hinge"), bool) else None)
        if axis is None:
            raise QuatrigError(f"{what}: a hinge needs an axis")
        lo, hi = ang(rng)
        return hinge(axis, lo, hi)
    if kind == "cone":
        half = d.get("half_angle", d.get("cone") if not isinstance(d.get("cone"), bool) else None)
        if half is None:
            raise QuatrigError(f"{what}: a cone needs half_angle")
        tw = ang(d["twist"]) if "twist" in d else (-math.pi, math.pi)
        return cone(ang(half), twist=tw, axis=d.get("axis"), ref=d.get("ref"), center=ang(d.get("center", 0.0)))
    raise QuatrigError(f"{what}: expected type = 'cone', 'hinge' or 'fixed', got {kind!r}")


def _default_axis(skeleton, j: int) -> np.ndarray:
    """Bone rest direction of joint j in its rest frame: the sum of its children's offsets (its own
    offset for a leaf; +Y when both vanish)."""
    kids = skeleton.children(j)
    v = np.sum(skeleton.offsets[kids], axis=0) if kids else np.zeros(3)
    if np.linalg.norm(v) < 1e-12 and kids:
        v = skeleton.offsets[kids[0]]
    if np.linalg.norm(v) < 1e-12:
        v = skeleton.offsets[j] if not kids else v
    if np.linalg.norm(v) < 1e-12:
        v = np.array([0.0, 1.0, 0.0])
    return v / np.linalg.norm(v)


def _basis(axis: np.ndarray, ref) -> tuple[np.ndarray, np.ndarray]:
    if ref is None:
        ref = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = np.asarray(ref, dtype=np.float64)
    u = u - np.dot(u, axis) * axis
    if np.linalg.norm(u) < 1e-9:
        u = np.eye(3)[int(np.argmin(np.abs(axis)))]
        u = u - np.dot(u, axis) * axis
    u = u / np.linalg.norm(u)
    return u, np.cross(axis, u)


class Limits:
    """Joint limits of one skeleton, vectorized over poses.

    Parameters
    ----------
    skeleton : Skeleton
    joints : mapping of joint name (or index) → :class:`JointLimit`
        Joints not named are free.
    reference : (J, 4) array_like, optional
        The local rotations the limits are measured from (d = reference⁻¹ · r); default the skeleton's rest
        rotations.  For rigs whose rest pose is not a natural one (Bandai-Namco BVH puts every bone along +X),
        a standing pose.

    Attributes
    ----------
    names : tuple of str, the skeleton's joint names
    specs : dict of joint name → JointLimit (axes resolved)
    kind : (J,) int8, 0 free, 1 cone, 2 hinge, 3 fixed
    axis, u, v : (J, 3) unit vectors in each joint's rest frame
    half_angle, center, twist : (J, 2) radians

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> from quatrig import ik
    >>> sk = humanoid()
    >>> lim = ik.Limits(sk, {"LeftLowerArm": ik.hinge([0, -1, 0], 0.0, 2.6)})
    >>> bent_back = sk.rest_pose().rotations.copy()
    >>> bent_back[sk.index("LeftLowerArm")] = [np.cos(0.25), 0, np.sin(0.25), 0]   # 0.5 rad the wrong way
    >>> round(float(lim.violations(bent_back)[sk.index("LeftLowerArm")]), 6)
    0.5
    >>> float(lim.violations(lim.clamp(bent_back)).max())
    0.0
    """

    def __init__(self, skeleton, joints: Mapping | None = None, *, reference=None) -> None:
        self.names: tuple[str, ...] = tuple(skeleton.names)
        nj = len(self.names)
        if reference is None:
            self.rest = np.array(skeleton.rest_rotations, dtype=np.float64)
        else:
            ref = np.asarray(reference, dtype=np.float64)
            if ref.shape != (nj, 4) or not np.all(np.isfinite(ref)) or np.any(np.linalg.norm(ref, axis=1) < 1e-12):
                raise QuatrigError(f"Limits: expected reference rotations of shape ({nj}, 4), finite and non-zero")
            self.rest = ref / np.linalg.norm(ref, axis=1, keepdims=True)
        self.kind = np.zeros(nj, dtype=np.int8)
        self.axis = np.tile([0.0, 1.0, 0.0], (nj, 1))
        self.u = np.tile([1.0, 0.0, 0.0], (nj, 1))
        self.v = np.tile([0.0, 0.0, -1.0], (nj, 1))
        self.half_angle = np.full((nj, 2), math.pi)
        self.center = np.zeros((nj, 2))
        self.twist = np.tile([-math.pi, math.pi], (nj, 1))
        self.specs: dict[str, JointLimit] = {}
        for key, spec in dict(joints or {}).items():
            try:
                j = skeleton.index(key)
            except Exception as e:
                raise QuatrigError(f"Limits: {e}") from None
            if not isinstance(spec, JointLimit):
                spec = limit_from_dict(spec, f"limit of {self.names[j]!r}")
            ax = np.asarray(spec.axis) if spec.axis is not None else _default_axis(skeleton, j)
            u, v = _basis(ax, spec.ref)
            self.kind[j] = {"cone": CONE, "hinge": HINGE, "fixed": FIXED}[spec.kind]
            self.axis[j], self.u[j], self.v[j] = ax, u, v
            self.half_angle[j] = spec.half_angle
            self.center[j] = spec.center
            self.twist[j] = spec.twist
            self.specs[self.names[j]] = JointLimit(
                spec.kind, tuple(float(a) for a in ax), spec.half_angle, spec.center, spec.twist,
                tuple(float(a) for a in u) if spec.kind == "cone" else None,
            )  # fmt: skip
        for a in (self.rest, self.kind, self.axis, self.u, self.v, self.half_angle, self.center, self.twist):
            a.flags.writeable = False
        self.limited = np.flatnonzero(self.kind != FREE)

    # ------------------------------------------------------------------ queries
    def __len__(self) -> int:
        return len(self.specs)

    def __contains__(self, joint) -> bool:
        return joint in self.specs

    def __getitem__(self, joint: str) -> JointLimit:
        return self.specs[joint]

    def __repr__(self) -> str:
        counts = {name: int(np.sum(self.kind == k)) for k, name in _KIND_NAMES.items()}
        body = ", ".join(f"{n} {name}s" for name, n in counts.items() if n)
        return f"Limits({len(self.specs)} of {len(self.names)} joints: {body or 'none'})"

    def __eq__(self, other) -> bool:
        if not isinstance(other, Limits):
            return NotImplemented
        return self.names == other.names and all(
            np.allclose(getattr(self, k), getattr(other, k))
            for k in ("rest", "kind", "axis", "u", "half_angle", "center", "twist")
        )

    __hash__ = object.__hash__

    def to_dict(self, degrees: bool = False) -> dict:
        """``{joint: limit dict}`` as in the ``[limits]`` table of timeline files."""
        return {name: spec.to_dict(degrees) for name, spec in self.specs.items()}

    def rebind(self, skeleton) -> Limits:
        """The same limits on another skeleton with the same joint names (axes kept as resolved)."""
        return Limits(skeleton, self.specs, reference=self.rest)

    def restricted(self, joints) -> Limits:
        """Only the limits of ``joints`` (names); the others become free."""
        keep = set(joints)
        out = object.__new__(Limits)  # same arrays (read-only), fewer limited joints
        out.__dict__.update(self.__dict__)
        out.specs = {k: s for k, s in self.specs.items() if k in keep}
        kind = np.array(self.kind)
        kind[[j for j, n in enumerate(self.names) if n not in keep]] = FREE
        kind.flags.writeable = False
        out.kind = kind
        out.limited = np.flatnonzero(kind != FREE)
        return out

    # ------------------------------------------------------------------ the math
    def _check(self, rotations) -> np.ndarray:
        try:
            r = np.asarray(rotations, dtype=np.float64)
        except (TypeError, ValueError):
            raise QuatrigError("expected rotations as numbers of shape (..., J, 4)") from None
        nj = len(self.names)
        if r.ndim < 2 or r.shape[-2:] != (nj, 4):
            raise QuatrigError(f"expected rotations of shape (..., {nj}, 4) for {nj} joints, got {r.shape}")
        return r

    def clamp(self, rotations, joints=None) -> np.ndarray:
        """The nearest rotations within the limits (allowed rotations come back unchanged, bit for bit).

        Parameters
        ----------
        rotations : (..., J, 4) array_like, (w, x, y, z), unit — local joint rotations
        joints : sequence of int, optional
            Clamp only these joint indices (default: every limited joint).

        Returns
        -------
        (..., J, 4) ndarray
        """
        r = self._check(rotations)
        out = np.array(r, dtype=np.float64, copy=True)
        js = self.limited if joints is None else np.intersect1d(np.asarray(joints, dtype=np.int64), self.limited)
        if len(js):
            out[..., js, :] = self.clamp_joints(r[..., js, :], js)
        return out

    def violations(self, rotations) -> np.ndarray:
        """(..., J) angle in radians between each joint's rotation and its clamp (0 when allowed)."""
        r = self._check(rotations)
        out = np.zeros(r.shape[:-1])
        js = self.limited
        if len(js):
            sub = r[..., js, :]
            out[..., js] = m.qangle(sub, self.clamp_joints(sub, js))
        return out

    def clamp_joints(self, r: np.ndarray, js: np.ndarray) -> np.ndarray:
        """Clamp local rotations ``r`` (..., len(js), 4) of joints ``js`` (trusted input; see :meth:`clamp`)."""
        js = np.asarray(js, dtype=np.int64)
        rest = self.rest[js]
        a, u, v = self.axis[js], self.u[js], self.v[js]
        kind = self.kind[js]
        fast = _kernels.clamp_rows(r, rest, a, u, v, kind, self.half_angle[js], self.center[js], self.twist[js])
        if fast is not None:  # numba, the same steps per rotation (large batches, numba already imported)
            return fast
        d = m.qmul(m.qconj(rest), r)
        d = np.where(d[..., :1] < 0, -d, d)
        ta = m.dot(d[..., 1:], a)
        tau = 2.0 * np.arctan2(ta, d[..., 0])
        twist_q = m.qnormalize(np.concatenate([d[..., :1], ta[..., None] * a], axis=-1))
        swing = m.qmul(d, m.qconj(twist_q))
        s = m.logmap(swing)
        su, sv = m.dot(s, u), m.dot(s, v)
        # swing: cones project onto the ellipse, hinges and fixed joints have none
        cu, cv = self.center[js, 0], self.center[js, 1]
        is_cone = kind == CONE
        eu = np.where(is_cone, self.half_angle[js, 0], 1.0)
        ev = np.where(is_cone, self.half_angle[js, 1], 1.0)
        pu, pv = su - cu, sv - cv
        qu, qv = _ellipse_project(pu, pv, eu, ev)
        su2 = np.where(is_cone, qu + cu, 0.0)
        sv2 = np.where(is_cone, qv + cv, 0.0)
        swing_ok = np.where(is_cone, (qu == pu) & (qv == pv), np.abs(su) + np.abs(sv) <= _INSIDE_TOL)
        # twist into [lo, hi] (the nearer end on the circle when outside)
        lo, hi = self.twist[js, 0], self.twist[js, 1]
        full = hi - lo >= 2 * math.pi - 1e-12
        inside_t = full | ((tau >= lo - _INSIDE_TOL) & (tau <= hi + _INSIDE_TOL))
        dlo = np.abs(np.angle(np.exp(1j * (tau - lo))))
        dhi = np.abs(np.angle(np.exp(1j * (tau - hi))))
        tau2 = np.where(inside_t, np.clip(tau, lo, hi), np.where(dlo <= dhi, lo, hi))
        tau2 = np.where(kind == FIXED, 0.0, tau2)
        ok = swing_ok & inside_t & (kind != FIXED) | ((kind == FIXED) & (m.qangle(d, m.IDENTITY) <= _INSIDE_TOL))
        new_d = m.qmul(m.expmap(su2[..., None] * u + sv2[..., None] * v), m.axis_angle(a, tau2))
        new_r = m.qmul(rest, new_d)
        return np.where(ok[..., None], r, new_r)


def _ellipse_project(pu, pv, eu, ev, iterations: int = 60):
    """Nearest point of the ellipse (x/eu)² + (y/ev)² ≤ 1 to (pu, pv); points inside come back unchanged.

    Outside a circle the nearest point is radial (p · e / |p|); outside an ellipse, points solve
    F(t) = Σ (eᵢ pᵢ / (t + eᵢ²))² = 1 for t ≥ 0, x_i = eᵢ² pᵢ / (t + eᵢ²), by Newton on F^(-1/2) − 1 from
    t = 0 (increasing, nearly linear and concave: monotone, a few steps even far outside); then scaled onto
    the boundary.
    """
    pu, pv, eu, ev = np.broadcast_arrays(pu, pv, eu, ev)
    val = (pu / eu) ** 2 + (pv / ev) ** 2
    outside = val > 1.0 + _INSIDE_TOL
    qu, qv = pu.copy(), pv.copy()
    circle = outside & (eu == ev)  # a circle (every circular cone, and the unused swings of hinges): radial
    if np.any(circle):
        x, y, a = pu[circle], pv[circle], eu[circle]
        s = (1.0 - 1e-12) * a / np.sqrt(x * x + y * y)
        qu[circle], qv[circle] = x * s, y * s
        outside = outside & ~circle
    if np.any(outside):
        x, y, a, b = pu[outside], pv[outside], eu[outside], ev[outside]
        a2, b2 = a * a, b * b
        t = np.zeros_like(x)
        act = np.arange(len(x))  # the points still iterating
        for _ in range(iterations):
            ta, tb = t[act] + a2[act], t[act] + b2[act]
            fu, fv = a[act] * x[act] / ta, b[act] * y[act] / tb
            big_f = fu * fu + fv * fv
            going = np.abs(big_f - 1.0) >= 1e-14
            act, ta, tb, fu, fv, big_f = act[going], ta[going], tb[going], fu[going], fv[going], big_f[going]
            if not len(act):
                break
            # Newton on φ(t) = F(t)^(-1/2) - 1 (nearly linear in t, concave: from the left it never overshoots)
            d_f = -2.0 * (fu * fu / ta + fv * fv / tb)
            phi = 1.0 / np.sqrt(big_f) - 1.0
            d_phi = -0.5 * d_f / (big_f * np.sqrt(big_f))
            t[act] = t[act] + np.maximum(-phi / np.where(d_phi > 0, d_phi, 1.0), 0.0)
        xu, xv = a2 * x / (t + a2), b2 * y / (t + b2)
        scale = (1.0 - 1e-12) / np.sqrt((xu / a) ** 2 + (xv / b) ** 2)
        qu[outside], qv[outside] = xu * scale, xv * scale
    return qu, qv
