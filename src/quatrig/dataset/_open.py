"""Reading a dataset store: a sequence of clips (or fixed-length windows) as dicts of numpy arrays."""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..errors import QuatrigError
from ._store import combine_moments, read_manifest, zarr_module

__all__ = ["Dataset", "open_dataset", "group_stats", "CACHE_BYTES"]

#: Decompressed chunks each open dataset keeps (per process), in bytes.
CACHE_BYTES = 64 << 20


def group_stats(root, manifest: dict) -> dict:
    """Mean, std and frame count of every feature per skeleton group, over the manifest's "ok" clips.

    Merged from the per-clip moments in manifest order, so the numbers do not depend on the order in
    which the clips were computed or written.
    """
    features = manifest["config"]["features"]
    slots: dict[str, list[tuple[int, int]]] = {}
    for r in manifest["rows"]:
        if r.get("status") == "ok":
            slots.setdefault(r["skeleton"], []).append((r["slot"], r["frames"]))
    out: dict = {}
    for key, pairs in slots.items():
        idx = np.array([s for s, _ in pairs], dtype=np.int64)
        n = np.array([f for _, f in pairs], dtype=np.int64)
        g = root[key]["moments"]
        out[key] = {}
        for name in features:
            mom = g[name][:][idx]
            count, mu, std = combine_moments(n, mom[:, 0], mom[:, 1])
            out[key][name] = {"mean": mu, "std": std, "count": count}
    return out


