"""Playback state — current time, speed, loop, play/pause — kept in the viewer, never in a clip."""

from __future__ import annotations

import numpy as np

__all__ = ["Player", "SPEEDS"]

#: Speed steps for ``[``/``]`` and ``-``/``+``.
SPEEDS = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)


class Player:
    """A play head over ``[start, end]`` seconds advancing by wall-clock time.

    Parameters
    ----------
    start, end : float
        Seconds.
    fps : float
        The clip's frame rate (for frame stepping and the frame counter).
    loop : bool

    Examples
    --------
    >>> p = Player(0.0, 2.0, fps=10)
    >>> p.advance(0.5); round(p.time, 3), p.frame
    (0.5, 5)
    >>> p.faster(); p.advance(1.2); round(p.time, 3)    # 1.5x; loops with period = duration, like Clip.sample
    0.3
    >>> p.step(3); round(p.time, 3), p.playing
    (0.6, False)
    """

    def __init__(self, start: float, end: float, fps: float = 30.0, loop: bool = True) -> None:
        self.start = float(start)
        self.end = float(max(end, start))
        self.fps = float(fps) if fps and fps > 0 else 30.0
        self.loop = loop
        self.time = self.start
        self.speed = 1.0
        self.playing = True

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def frame(self) -> int:
        """Index of the frame shown (at the clip's fps)."""
        return int(np.floor((self.time - self.start) * self.fps + 1e-6))

    @property
    def n_frames(self) -> int:
        return int(np.floor(self.duration * self.fps + 1e-6)) + 1

    def _place(self, t: float) -> None:
        if self.duration <= 0:
            self.time = self.start
        elif self.loop:
            # the loop period is the clip's duration, as in Clip.sample(loop=True) (three.js, glTF)
            self.time = self.start + float(np.mod(t - self.start, self.duration))
        else:
            self.time = float(np.clip(t, self.start, self.end))
            if t >= self.end:
                self.playing = False

    def advance(self, dt: float) -> None:
        """Move on by ``dt`` seconds of wall-clock time (times the speed) when playing."""
        if self.playing:
            self._place(self.time + dt * self.speed)

    def step(self, frames: int) -> None:
        """Pause and move by whole frames (negative: back)."""
        self.playing = False
        f = int(np.clip(self.frame + frames, 0, self.n_frames - 1)) if not self.loop else (self.frame + frames)
        f = f % self.n_frames
        self.time = self.start + f / self.fps

    def seek(self, fraction: float) -> None:
        """Jump to a fraction (0..1) of the clip."""
        self.time = self.start + float(np.clip(fraction, 0.0, 1.0)) * self.duration

    def toggle(self) -> None:
        """Play/pause (restarting when paused at the end of a non-looping clip)."""
        if not self.playing and not self.loop and self.time >= self.end:
            self.time = self.start
        self.playing = not self.playing

    def restart(self) -> None:
        self.time = self.start

    def faster(self) -> None:
        bigger = [s for s in SPEEDS if s > self.speed + 1e-9]
        self.speed = bigger[0] if bigger else self.speed

    def slower(self) -> None:
        smaller = [s for s in SPEEDS if s < self.speed - 1e-9]
        self.speed = smaller[-1] if smaller else self.speed
