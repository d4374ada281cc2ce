"""Imported once by the process pool's forkserver, so that every worker forked from it starts with numba
(one thread, fork-safe threading layer chosen, nothing run), the FK kernel and zarr already loaded: ~1-2 s of
CPU per worker otherwise, paid again by every build.

Only there: imported anywhere else (a documentation tool, ``pytest --doctest-modules``) it does nothing, so
that it never sets :data:`~quatrig.dataset._worker.WORKER_ENV` (one numba thread) in a process that did not
ask for it.
"""

from __future__ import annotations

import os
import sys

from ._worker import WORKER_ENV


def in_forkserver() -> bool:
    """Whether this module is being imported by ``multiprocessing``'s forkserver as a preload module.

    Returns
    -------
    bool
        True when the forkserver's ``main`` is on the call stack (its workers, forked from it, inherit
        this module as it was imported there).
    """
    frame = sys._getframe(1)
    while frame is not None:
        code = frame.f_code
        if code.co_name == "main" and code.co_filename.replace("\\", "/").endswith("multiprocessing/forkserver.py"):
            return True
        frame = frame.f_back
    return False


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


#: Whether the import was the forkserver's (the environment set and the kernels loaded); a pool worker
#: forked from the forkserver sees the forkserver's value
ACTIVE = in_forkserver()

if ACTIVE:
    for _k, _v in WORKER_ENV.items():  # before numba is imported: it sizes its thread pool at import
        os.environ.setdefault(_k, _v)
    _load()
