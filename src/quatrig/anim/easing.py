"""Easing curves: maps of [0, 1] onto [0, 1] with e(0) = 0 and e(1) = 1.

Names (:data:`EASINGS`; '-' or '_' alike): ``linear``, ``smoothstep`` (3u² - 2u³),
``smootherstep`` (6u⁵ - 15u⁴ + 10u³), ``ease-in-quad`` (u²), ``ease-out-quad``,
``ease-in-out-quad``, the same for ``cubic`` and ``sine``, and ``ease-in`` /
``ease-out`` / ``ease-in-out`` as short names of the cubic ones.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import QuatrigError

__all__ = ["EASINGS", "get_easing", "ease"]


def _linear(u):
    return u


def _smoothstep(u):
    return u * u * (3 - 2 * u)


def _smootherstep(u):
    return u * u * u * (u * (6 * u - 15) + 10)


def _in_quad(u):
    return u * u


def _out_quad(u):
    return 1 - (1 - u) ** 2


def _in_out_quad(u):
    return np.where(u < 0.5, 2 * u * u, 1 - 2 * (1 - u) ** 2)


def _in_cubic(u):
    return u**3


def _out_cubic(u):
    return 1 - (1 - u) ** 3


def _in_out_cubic(u):
    return np.where(u < 0.5, 4 * u**3, 1 - 4 * (1 - u) ** 3)


def _in_sine(u):
    return 1 - np.cos(0.5 * np.pi * u)


def _out_sine(u):
    return np.sin(0.5 * np.pi * u)


def _in_out_sine(u):
    return 0.5 - 0.5 * np.cos(np.pi * u)


#: name → easing function of u in [0, 1] (vectorized).
EASINGS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "linear": _linear,
    "smoothstep": _smoothstep,
    "smootherstep": _smootherstep,
    "ease-in-quad": _in_quad,
    "ease-out-quad": _out_quad,
    "ease-in-out-quad": _in_out_quad,
    "ease-in-cubic": _in_cubic,
    "ease-out-cubic": _out_cubic,
    "ease-in-out-cubic": _in_out_cubic,
    "ease-in-sine": _in_sine,
    "ease-out-sine": _out_sine,
    "ease-in-out-sine": _in_out_sine,
    "ease-in": _in_cubic,
    "ease-out": _out_cubic,
    "ease-in-out": _in_out_cubic,
}


def get_easing(spec) -> Callable[[np.ndarray], np.ndarray]:
    """The easing function for a name in :data:`EASINGS` (or a callable, returned as is)."""
    if callable(spec):
        return spec
    if isinstance(spec, str):
        key = spec.strip().lower().replace("_", "-")
        if key in EASINGS:
            return EASINGS[key]
    raise QuatrigError(f"unknown easing {spec!r}; expected one of {', '.join(EASINGS)}")


def ease(name, u) -> np.ndarray:
    """Easing ``name`` at fractions ``u`` (clipped to [0, 1]).

    Examples
    --------
    >>> ease("smoothstep", [0, 0.25, 0.5, 1])
    array([0.     , 0.15625, 0.5    , 1.     ])
    >>> float(ease("ease-in-quad", 0.5))
    0.25
    """
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return np.asarray(get_easing(name)(u), dtype=np.float64)
