"""Imported once by the process pool's forkserver, so that every worker forked from it starts with numba
(one thread, fork-safe threading layer chosen, nothing run), the FK kernel and zarr already loaded: ~1-2 s of
CPU per worker otherwise, paid again by every build."""

from __future__ import annotations

import os

from ._worker import WORKER_ENV

for _k, _v in WORKER_ENV.items():
    os.environ.setdefault(_k, _v)


def _load() -> None:
    from .. import _kernels
    from ._store import zarr_module

    try:
        if _kernels.numba_enabled():
            _kernels.kernel("fk")  # compiled for its one signature, or loaded from the disk cache; not run
    except Exception:  # pragma: no cover - a worker then loads what it needs itself
        pass
    try:
        zarr_module()
        import numcodecs.blosc  # noqa: F401
    except Exception:  # pragma: no cover - zarr missing: the build reports it
        pass


_load()
