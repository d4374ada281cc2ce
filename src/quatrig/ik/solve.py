"""``solve``: iterative IK (FABRIK or CCD) for one or several effectors, vectorized over frames."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError
from . import _chains, _kernels, ccd, fabrik
from . import _math as m
from ._kernels import fabrik_chain
from ._pose import check_points, check_pose, resolve_limits

__all__ = ["solve", "IKResult"]

_PATIENCE = 4  # limited FABRIK stops after this many iterations without a new best error...
_PROGRESS = 0.1  # ...by this fraction below the last such best (creeping progress hands over to the CCD finish)


@dataclass(frozen=True)
class IKResult:
    """What :func:`solve` returns.

    Attributes
    ----------
    rotations : (..., J, 4) ndarray — new local rotations (joints outside the chains unchanged)
    error : (..., K) ndarray — distance of each effector from its target (skeleton units)
    iterations : (...) int ndarray — iterations used per pose
    converged : (...) bool ndarray — every effector within ``tolerance``
    targets : tuple of str — the effectors, in the order of ``error``'s last axis
    tolerance : float
    """

    rotations: np.ndarray
    error: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    targets: tuple[str, ...]
    tolerance: float

    def __repr__(self) -> str:
        n = self.converged.size
        return (f"IKResult({n} poses, {int(self.converged.sum())} converged, max error {float(self.error.max()):.3g}, "
                f"median iterations {float(np.median(self.iterations)):g})")  # fmt: skip


def _split_target(name, value):
    """(position, rotation or None) of one target spec."""
    if isinstance(value, Mapping):
        extra = set(value) - {"position", "rotation"}
        if extra or "position" not in value:
            raise QuatrigError(f"solve: target {name!r} as a mapping needs 'position' (and optionally 'rotation')")
        return value["position"], value.get("rotation")
    if isinstance(value, tuple) and len(value) == 2:
        return value
    return value, None


def solve(
    skeleton,
    rotations,
    targets: Mapping,
    *,
    method: str = "fabrik",
    limits=None,
    root=None,
    tolerance: float | None = None,
    max_iterations: int = 64,
    translations=None,
    fallback: str | None = "ccd",
) -> IKResult:
    """Move effectors onto world targets by turning the joints between them and a base (FABRIK or CCD).

    Parameters
    ----------
    skeleton : Skeleton
    rotations : (..., J, 4) array_like, (w, x, y, z) — the starting local rotations (or a Pose)
    targets : mapping joint name → (..., 3) world position
        Or → ``(position, rotation)`` / ``{"position": ..., "rotation": ...}`` to also set the effector's
        world orientation (w, x, y, z) after solving.  Broadcast against the poses.
    method : {'fabrik', 'ccd'}
    limits : Limits, False or None
        Enforced inside every iteration.  None uses ``skeleton.limits``; False none.
    root : str or int, optional
        The base joint: its position stays, its rotation and those of every joint on the paths to the
        effectors are solved.  Default: the root of the effectors' tree.
    tolerance : float, optional
        Distance at which an effector counts as arrived; default 1e-4 × the total length of the bones
        solved.
    max_iterations : int
    translations : (..., J, 3) array_like, optional — local translations (root motion), as fk takes.
    fallback : {'ccd', None}
        With limits, FABRIK poses that stop short of their targets (no better pose for a few iterations)
        are finished by CCD sweeps within the iterations left (``'ccd'``, the default); None leaves them as
        FABRIK left them.

    Returns
    -------
    IKResult

    Notes
    -----
    Limits are enforced inside every FABRIK iteration (constrained FABRIK, Aristidou & Lasenby 2011): in
    the backward pass each limited joint is placed where its limit lets its bone point, relative to its
    parent's current frame (swing clamped to the cone or hinge), and in the forward pass each joint's new
    local rotation (swing and twist) is clamped before its children are placed, so every iterate is a pose
    within the limits.  With limits, progress is not monotone: a pose keeps the best iterate and stops after
    a few iterations without a better one; those that stopped short of the target are then finished by
    CCD sweeps (``fallback='ccd'``), which also respect the limits.  A single chain whose target is out of
    reach is laid straight toward it without limits (bone lengths never change); a target on the base gives
    a defined pose.  Poses stop iterating when they converge or the error stops improving.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> res = solve(sk, None, {"LeftHand": [0.45, 1.2, 0.35]}, root="LeftShoulder")
    >>> bool(res.converged), sk.world_positions(res.rotations)[sk.index("LeftHand")].round(3).tolist()
    (True, [0.45, 1.2, 0.35])
    >>> res = solve(sk, sk.rest_pose((4,)).rotations, {"LeftHand": [[0.45, 1.2, 0.35]] * 4}, root="LeftShoulder")
    >>> res.rotations.shape, res.error.shape
    ((4, 31, 4), (4, 1))
    """
    sk = skeleton
    if method not in ("fabrik", "ccd"):
        raise QuatrigError(f"solve: method must be 'fabrik' or 'ccd', got {method!r}")
    if not isinstance(targets, Mapping) or not targets:
        raise QuatrigError("solve: expected targets as a non-empty mapping of joint name → position")
    if fallback not in ("ccd", None):
        raise QuatrigError(f"solve: fallback must be 'ccd' or None, got {fallback!r}")
    max_iterations = int(max_iterations)
    if max_iterations < 1:
        raise QuatrigError(f"solve: max_iterations must be ≥ 1, got {max_iterations}")
    rot, trans, lead = check_pose(sk, rotations, translations)
    effs, tpos, trot = [], [], []
    for name, value in targets.items():
        j = sk.index(name)
        if j in effs:
            raise QuatrigError(f"solve: joint {sk.names[j]!r} has two targets")
        p, q = _split_target(name, value)
        p = check_points(p, f"target of {sk.names[j]!r}", lead)
        lead = np.broadcast_shapes(lead, p.shape[:-1])
        if q is not None:
            q = m.qnormalize(np.asarray(q, dtype=np.float64))
            if q.shape[-1:] != (4,) or not np.all(np.isfinite(q)):
                raise QuatrigError(f"solve: rotation target of {sk.names[j]!r} must be finite (..., 4)")
            lead = np.broadcast_shapes(lead, q.shape[:-1])
        effs.append(j)
        tpos.append(p)
        trot.append(q)
    lim = resolve_limits(sk, limits)
    cs = _chains.build(sk, root, effs)

    # flatten the poses to N rows
    n = math.prod(lead)
    rot_n = np.broadcast_to(rot, lead + rot.shape[-2:]).reshape(n, len(sk), 4)
    trans_b = sk.offsets if trans is None else trans
    trans_n = np.broadcast_to(trans_b, lead + (len(sk), 3)).reshape(n, len(sk), 3)
    tg = np.stack([np.broadcast_to(p, lead + (3,)).reshape(n, 3) for p in tpos], axis=1)
    js = cs.joints
    base = js[0]
    offs = np.broadcast_to(sk.offsets[js], (n, cs.n, 3)) if trans is None else trans_n[:, js]
    # the output, with the solved joints' rotations as a view into it when they are contiguous (a chain)
    out = np.empty((n, len(sk), 4))
    out[...] = rot_n
    contiguous = int(js[-1] - js[0]) + 1 == len(js)
    local = out[:, js[0] : js[-1] + 1] if contiguous else out[:, js].copy()
    lengths = m.norm(offs[:1]) if trans is None else m.norm(offs)
    if tolerance is None:
        tolerance = 1e-4 * float(np.max(np.sum(lengths[:, 1:], axis=1)) if n else 0.0)
        tolerance = tolerance if tolerance > 0 else 1e-12
    tolerance = float(tolerance)
    lim_mask = np.zeros(cs.n, dtype=bool) if lim is None else (lim.kind[js] != 0)
    iters = np.zeros(n, dtype=np.int64)
    fast = method == "fabrik" and cs.single and not lim_mask[:-1].any()
    fused = fast and all(q is None for q in trot) and _kernels.use_numba(n)
    if sk.parents[base] < 0:  # the base is a root: no FK needed for its frame
        base_pos = trans_n[:, base]
        base_pw = np.broadcast_to(m.IDENTITY, (n, 4))
    else:
        world_rot, world_pos = sk.fk(rot_n, trans_n)
        base_pos = world_pos[:, base]
        base_pw = _chains.parent_world(sk, world_rot, base)
    if fused:
        pos_s = np.empty((n, cs.n, 3))  # the kernel's output
        _kernels.fabrik_chain_rotations(local, offs, base_pos, base_pw, tg[:, 0], tolerance, max_iterations,
                                        iters, pos_s)  # fmt: skip
        wr_s = None
    else:
        wr_s, pos_s = fabrik.chain_fk(cs, local, offs, base_pos, base_pw)
    if fused:
        pass
    elif fast:
        lengths = np.broadcast_to(lengths, (n, cs.n))
        fabrik_chain(pos_s, np.ascontiguousarray(tg[:, 0]), np.ascontiguousarray(lengths[:, 1:]),
                     np.ascontiguousarray(base_pos), tolerance, max_iterations, iters)  # fmt: skip
        wr_s, pos_s = fabrik.forward_pass(cs, pos_s, local, offs, base_pos, base_pw, lim, lim_mask)
    elif method == "fabrik":
        wr_s, pos_s, iters = _iterate_fabrik(cs, local, wr_s, offs, base_pos, base_pw, pos_s, tg, lim, lim_mask,
                                             tolerance, max_iterations)  # fmt: skip
        # limited FABRIK that stopped short of the target: finish with CCD sweeps (the documented fallback)
        err = np.max(m.norm(pos_s[:, cs.effectors] - tg), axis=1)
        rest_iter = max_iterations - iters
        redo = np.flatnonzero((err > tolerance) & (rest_iter > 0))
        if fallback == "ccd" and lim_mask.any() and len(redo):
            loc = local[redo]
            w, p, it = _iterate_ccd(cs, loc, wr_s[redo], pos_s[redo], base_pw[redo], tg[redo], lim, lim_mask,
                                    tolerance, rest_iter[redo])  # fmt: skip
            local[redo], wr_s[redo], pos_s[redo] = loc, w, p
            iters[redo] += it
    elif cs.single and not lim_mask[:-1].any() and all(q is None for q in trot) and _kernels.use_numba(n):
        iters = np.zeros(n, dtype=np.int64)
        _kernels.ccd_chain_rotations(local, offs, base_pos, base_pw, tg[:, 0], tolerance, max_iterations, iters,
                                     pos_s, wr_s)  # fmt: skip
    else:
        wr_s, pos_s, iters = _iterate_ccd(cs, local, wr_s, pos_s, base_pw, tg, lim, lim_mask, tolerance,
                                          max_iterations)  # fmt: skip

    if not contiguous:
        out[:, js] = local
    # effector orientations
    for k, q in enumerate(trot):
        if q is None:
            continue
        j = effs[k]
        i = cs.effectors[k]
        p = cs.parent[i]
        pw = base_pw if p < 0 else wr_s[:, p]
        qn = np.broadcast_to(q, lead + (4,)).reshape(n, 4)
        li = m.qnormalize(m.qmul(m.qconj(pw), qn))
        if lim is not None and lim.kind[j] != 0:
            li = lim.clamp_joints(li[:, None, :], np.array([j]))[:, 0]
        out[:, j] = li
    err = m.norm(pos_s[:, cs.effectors] - tg)
    converged = np.all(err <= tolerance, axis=1)
    return IKResult(
        rotations=out.reshape(lead + (len(sk), 4)),
        error=err.reshape(lead + (len(effs),)),
        iterations=iters.reshape(lead),
        converged=converged.reshape(lead),
        targets=tuple(sk.names[j] for j in effs),
        tolerance=tolerance,
    )


def _iterate_fabrik(cs, local, world, offs, base_pos, base_pw, pos, tg, lim, lim_mask, tol, max_iter):
    n = len(pos)
    iters = np.zeros(n, dtype=np.int64)
    err = np.max(m.norm(pos[:, cs.effectors] - tg), axis=1)
    act = np.flatnonzero(err > tol)
    limited = bool(lim_mask.any())
    straighten = cs.single and not limited  # with limits, out-of-reach targets pull the chain as far as allowed
    if straighten:
        total = np.sum(m.norm(offs)[:, 1:], axis=1)
        far = m.norm(tg[:, 0] - base_pos) >= total
    if limited:
        best_err, best_local, best_world, best_pos = err.copy(), local.copy(), world.copy(), pos.copy()
        since = np.zeros(n, dtype=np.int64)
        mark = err.copy()
    k = 0
    while len(act) and k < max_iter:
        lim_args = (world[act], base_pw[act], lim, lim_mask) if limited else None
        want = fabrik.backward_pass(cs, pos[act], offs[act], tg[act], lim_args)
        if straighten:
            f = far[act]
            if np.any(f):
                want[f] = fabrik.straight(cs, base_pos[act][f], offs[act][f], tg[act][f, 0])
        loc = local[act]
        w, p = fabrik.forward_pass(cs, want, loc, offs[act], base_pos[act], base_pw[act], lim, lim_mask)
        k += 1
        new_err = np.max(m.norm(p[:, cs.effectors] - tg[act]), axis=1)
        local[act], world[act], pos[act] = loc, w, p
        iters[act] = k
        if limited:  # progress is not monotone: go on from each new pose, remember the best, stop after
            better = new_err < best_err[act]  # _PATIENCE iterations without a new best by _PROGRESS or more
            sel = act[better]
            best_err[sel], best_local[sel] = new_err[better], loc[better]
            best_world[sel], best_pos[sel] = w[better], p[better]
            gain = new_err < (1.0 - _PROGRESS) * mark[act]
            mark[act[gain]] = new_err[gain]
            since[act] = np.where(gain, 0, since[act] + 1)
            stalled = since[act] >= _PATIENCE
        else:
            stalled = (err[act] - new_err) <= 1e-6 * tol
        err[act] = new_err
        keep = (new_err > tol) & ~stalled
        if straighten:
            keep &= ~far[act]
        act = act[keep]
    if limited:
        local[...], world[...], pos[...] = best_local, best_world, best_pos
    return world, pos, iters


def _iterate_ccd(cs, local, world, pos, base_pw, tg, lim, lim_mask, tol, max_iter):
    n = len(pos)
    iters = np.zeros(n, dtype=np.int64)
    subtree = []
    for i in range(cs.n):
        inside = np.zeros(cs.n, dtype=bool)
        inside[i] = True
        for c in range(i + 1, cs.n):
            if cs.parent[c] >= 0 and inside[cs.parent[c]]:
                inside[c] = True
        inside[i] = False
        subtree.append(np.flatnonzero(inside))
    err = np.max(m.norm(pos[:, cs.effectors] - tg), axis=1)
    budget = np.broadcast_to(np.asarray(max_iter, dtype=np.int64), (n,))  # per pose (the fallback's rest)
    act = np.flatnonzero((err > tol) & (budget > 0))
    k = 0
    while len(act):
        loc, w, p = local[act], world[act], pos[act]
        ccd.sweep(cs, loc, w, p, tg[act], base_pw[act], lim, lim_mask, subtree)
        local[act], world[act], pos[act] = loc, w, p
        k += 1
        iters[act] = k
        new_err = np.max(m.norm(p[:, cs.effectors] - tg[act]), axis=1)
        stalled = (err[act] - new_err) <= 1e-6 * tol
        err[act] = new_err
        act = act[(new_err > tol) & ~stalled & (budget[act] > k)]
    return world, pos, iters
