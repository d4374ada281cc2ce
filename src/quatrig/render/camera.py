"""An orbit camera: a target point, a distance, yaw and pitch; Y up.

The matrices follow OpenGL conventions (column vectors, right-handed view
space looking down -Z, clip depth in [-1, 1]).  They are returned row-major as
numpy arrays; transpose them (or write them with ``.T``) when uploading to GLSL.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Camera", "look_at", "perspective"]


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) view matrix that puts ``eye`` at the origin looking at ``target``.

    Examples
    --------
    >>> v = look_at([0, 0, 5], [0, 0, 0])
    >>> (v @ [0, 0, 0, 1])[:3]
    array([ 0.,  0., -5.])
    """
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:  # looking straight up or down: any side vector will do
        s = np.cross(f, (0.0, 0.0, 1.0))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL projection; ``fov_y`` vertical field of view in radians.

    Examples
    --------
    >>> p = perspective(np.pi / 2, 1.0, 1.0, 10.0)
    >>> w = p @ [0, 0, -1, 1]
    >>> float(w[2] / w[3])   # the near plane maps to depth -1
    -1.0
    """
    f = 1.0 / np.tan(fov_y / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


@dataclass
class Camera:
    """Orbit camera around ``target``.

    Parameters
    ----------
    target : (3,) array_like
        Point looked at, world units.
    distance : float
        Eye distance from the target.
    yaw, pitch : float
        Radians.  ``yaw=0, pitch=0`` looks from +Z towards -Z (at a figure's face
        when it faces +Z); positive pitch looks down from above.
    fov : float
        Vertical field of view, radians.

    Examples
    --------
    >>> cam = Camera(target=(0, 1, 0), distance=4.0, yaw=0.0, pitch=0.0)
    >>> cam.eye
    array([0., 1., 4.])
    >>> cam.project([[0, 1, 0], [0, 2, 0]], 640, 480).round(1)   # pixel x, y (y down)
    array([[320. , 240. ],
           [320. ,  49.7]])
    """

    target: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    distance: float = 4.0
    yaw: float = 0.45
    pitch: float = 0.18
    fov: float = np.radians(35.0)
    near: float | None = None
    far: float | None = None

    def __post_init__(self) -> None:
        self.target = np.asarray(self.target, dtype=np.float64).copy()

    @property
    def eye(self) -> np.ndarray:
        """(3,) eye position in world space."""
        cp = np.cos(self.pitch)
        d = np.array([np.sin(self.yaw) * cp, np.sin(self.pitch), np.cos(self.yaw) * cp])
        return self.target + self.distance * d

    def view(self) -> np.ndarray:
        """(4, 4) world → view matrix."""
        return look_at(self.eye, self.target)

    def projection(self, aspect: float) -> np.ndarray:
        """(4, 4) view → clip matrix for a width/height ``aspect``."""
        near = self.near if self.near is not None else max(self.distance * 0.01, 1e-4)
        far = self.far if self.far is not None else self.distance * 50.0
        return perspective(self.fov, aspect, near, far)

    def view_projection(self, aspect: float) -> np.ndarray:
        """(4, 4) world → clip matrix."""
        return self.projection(aspect) @ self.view()

    def project(self, points, width: int, height: int) -> np.ndarray:
        """Pixel coordinates (..., 2) of world ``points`` (..., 3): x right, y down, origin top-left."""
        p = np.asarray(points, dtype=np.float64)
        h = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
        c = h @ self.view_projection(width / height).T
        ndc = c[..., :2] / c[..., 3:4]
        return np.stack([(ndc[..., 0] + 1) * 0.5 * width, (1 - ndc[..., 1]) * 0.5 * height], axis=-1)

    #: Padding :meth:`frame` adds around the box of joint centres, as a fraction of its largest side: the
    #: joint spheres (radius 1.6 % of the figure size, 2.2 % at the root) and bones (up to 2.8 % thick) reach
    #: past the centres, and a raised hand should not touch the picture's edge.
    FRAME_PAD = 0.03

    def frame(self, points, aspect: float, margin: float = 1.1, pad: float | None = None) -> Camera:
        """Aim at the bounding box of ``points`` (..., 3) and back off until all of it is in view.

        Keeps yaw, pitch and fov; grows the box by ``pad`` world units on every side (default
        :data:`FRAME_PAD` × its largest side, for the joint spheres and bone thickness around the joint
        centres; 0 with ``margin=1``, which asks for the bare box exactly), sets ``target`` to its centre and
        ``distance`` to the smallest one at which its 8 corners project inside the view shrunk by ``margin``
        (for a corner at (x, y, z) in the camera basis: d >= z + |x| / tan(fov_x/2), z + |y| / tan(fov_y/2)).
        Returns ``self``.

        Examples
        --------
        >>> cam = Camera(yaw=0.0, pitch=0.0).frame([[0, 0, 0], [0, 2, 0]], 1.0, margin=1.02)
        >>> px = cam.project([[0, 0, 0], [0, 2, 0]], 100, 100)[:, 1]   # bottom and top, pixel rows
        >>> bool(px.min() > 2 and px.max() < 98)                         # clear of the edges
        True
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) == 0:
            return self
        lo, hi = p.min(axis=0), p.max(axis=0)
        if pad is None:
            pad = self.FRAME_PAD * float(np.max(hi - lo)) if margin > 1.0 else 0.0
        grow = float(pad)
        lo, hi = lo - grow, hi + grow
        self.target = (lo + hi) / 2.0
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        self.distance = 1.0
        v = self.view()
        rel = corners - self.target
        right, up, back = rel @ v[0, :3], rel @ v[1, :3], rel @ v[2, :3]
        ty = np.tan(self.fov / 2.0) / margin
        tx = ty * aspect
        need = np.maximum(back + np.abs(right) / tx, back + np.abs(up) / ty)
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
        self.distance = float(max(need.max(), radius * 1.05, 1e-3))
        return self

    def state(self) -> tuple:
        """Everything that decides the picture, as a hashable tuple (for caches)."""
        return (*(float(x) for x in self.target), float(self.distance), float(self.yaw), float(self.pitch),
                float(self.fov), self.near, self.far)  # fmt: skip

    def orbit(self, d_yaw: float, d_pitch: float) -> None:
        """Turn around the target (radians); pitch stays within ±89°."""
        self.yaw += d_yaw
        self.pitch = float(np.clip(self.pitch + d_pitch, -np.radians(89), np.radians(89)))

    def view_height(self) -> float:
        """World height the view spans at the target: 2 d tan(fov / 2) (divide by pixels for a pixel's size)."""
        return 2.0 * self.distance * float(np.tan(self.fov / 2.0))

    def pan(self, dx: float, dy: float) -> None:
        """Move the target in the view plane by fractions of the view height."""
        v = self.view()
        right, up = v[0, :3], v[1, :3]
        self.target = self.target + self.view_height() * (-dx * right + dy * up)

    def zoom(self, factor: float) -> None:
        """Multiply the distance by ``factor`` (< 1 moves closer)."""
        self.distance = float(np.clip(self.distance * factor, 1e-3, 1e6))

    def copy(self) -> Camera:
        return Camera(self.target.copy(), self.distance, self.yaw, self.pitch, self.fov, self.near, self.far)
