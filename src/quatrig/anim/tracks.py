"""Keyframe tracks: times and values of one joint's rotation or translation."""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from .interpolants import Interpolant, get_interpolant

__all__ = ["Track"]


class Track:
    """Keys of one channel of one joint.

    Parameters
    ----------
    times : (K,) array_like
        Strictly increasing key times in seconds (need not start at 0).
    values : (K, C) array_like
        C = 4 for rotations, (w, x, y, z) unit quaternions (normalized and made
        sign-continuous here); C = 3 for translations.
    interpolation : str or Interpolant
        'step', 'linear' or 'cubic'.
    tangents : (K, 2, C) array_like, optional
        In- and out-tangents per key (glTF CUBICSPLINE), in value units per second.

    Examples
    --------
    >>> tr = Track([0, 1], [[0, 0, 0], [2, 0, 0]])
    >>> tr.sample([0.25, 5.0])
    array([[0.5, 0. , 0. ],
           [2. , 0. , 0. ]])
    """

    __slots__ = ("times", "values", "interpolation", "tangents", "_prepared")

    def __init__(self, times, values, interpolation="linear", tangents=None) -> None:
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] not in (3, 4):
            raise QuatrigError(f"expected track values of shape (K, 3) or (K, 4), got {values.shape}")
        if len(times) != len(values):
            raise QuatrigError(f"track has {len(times)} times but {len(values)} values")
        if len(times) == 0:
            raise QuatrigError("a track needs at least one key")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise QuatrigError("track times and values must be finite (no NaN or infinity)")
        if np.any(np.diff(times) <= 0):
            k = int(np.flatnonzero(np.diff(times) <= 0)[0])
            raise QuatrigError(
                f"track times must increase strictly; key {k + 1} ({times[k + 1]}) ≤ key {k} ({times[k]})"
            )
        if values.shape[1] == 4:
            n = np.linalg.norm(values, axis=1)
            if np.any(n == 0):
                raise QuatrigError("rotation track contains a zero quaternion")
            values = values / n[:, None]
        if tangents is not None:
            tangents = np.asarray(tangents, dtype=np.float64)
            if tangents.shape != (len(times), 2, values.shape[1]):
                raise QuatrigError(
                    f"expected tangents of shape ({len(times)}, 2, {values.shape[1]}), got {tangents.shape}"
                )
        if values.shape[1] == 4 and tangents is None:
            from ..quat.interp import unroll

            values = unroll(values)
        self.times = times
        self.values = values
        self.interpolation: Interpolant = get_interpolant(interpolation)
        self.tangents = tangents
        self._prepared = None  # (interpolant data,) computed on first sample: keys are immutable
        for a in (self.times, self.values, self.tangents):
            if a is not None:
                a.flags.writeable = False

    @property
    def is_rotation(self) -> bool:
        return self.values.shape[1] == 4

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def __len__(self) -> int:
        return len(self.times)

    def sample(self, t) -> np.ndarray:
        """Values at times ``t``; outside the keys, the end keys hold.

        Parameters
        ----------
        t : float or (...) array_like
            Seconds.

        Returns
        -------
        (..., C) ndarray
            C = 4 (w, x, y, z) for rotation tracks, 3 for translations.

        Examples
        --------
        >>> tr = Track([0, 1, 2], [[0, 0, 0], [1, 0, 0], [1, 2, 0]])
        >>> tr.sample([[0.5, 1.5], [2.0, -1.0]])
        array([[[0.5, 0. , 0. ],
                [1. , 1. , 0. ]],
        <BLANKLINE>
               [[1. , 2. , 0. ],
                [0. , 0. , 0. ]]])
        """
        t = np.asarray(t, dtype=np.float64)
        interp = self.interpolation
        if type(interp).prepare is Interpolant.prepare:
            return interp.evaluate(self.times, self.values, t, self.is_rotation, self.tangents)
        return interp.evaluate(self.times, self.values, t, self.is_rotation, self.tangents, prepared=self.prepared())

    def prepared(self):
        """The interpolant's per-track data (:meth:`Interpolant.prepare`), computed once and cached."""
        if self._prepared is None:
            self._prepared = (self.interpolation.prepare(self.times, self.values, self.is_rotation, self.tangents),)
        return self._prepared[0]

    def __repr__(self) -> str:
        kind = "rotation" if self.is_rotation else "translation"
        return f"Track({kind}, {len(self)} keys, {self.start:g}..{self.end:g} s, {self.interpolation.name})"
