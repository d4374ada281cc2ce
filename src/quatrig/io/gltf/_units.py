"""Which scale turns a figure's units into metres (glTF's unit)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["UNITS", "ScaleChoice", "infer_scale", "figure_size"]

#: Units a motion file is commonly written in, and metres per unit.
UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "cmu": 0.0254 / 0.45,  # CMU mocap ASF/BVH unit: 1/0.45 inch
}

#: Rest figures this size (largest extent, in file units) are taken to be in metres already.
METRES_RANGE = (0.25, 4.0)
#: The size a human figure is assumed to have, in metres.
TYPICAL_SIZE = 1.7


class ScaleChoice(NamedTuple):
    """A chosen scale: metres per file unit, the unit's name and why."""

    scale: float
    unit: str
    reason: str


def figure_size(skeleton) -> float:
    """Largest extent (max over x, y, z of max − min) of the rest-pose joint positions."""
    world = skeleton.fk().positions
    if len(world) < 2:
        return 0.0
    return float(np.max(np.ptp(world, axis=0)))


def infer_scale(skeleton) -> ScaleChoice:
    """Metres per unit for a figure, guessed from its rest-pose size.

    A figure whose largest rest extent H is within 0.25 … 4 units is taken to be in
    metres (scale 1).  Otherwise the unit among cm, mm, inch and the CMU unit
    (0.0254/0.45 m) that brings H closest to 1.7 m (on a log scale) is chosen.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    ScaleChoice
        ``scale`` (metres per unit), ``unit`` ('m', 'cm', 'mm', 'in', 'cmu') and ``reason``.

    Examples
    --------
    >>> from quatrig import Skeleton
    >>> infer_scale(Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 170, 0]])).unit
    'cm'
    >>> infer_scale(Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1.7, 0]])).scale
    1.0
    """
    size = figure_size(skeleton)
    if size <= 0 or not math.isfinite(size):
        return ScaleChoice(1.0, "m", "the figure has no extent; kept as is (metres)")
    if METRES_RANGE[0] <= size <= METRES_RANGE[1]:
        return ScaleChoice(1.0, "m", f"figure is {size:.3g} units tall; taken as metres")
    best = min((u for u in UNITS if u != "m"), key=lambda u: abs(math.log(size * UNITS[u] / TYPICAL_SIZE)))
    s = UNITS[best]
    return ScaleChoice(s, best, f"figure is {size:.4g} units tall; taken as {best} ({size * s:.3g} m)")
