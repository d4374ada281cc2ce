"""Per-clip features of a dataset: what each one is, its shape, and how it is computed from a clip.

Every feature is computed from one :class:`~quatrig.anim.FrameClip` (after the optional resampling and
retargeting) and has ``F`` rows, one per frame, so all of a clip's features share its frame index.
numpy only; one forward kinematics pass per clip is shared by the world-space features.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError

__all__ = ["FEATURES", "DEFAULT_FEATURES", "Feature", "check_features", "compute", "rot6d", "root_trajectory"]


@dataclass(frozen=True)
class Feature:
    """One feature: its name, the size of its last axis (None: no joint axis) and what it holds."""

    name: str
    width: int
    per_joint: bool
    kind: str  # "float" or "bool"
    doc: str


#: Every feature :func:`quatrig.dataset.build` computes, by name.
FEATURES: dict[str, Feature] = {
    f.name: f
    for f in (
        Feature("local_rotations", 4, True, "float",
                "(F, J, 4) local joint rotations (w, x, y, z), sign-continuous over frames"),
        Feature("world_positions", 3, True, "float",
                "(F, J, 3) world joint positions (forward kinematics), clip units"),
        Feature("world_rotations", 4, True, "float", "(F, J, 4) world joint rotations (w, x, y, z)"),
        Feature("rot6d", 6, True, "float",
                "(F, J, 6) local rotations as the first two columns of the rotation matrix (Zhou et al. 2019)"),
        Feature("root", 4, False, "float",
                "(F, 4) root on the ground: x, z, height y, heading (radians about +Y, unwrapped)"),
        Feature("velocities", 3, True, "float", "(F, J, 3) world joint velocities, clip units per second"),
        Feature("contacts", 0, False, "bool", "(F, K) foot contacts of quatrig.anim.foot_joints (K joints)"),
    )
}  # fmt: skip

#: What :func:`~quatrig.dataset.build` stores when ``features`` is not given.
DEFAULT_FEATURES = ("local_rotations", "world_positions")


def check_features(features) -> tuple[str, ...]:
    """Feature names as a tuple in the given order; ``"all"`` is every feature; unknown names raise.

    >>> check_features("world_positions")
    ('world_positions',)
    >>> check_features(["rot6d", "root"])
    ('rot6d', 'root')
    """
    if features is None:
        return DEFAULT_FEATURES
    if isinstance(features, str):
        features = tuple(FEATURES) if features == "all" else tuple(f.strip() for f in features.split(","))
    names = tuple(features)
    if not names:
        raise QuatrigError("features: expected at least one feature name")
    for n in names:
        if n not in FEATURES:
            raise QuatrigError(f"features: unknown feature {n!r}; known: {', '.join(FEATURES)} (or 'all')")
    if len(set(names)) != len(names):
        raise QuatrigError(f"features: {names} names a feature twice")
    return names


def rot6d(q: np.ndarray) -> np.ndarray:
    """6-D rotation representation (Zhou et al. 2019): the first two columns of the rotation matrix.

    For R = ``quat.to_matrix(q)`` (column vectors, v' = R v) the result is
    (R₀₀, R₁₀, R₂₀, R₀₁, R₁₁, R₂₁): column 0 (the rotated x axis) then column 1 (the rotated y axis).
    PyTorch3D's ``matrix_to_rotation_6d`` takes the first two *rows* instead (that is this of the inverse).
    Back to a matrix: Gram–Schmidt on the two columns, the third is their cross product.

    Parameters
    ----------
    q : (..., 4) ndarray, unit quaternions (w, x, y, z)

    Returns
    -------
    (..., 6) ndarray

    Examples
    --------
    >>> rot6d(np.array([1.0, 0, 0, 0])).tolist()
    [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    >>> rot6d(np.array([[np.sqrt(0.5), 0, 0, np.sqrt(0.5)]] * 2)).round(6)[0].tolist()   # 90° about z
    [0.0, 1.0, 0.0, -1.0, 0.0, 0.0]
    """
    w, x, y, z = (q[..., k] for k in range(4))
    out = np.empty(q.shape[:-1] + (6,), dtype=np.float64)
    out[..., 0] = 1.0 - 2.0 * (y * y + z * z)
    out[..., 1] = 2.0 * (x * y + w * z)
    out[..., 2] = 2.0 * (x * z - w * y)
    out[..., 3] = 2.0 * (x * y - w * z)
    out[..., 4] = 1.0 - 2.0 * (x * x + z * z)
    out[..., 5] = 2.0 * (y * z + w * x)
    return out


def root_trajectory(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """The root on the ground: (x, z) under it, its height y, and its heading about +Y.

    heading = atan2(fₓ, f_z) of f = rotate(q, +Z), the root's forward axis: 0 when it faces +Z, π/2 when
    it faces +X (a positive rotation about +Y), unwrapped over frames (continuous, may leave [-π, π]).

    Parameters
    ----------
    position : (F, 3) ndarray, world position of the root joint
    rotation : (F, 4) ndarray, its world rotation (w, x, y, z)

    Returns
    -------
    (F, 4) ndarray: x, z, y, heading (radians)

    Examples
    --------
    >>> q = np.array([[1.0, 0, 0, 0], [np.sqrt(0.5), 0, np.sqrt(0.5), 0]])   # 0° and 90° about +Y
    >>> root_trajectory(np.array([[1.0, 2, 3], [4, 5, 6]]), q).round(6).tolist()
    [[1.0, 3.0, 2.0, 0.0], [4.0, 6.0, 5.0, 1.570796]]
    """
    w, x, y, z = (rotation[..., k] for k in range(4))
    fx = 2.0 * (x * z + w * y)  # rotate(q, (0, 0, 1)), x and z components
    fz = 1.0 - 2.0 * (x * x + y * y)
    heading = np.unwrap(np.arctan2(fx, fz), axis=0)
    return np.stack([position[..., 0], position[..., 2], position[..., 1], heading], axis=-1)


def compute(clip, features: tuple[str, ...]) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """The chosen features of one frame clip, float64 (contacts bool), and the contact joints (or ()).

    Parameters
    ----------
    clip : FrameClip
    features : tuple of str, names from :data:`FEATURES`

    Returns
    -------
    (dict name → ndarray with F rows, tuple of contact joint names)
    """
    out: dict[str, np.ndarray] = {}
    world = None
    if {"world_positions", "world_rotations", "root", "velocities"} & set(features):
        world = clip.fk()
    joints: tuple[str, ...] = ()
    for name in features:
        if name == "local_rotations":
            out[name] = clip.rotations
        elif name == "world_positions":
            out[name] = world.positions
        elif name == "world_rotations":
            out[name] = world.rotations
        elif name == "rot6d":
            out[name] = rot6d(clip.rotations)
        elif name == "root":
            r = clip.skeleton.roots[0]
            out[name] = root_trajectory(world.positions[:, r], world.rotations[:, r])
        elif name == "velocities":
            p = world.positions
            out[name] = np.gradient(p, 1.0 / clip.fps, axis=0) if len(p) > 1 else np.zeros_like(p)
        elif name == "contacts":
            from ..anim.contacts import contacts

            c = contacts(clip)
            joints = tuple(c.joints)
            out[name] = np.ascontiguousarray(c.mask, dtype=bool)
    return out, joints
