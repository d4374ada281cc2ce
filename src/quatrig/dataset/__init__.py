"""Whole datasets: many motion files into one Zarr store of training-ready arrays, and back as a sequence.

``build(sources, out, features=...)`` reads files, folders and globs on every core (a process pool) or on
a Dask cluster (``scheduler="local"`` or ``"tcp://host:8786"``) and writes one store: per feature the
frames of every clip concatenated (grouped by skeleton), a manifest (one row per source, with errors as
``file:line``) and per-feature mean/std.  It is resumable (unchanged files are skipped by content hash)
and never leaves a half-written store.  ``open(path)`` gives a sequence of dicts of numpy arrays, one per
clip or per fixed-length window, that a PyTorch ``DataLoader`` takes as it is.  See ``docs/dataset.md``.

zarr (``quatrig[data]``) and dask (``quatrig[dask]``) are imported only when used.
"""

from __future__ import annotations

from ._build import BuildReport, build, local_cluster
from ._features import DEFAULT_FEATURES, FEATURES, root_trajectory, rot6d
from ._open import Dataset
from ._open import open_dataset as open  # noqa: A004 - quatrig.dataset.open(path), like zarr.open
from ._worker import file_hash, skeleton_key

__all__ = ["build", "local_cluster", "open", "Dataset", "BuildReport", "FEATURES", "DEFAULT_FEATURES", "rot6d",
           "root_trajectory", "file_hash", "skeleton_key"]  # fmt: skip
