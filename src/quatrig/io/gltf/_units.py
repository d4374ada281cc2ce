"""Which scale turns a figure's units into metres (glTF's unit)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["UNITS", "ScaleChoice", "FigureSize", "infer_scale", "figure_size"]

#: Units a motion file is commonly written in, and metres per unit.
UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "cmu": 0.0254 / 0.45,  # CMU mocap ASF/BVH unit: 1/0.45 inch
}

#: Figures this high (in file units) are taken to be in metres already.
METRES_RANGE = (0.25, 4.0)
#: The height a human figure is assumed to have, in metres.
TYPICAL_SIZE = 1.7
#: A figure whose vertical extent is below this fraction of its largest extent is not upright.
UPRIGHT_FRACTION = 0.25
#: Frames sampled to measure a clip's figure.
SAMPLED_FRAMES = 16


class ScaleChoice(NamedTuple):
    """A chosen scale: metres per file unit, the unit's name, why, and the measured figure size (file units)."""

    scale: float
    unit: str
    reason: str
    height: float = 0.0


class FigureSize(NamedTuple):
    """How big a figure is, in its file's units.

    ``height`` is the vertical (Y) extent of the body joints, or their largest extent when
    the figure is not upright (``upright`` False); ``locators`` names the root joints left out.
    """

    height: float
    upright: bool
    locators: tuple[str, ...]


def figure_size(figure) -> FigureSize:
    """The size of a skeleton (rest pose) or clip (rest pose and sampled frames), in its units.

    The body joints are every joint but locator roots (:func:`quatrig.mesh.locator_joints`:
    a root on the floor carrying the hips, such as Bandai-Namco's ``joint_Root``).  Their
    vertical extent (Y up, max − min) is measured in the rest pose and, for a clip, at
    16 frames spread over it; H = max(rest extent, median of the frames' extents), so a
    figure whose rest pose lies flat (Bandai's bones all along X) is measured standing.
    When H is below 1/4 of the largest extent (x, y or z) the figure is not upright and
    its largest extent is used instead.

    Parameters
    ----------
    figure : Skeleton or Clip

    Returns
    -------
    FigureSize
        ``height`` (file units), ``upright`` and the ``locators`` left out.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> size = figure_size(humanoid())  # T-pose: 1.71 high, 1.78 across the arms
    >>> round(size.height, 2), size.upright
    (1.71, True)
    """
    from ...mesh.figure import locator_joints

    skeleton = getattr(figure, "skeleton", figure)
    locators = locator_joints(skeleton)
    body = np.array([j for j in range(len(skeleton)) if j not in set(locators)], dtype=np.int64)
    names = tuple(skeleton.names[j] for j in locators)
    if len(body) < 2:
        return FigureSize(0.0, True, names)
    poses = [skeleton.fk().positions[body]]
    if skeleton is not figure and hasattr(figure, "fk"):
        times = np.linspace(figure.start, figure.end, SAMPLED_FRAMES)
        poses.append(figure.fk(times).positions[:, body])
    rest = poses[0]
    vertical = float(np.ptp(rest[:, 1]))
    largest = float(np.ptp(rest, axis=0).max())
    if len(poses) > 1:
        frames = poses[1]
        vertical = max(vertical, float(np.median(np.ptp(frames[..., 1], axis=1))))
        largest = max(largest, float(np.median(np.ptp(frames, axis=1).max(axis=1))))
    if vertical >= UPRIGHT_FRACTION * largest:
        return FigureSize(vertical, True, names)
    return FigureSize(largest, False, names)


def infer_scale(figure) -> ScaleChoice:
    """Metres per unit for a figure, guessed from its height (see :func:`figure_size`).

    A figure whose height H is within 0.25 … 4 units is taken to be in metres (scale 1).
    Otherwise the unit among cm, mm, inch and the CMU unit (0.0254/0.45 m) that brings H
    closest to 1.7 m (on a log scale) is chosen: |log(H · unit / 1.7 m)| minimal.

    Parameters
    ----------
    figure : Skeleton or Clip
        A clip is measured in its frames too (better for files whose rest pose is not standing).

    Returns
    -------
    ScaleChoice
        ``scale`` (metres per unit), ``unit`` ('m', 'cm', 'mm', 'in', 'cmu'), ``reason``
        and ``height`` (H in file units).

    Examples
    --------
    >>> from quatrig import Skeleton
    >>> infer_scale(Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 170, 0]])).unit
    'cm'
    >>> infer_scale(Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1.7, 0]])).scale
    1.0
    """
    size = figure_size(figure)
    h = size.height
    if h <= 0 or not math.isfinite(h):
        return ScaleChoice(1.0, "m", "the figure has no extent; kept as is (metres)", 0.0)
    what = "high" if size.upright else "across (largest extent; the figure is not upright)"
    without = f", without the locator root {', '.join(size.locators)}" if size.locators else ""
    measured = f"figure is {h:.4g} units {what}{without}"
    if METRES_RANGE[0] <= h <= METRES_RANGE[1]:
        return ScaleChoice(1.0, "m", f"{measured}; taken as metres", h)
    best = min((u for u in UNITS if u != "m"), key=lambda u: abs(math.log(h * UNITS[u] / TYPICAL_SIZE)))
    s = UNITS[best]
    return ScaleChoice(s, best, f"{measured}; taken as {best} ({h * s:.3g} m)", h)
