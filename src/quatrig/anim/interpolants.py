"""Interpolants: small strategy classes that evaluate a keyframe track at times.

Each takes key times (K,), values (K, C) (C = 4: rotations (w, x, y, z); C = 3:
vectors), optional tangents, and query times (T,), and returns (T, C).
Queries outside the keys clamp to the first/last key.  Vectorized: one
``searchsorted`` over all times, no loop over times or keys.
"""

from __future__ import annotations

import numpy as np

from ..quat.interp import _slerp_unit

__all__ = ["Interpolant", "Step", "Linear", "get_interpolant", "INTERPOLANTS"]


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
    """Base strategy: ``evaluate(times, values, t, rotation, tangents)`` → (T, C)."""

    name = "base"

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


class Linear(Interpolant):
    """Linear interpolation: slerp on the shortest arc for rotations, lerp for vectors (glTF LINEAR)."""

    name = "linear"

    def evaluate(self, times, values, t, rotation: bool, tangents=None) -> np.ndarray:
        i, u = locate(times, t)
        if len(times) < 2:
            return values[i]
        a, b = values[i], values[i + 1]
        if rotation:
            return _slerp_unit(a, b, u)
        return a + (b - a) * u[..., None]


#: name → interpolant class; :mod:`quatrig.anim` adds 'cubic'.
INTERPOLANTS: dict[str, type[Interpolant]] = {"step": Step, "linear": Linear}


def get_interpolant(spec) -> Interpolant:
    """An interpolant instance from a name ('step', 'linear', 'cubic', …) or an instance."""
    if isinstance(spec, Interpolant):
        return spec
    if isinstance(spec, str) and spec.lower() in INTERPOLANTS:
        return INTERPOLANTS[spec.lower()]()
    from ..errors import QuatrigError

    raise QuatrigError(f"unknown interpolation {spec!r}; expected one of {sorted(INTERPOLANTS)}")