class Dataset:
    """A built dataset as a sequence: ``len(ds)``, ``ds[i]`` → ``{feature: ndarray}``.

    Item ``i`` is the i-th clip among the manifest rows whose status is "ok" (manifest order: by path),
    or, with ``window``, the i-th window of ``window`` frames (``stride`` apart, clip by clip; clips
    shorter than a window give none).  A PyTorch ``DataLoader`` takes it as it is (it pickles by path and
    reopens the store in each worker).

    Attributes
    ----------
    manifest : list of dict
        One row per source clip: ``path``, ``status`` ("ok", "error" or "pending"), ``error`` (with
        file:line), ``frames``, ``fps``, ``hash``, ``size``, ``skeleton`` (its group), ``slot``, ``start``,
        ``stop`` …
    features : tuple of str
    stats : dict
        ``stats[skeleton][feature]`` → {"mean": (J, C), "std": (J, C), "count": frames}, float64.
    skeletons : dict
        ``skeletons[name]`` → :class:`~quatrig.Skeleton` (bone offsets of its first clip).
    """

    def __init__(self, path, window: int | None = None, stride: int | None = None) -> None:
        self.path = Path(path)
        self._manifest = read_manifest(self.path)
        cfg = self._manifest["config"]
        self.features = tuple(cfg["features"])
        self.window = cfg.get("window") if window is None else int(window)
        self.stride = (cfg.get("stride") if window is None and stride is None else stride) or self.window
        if self.window is not None and (self.window < 1 or self.stride < 1):
            raise QuatrigError(f"window and stride must be ≥ 1 frame, got {self.window} and {self.stride}")
        self._rows = [r for r in self._manifest["rows"] if r.get("status") == "ok"]
        self._index()
        self._root = None
        self._arrays: dict = {}
        self._stats = None
        self._cache: OrderedDict = OrderedDict()
        self._cached_bytes = 0

    def _index(self) -> None:
        frames = np.array([r["frames"] for r in self._rows], dtype=np.int64)
        if self.window is None:
            self._item_row = np.arange(len(frames))
            self._item_start = np.zeros(len(frames), dtype=np.int64)
            return
        per = np.where(frames >= self.window, (frames - self.window) // self.stride + 1, 0)
        self._item_row = np.repeat(np.arange(len(frames)), per)
        first = np.cumsum(per) - per
        self._item_start = (np.arange(int(per.sum())) - np.repeat(first, per)) * self.stride

    # -------------------------------------------------------------- pickling (DataLoader workers)
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_root"], state["_arrays"], state["_cache"], state["_cached_bytes"] = None, {}, OrderedDict(), 0
        return state

    def _open_root(self):
        if self._root is None:
            zarr = zarr_module()
            self._root = zarr.open_group(str(self.path), mode="r", zarr_format=3)
        return self._root

    def _group(self, key: str):
        return self._open_root()[key]

    def _array(self, key: str, name: str):
        a = self._arrays.get((key, name))
        if a is None:
            a = self._arrays[(key, name)] = self._group(key)[name]
        return a

    def _frames(self, key: str, name: str, a: int, b: int) -> np.ndarray:
        """Frames [a, b) of one feature, read a whole chunk at a time (Zarr decompresses whole chunks anyway)
        through a small cache of recent chunks, so neighbouring items cost one read."""
        arr = self._array(key, name)
        c = arr.chunks[0]
        parts = []
        for k in range(a // c, (b - 1) // c + 1):
            block = self._cache.get((key, name, k))
            if block is None:
                block = arr[k * c : min((k + 1) * c, arr.shape[0])]
                self._cache[(key, name, k)] = block
                self._cached_bytes += block.nbytes
                while self._cached_bytes > CACHE_BYTES and len(self._cache) > 1:
                    _, old = self._cache.popitem(last=False)
                    self._cached_bytes -= old.nbytes
            else:
                self._cache.move_to_end((key, name, k))
            lo, hi = max(a, k * c) - k * c, min(b, (k + 1) * c) - k * c
            parts.append(block[lo:hi])
        return parts[0].copy() if len(parts) == 1 else np.concatenate(parts)

    # -------------------------------------------------------------- the sequence
    def __len__(self) -> int:
        return len(self._item_row)

    def _locate(self, i) -> tuple[dict, int, int]:
        if not isinstance(i, (int, np.integer)):
            raise TypeError(f"dataset indices must be integers, got {type(i).__name__}")
        n = len(self)
        k = int(i) + n if i < 0 else int(i)
        if not 0 <= k < n:
            raise IndexError(f"index {i} out of range for a dataset of {n} items")
        row = self._rows[self._item_row[k]]
        s = int(self._item_start[k])
        stop = row["frames"] if self.window is None else s + self.window
        return row, s, stop

    def __getitem__(self, i) -> dict[str, np.ndarray]:
        row, s, stop = self._locate(i)
        base = row["start"]
        return {name: self._frames(row["skeleton"], name, base + s, base + stop) for name in self.features}

    def info(self, i) -> dict:
        """The manifest row of item ``i`` with the frames it covers (``first``, ``last`` + 1 as ``end``)."""
        row, s, stop = self._locate(i)
        return {**row, "first": s, "end": stop}

    def skeleton(self, i):
        """The :class:`~quatrig.Skeleton` of item ``i`` (its clip's own bone offsets)."""
        from ..skeleton import Skeleton

        row, _, _ = self._locate(i)
        g = self._manifest["groups"][row["skeleton"]]
        slot = row["slot"]
        off = self._array(row["skeleton"], "bone_offsets")[slot]
        rest = self._array(row["skeleton"], "rest_rotations")[slot]
        return Skeleton(g["names"], g["parents"], off, rest_rotations=rest, end_sites=g["end_sites"])

    @property
    def manifest(self) -> list[dict]:
        return [dict(r) for r in self._manifest["rows"]]

    @property
    def config(self) -> dict:
        return dict(self._manifest["config"])

    @property
    def complete(self) -> bool:
        """False while files are pending (an interrupted build: build again to finish it)."""
        return not any(r.get("status") == "pending" for r in self._manifest["rows"])

    @property
    def stats(self) -> dict:
        if self._stats is None:
            self._stats = group_stats(self._open_root(), self._manifest)
        return self._stats

    @property
    def skeletons(self) -> dict:
        from ..skeleton import Skeleton

        out = {}
        for r in self._rows:
            key = r["skeleton"]
            if key not in out:
                g = self._manifest["groups"][key]
                off = self._array(key, "bone_offsets")[r["slot"]]
                rest = self._array(key, "rest_rotations")[r["slot"]]
                out[key] = Skeleton(g["names"], g["parents"], off, rest_rotations=rest, end_sites=g["end_sites"])
        return out

    def __repr__(self) -> str:
        what = f"{len(self)} windows of {self.window} frames" if self.window else f"{len(self)} clips"
        bad = sum(r.get("status") == "error" for r in self._manifest["rows"])
        return f"Dataset({str(self.path)!r}: {what}, features {', '.join(self.features)}; {bad} failed files)"


def open_dataset(path, window: int | None = None, stride: int | None = None) -> Dataset:
    """Open a dataset store built by :func:`quatrig.dataset.build` (see :class:`Dataset`).

    Parameters
    ----------
    path : the store (``OUT.zarr``)
    window, stride : int, optional
        Items are windows of ``window`` frames, ``stride`` frames apart (default: the values the store was
        built with; ``stride`` defaults to ``window``); without a window, items are whole clips.
    """
    return Dataset(path, window, stride)
