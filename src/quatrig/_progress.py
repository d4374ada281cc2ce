"""A dependency-free progress bar on stderr for long work (conversion, rendering).

Shown when stderr is a terminal, or when ``QUATRIG_PROGRESS=1``; silent with
``QUATRIG_PROGRESS=0`` or ``enabled=False``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def _enabled(enabled: bool | None) -> bool:
    if enabled is not None:
        return enabled
    env = os.environ.get("QUATRIG_PROGRESS")
    if env is not None:
        return env not in ("0", "", "false", "no")
    return sys.stderr.isatty()


class Progress:
    """``with Progress(total, "rendering") as bar: bar.update(1)`` — a bar with rate and ETA."""

    def __init__(self, total: int, desc: str = "", enabled: bool | None = None, unit: str = "it") -> None:
        self.total = max(0, int(total))
        self.desc = desc
        self.unit = unit
        self.enabled = _enabled(enabled)
        self.n = 0
        self._t0 = time.perf_counter()
        self._last = 0.0

    def update(self, n: int = 1) -> None:
        self.n += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and self.n < self.total:
            return
        self._last = now
        self._draw(now)

    def _draw(self, now: float) -> None:
        el = now - self._t0
        rate = self.n / el if el > 0 else 0.0
        frac = self.n / self.total if self.total else 1.0
        width = 28
        fill = int(round(frac * width))
        eta = (self.total - self.n) / rate if rate > 0 else 0.0
        sys.stderr.write(
            f"\r{self.desc} [{'#' * fill}{'.' * (width - fill)}] {self.n}/{self.total} {self.unit} "
            f"{rate:.1f} {self.unit}/s eta {eta:.0f}s "
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            self._draw(time.perf_counter())
            sys.stderr.write("\n")
            sys.stderr.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "", enabled: bool | None = None,
             unit: str = "it") -> Iterator[T]:  # fmt: skip
    """Iterate with a progress bar (see :class:`Progress`)."""
    if total is None:
        total = len(iterable)  # type: ignore[arg-type]
    with Progress(total, desc, enabled, unit) as bar:
        for item in iterable:
            yield item
            bar.update(1)
