"""The work done for one source file, anywhere: in this process, a pool worker or a Dask worker.

:func:`process` reads a file, hashes its bytes, turns every clip in it into the chosen features (cast to
the store's dtype) and per-clip moments (float64), and returns plain data (dicts, numpy arrays, strings)
that pickles cheaply.  It never raises for a bad file: the error goes into the result, with its
:class:`~quatrig.errors.FormatError` text (``file:line: ...``), so the batch goes on.
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass

import numpy as np

from ..errors import FormatError, QuatrigError

__all__ = ["Task", "process", "file_hash", "skeleton_key", "init_worker"]

_HASH_BLOCK = 1 << 22


def file_hash(path) -> str:
    """Content hash of a file: SHA-256 of its bytes, hex (``"sha256:…"``, what ``sha256sum`` prints).

    SHA-256 rather than BLAKE2: CPUs with SHA extensions hash it several times faster.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x"; _ = p.write_bytes(b"abc")
    >>> file_hash(p)
    'sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad'
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            block = f.read(_HASH_BLOCK)
            if not block:
                break
            h.update(block)
    return "sha256:" + h.hexdigest()


def skeleton_key(skeleton) -> str:
    """Name of a skeleton's group in the store: root name, joint count and a hash of the topology.

    Two skeletons share a group when they have the same joint names, parents and End Sites (bone offsets
    may differ: they are stored per clip).

    >>> from quatrig.figures import humanoid
    >>> skeleton_key(humanoid())
    'Hips_31j_e6cfa01c'
    """
    h = hashlib.blake2b(digest_size=4)
    h.update("\0".join(skeleton.names).encode())
    h.update(np.asarray(skeleton.parents, dtype="<i8").tobytes())
    h.update(np.asarray(skeleton.end_sites, dtype=bool).tobytes())
    root = skeleton.names[skeleton.roots[0]] if len(skeleton) else "empty"
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in root)[:40] or "root"
    return f"{safe}_{len(skeleton)}j_{h.hexdigest()}"


@dataclass(frozen=True)
class Task:
    """What a worker needs for one file (small, picklable)."""

    path: str
    features: tuple[str, ...]
    fps: float | None
    dtype: str
    target: object = None  # a Skeleton to retarget onto, or None


def init_worker() -> None:
    """Pool worker set-up: one numba thread (the pool is the parallelism), Ctrl-C left to the parent."""
    import signal

    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _retarget(clip, target):
    import importlib

    try:
        mod = importlib.import_module("quatrig.retarget")
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("quatrig.retarget"):
            raise QuatrigError(
                "skeleton=: retargeting onto one skeleton needs quatrig.retarget, which this installation "
                "lacks; build without skeleton= (clips keep their own skeletons) or update quatrig"
            ) from None
        raise
    fn = getattr(mod, "retarget", mod)
    if not callable(fn):
        fn = getattr(fn, "retarget", None)
    if not callable(fn):
        raise QuatrigError("skeleton=: quatrig.retarget has no retarget(clip, target) function")
    import inspect

    kw: dict = {"mapping": "auto"}
    try:
        if "verbose" in inspect.signature(fn).parameters:
            kw["verbose"] = False  # one line per clip from every worker is noise in a batch
    except (TypeError, ValueError):  # pragma: no cover - a builtin
        pass
    return fn(clip, target, **kw)


def _clips(path: str):
    from ..anim import Clip
    from ..io import load

    obj = load(path)
    items = obj if isinstance(obj, (list, tuple)) else [obj]
    clips = [c for c in items if isinstance(c, Clip)]
    if not clips:
        raise QuatrigError(f"{path}: holds no animation clip (got {type(obj).__name__})")
    return clips, isinstance(obj, (list, tuple))


def _moments(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-element mean and sum of squared deviations over frames, float64 (Welford/Chan inputs)."""
    x = x.astype(np.float64)
    mean = x.mean(axis=0)
    d = x - mean
    return mean, np.einsum("f...,f...->...", d, d)


def clip_result(clip, task: Task) -> dict:
    """Features and moments of one clip, as stored (``task.dtype``; contacts bool)."""
    from ..anim import FrameClip
    from ._features import compute

    source_fps = getattr(clip, "fps", None)
    source_frames = len(clip) if isinstance(clip, FrameClip) else len(clip.frame_times)
    if task.target is not None:
        clip = _retarget(clip, task.target)
    if not isinstance(clip, FrameClip):
        clip = clip.to_frames(task.fps)
    elif task.fps is not None and abs(clip.fps - task.fps) > 1e-9 * task.fps:
        clip = clip.resample(task.fps)
    feats, contact_joints = compute(clip, task.features)
    stored, moments = {}, {}
    for name, arr in feats.items():
        a = np.ascontiguousarray(arr, dtype=bool if arr.dtype == bool else task.dtype)
        stored[name] = a
        moments[name] = _moments(a)
    sk = clip.skeleton
    return {
        "name": clip.name,
        "frames": len(clip),
        "fps": float(clip.fps),
        "source_fps": None if source_fps is None else float(source_fps),
        "source_frames": int(source_frames),
        "skeleton": skeleton_key(sk),
        "names": list(sk.names),
        "parents": [int(p) for p in sk.parents],
        "end_sites": [bool(e) for e in sk.end_sites],
        "offsets": np.asarray(sk.offsets, dtype=np.float64),
        "rest_rotations": np.asarray(sk.rest_rotations, dtype=np.float64),
        "contact_joints": list(contact_joints),
        "features": stored,
        "moments": moments,
    }


def _same_kernels_everywhere() -> None:
    """Take the numba kernels in every process that builds (when numba is there).

    A fresh process keeps medium-sized work on numpy until it has done enough of it
    (``quatrig._kernels.numba_worth``), and the numpy paths agree with the kernels only to rounding. The
    stores of one process, a pool and a Dask cluster must be bit-identical, so every worker (and the parent
    building in-process) imports numba before its first file: the same size thresholds then pick the same
    path everywhere.  ``QUATRIG_NUMBA=0`` (numpy everywhere) is respected.
    """
    from .. import _kernels

    _kernels.numba_enabled()


def process(task: Task) -> dict:
    """Read one file and compute its clips' features; errors are returned, not raised.

    Returns
    -------
    dict
        ``path``, ``size``, ``hash``, ``status`` ("ok" or "error"), ``error`` (text, with file:line for a
        FormatError), ``error_type``, ``seconds``, and ``clips`` (a list of :func:`clip_result` dicts, one per
        animation in the file; ``multi`` says the reader returned several).
    """
    t0 = time.perf_counter()
    _same_kernels_everywhere()
    out: dict = {"path": task.path, "status": "ok", "error": None, "error_type": None, "clips": [], "multi": False}
    try:
        out["size"] = os.path.getsize(task.path)
        out["hash"] = file_hash(task.path)
        clips, multi = _clips(task.path)
        out["multi"] = multi
        out["clips"] = [clip_result(c, task) for c in clips]
    except Exception as exc:  # a bad file is recorded and the batch goes on (also a reader's bug on it)
        out.update(status="error", clips=[], error=_error_text(exc, task.path), error_type=type(exc).__name__)
        out.setdefault("size", 0)
        out.setdefault("hash", None)
    out["seconds"] = time.perf_counter() - t0
    return out


def _error_text(exc: BaseException, path: str) -> str:
    text = str(exc)
    if isinstance(exc, FormatError) or path in text:
        return text
    return f"{path}: {text}"
