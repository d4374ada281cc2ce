"""The Zarr store of a dataset: layout, the manifest, and the one writer that appends clips to it.

Layout (Zarr format 3, a directory)::

    OUT.zarr/
      manifest.json                 the truth: config, one row per source clip, committed sizes
      zarr.json                     root group; attribute "quatrig_dataset" = a copy of the manifest
      <skeleton>/                   one group per skeleton topology (names, parents, End Sites); its
                                    attributes: names, parents, end_sites, contact_joints, and "stats"
                                    (per feature mean, std, count over its clips; written when a build ends)
        <feature>                   (N, J, C) every clip's frames concatenated (contacts: (N, K) bool)
        clips                       (S, 2) int64 [start, stop) of each stored clip ("slot") in N
        bone_offsets                (S, J, 3) float64, each clip's skeleton offsets
        rest_rotations              (S, J, 4) float64
        moments/<feature>           (S, 2, J, C) float64 per clip: mean over its frames, and the sum of
                                    squared deviations from it (M2); merged into the stats

Safety: data is only ever written past the committed end of each array (a redone clip gets a new slot;
the old one becomes unused), and the manifest — written to a temporary file and moved into place — is
updated after the arrays.  Zarr's local store writes each chunk the same way.  So whatever kills a build,
the manifest describes data that is completely there, and a re-run continues from its committed sizes.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from ..errors import QuatrigError
from ._chunks import ChunkWriter, write_frames

__all__ = ["MANIFEST", "FORMAT", "VERSION", "Writer", "read_manifest", "write_json_atomic", "zarr_module",
           "combine_moments", "chunk_frames"]  # fmt: skip

MANIFEST = "manifest.json"
#: Pool workers' staging files, while a build runs (see ``Writer.staging_dir``).
STAGING = ".staging"
FORMAT = "quatrig-dataset"
VERSION = 1
#: Settings that decide what is stored: a store built with other values cannot be continued.
STORED_SETTINGS = ("features", "fps", "dtype", "skeleton")


def zarr_module():
    """zarr (major version 3), or a QuatrigError that says how to install it."""
    try:
        import zarr
    except ModuleNotFoundError:
        raise QuatrigError("quatrig.dataset needs zarr 3: pip install 'quatrig[data]'") from None
    if int(zarr.__version__.split(".")[0]) < 3:
        raise QuatrigError(f"quatrig.dataset needs zarr 3, found zarr {zarr.__version__}: pip install 'zarr>=3,<4'")
    return zarr


def dumps_manifest(obj, row_texts: dict | None = None) -> str:
    """JSON text of a manifest: one line per key, and one line per row of ``rows`` (grep-able, and encoded by
    the json module's C encoder: ``indent=`` would take its pure-Python one, ~20x slower on 2,000 rows).

    >>> print(dumps_manifest({"format": "x", "rows": [{"path": "a"}, {"path": "b"}]}))
    {"format": "x",
    "rows": [
    {"path": "a"},
    {"path": "b"}
    ]}
    >>> import json; json.loads(dumps_manifest({"rows": []}))
    {'rows': []}

    ``row_texts`` (a dict kept between calls) holds each row's text by the row's identity: a build commits
    its manifest every few seconds, and only the new rows are encoded again (rows are replaced, never
    changed in place), so committing stays linear in the rows, not quadratic over a build.
    """
    parts = []
    for k, v in obj.items():
        key = json.dumps(k)
        if k == "rows" and isinstance(v, list):
            if row_texts is None:
                rows = ",\n".join(json.dumps(r, allow_nan=False) for r in v)
            else:
                texts, seen = [], {}
                for r in v:
                    hit = row_texts.get(id(r))
                    text = hit[1] if hit is not None and hit[0] is r else json.dumps(r, allow_nan=False)
                    seen[id(r)] = (r, text)
                    texts.append(text)
                row_texts.clear()
                row_texts.update(seen)
                rows = ",\n".join(texts)
            parts.append(f"{key}: [\n{rows}\n]" if v else f"{key}: []")
        else:
            parts.append(f"{key}: {json.dumps(v, allow_nan=False)}")
    return "{" + ",\n".join(parts) + "}"


def write_json_atomic(path: Path, obj, row_texts: dict | None = None) -> None:
    """Write JSON to a temporary file beside ``path``, flush it to disk, and move it into place (a manifest's
    rows through :func:`dumps_manifest`'s ``row_texts``)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(dumps_manifest(obj, row_texts) if isinstance(obj, dict) else json.dumps(obj, allow_nan=False))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_manifest(path) -> dict:
    """The manifest of a store (``path/manifest.json``); QuatrigError if ``path`` is not a dataset."""
    p = Path(path) / MANIFEST
    try:
        with open(p, encoding="utf-8") as f:
            m = json.load(f)
    except FileNotFoundError:
        raise QuatrigError(
            f"{path}: not a quatrig dataset (no {MANIFEST}); build one with quatrig.dataset.build"
        ) from None
    except (OSError, ValueError) as exc:
        raise QuatrigError(f"{p}: unreadable manifest ({exc})") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        raise QuatrigError(f"{p}: not a quatrig dataset manifest")
    if m.get("version", 0) > VERSION:
        raise QuatrigError(f"{p}: dataset format version {m['version']} is newer than this quatrig reads ({VERSION})")
    return m


def chunk_frames(bytes_per_frame: int, target: int = 1 << 20) -> int:
    """Frames per chunk: a power of two giving about ``target`` bytes (1 MiB), between 64 and 65536.

    >>> chunk_frames(31 * 4 * 4)
    2048
    """
    n = max(1, target // max(1, bytes_per_frame))
    return int(min(65536, max(64, 1 << int(round(np.log2(n))))))


def combine_moments(n: np.ndarray, mean: np.ndarray, m2: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Merge per-clip (count, mean, M2) into the dataset's count, mean and std (Chan et al., all at once).

    mean = Σ nᵢ·meanᵢ / N;  M2 = Σ M2ᵢ + Σ nᵢ·(meanᵢ − mean)²;  std = √(M2 / N) (population).

    >>> n = np.array([2, 3]); x = np.array([1.0, 3.0, 5.0, 6.0, 7.0])
    >>> c, mean, std = combine_moments(n, np.array([2.0, 6.0]), np.array([2.0, 2.0]))
    >>> c, float(mean), bool(np.isclose(std, x.std()))
    (5, 4.4, True)
    """
    n = np.asarray(n, dtype=np.int64)
    total = int(n.sum())
    if total == 0:
        return 0, np.zeros(mean.shape[1:]), np.zeros(mean.shape[1:])
    w = n.reshape((-1,) + (1,) * (mean.ndim - 1)).astype(np.float64)
    mu = (w * mean).sum(axis=0) / total
    d = mean - mu
    m2_total = m2.sum(axis=0) + (w * d * d).sum(axis=0)
    return total, mu, np.sqrt(np.maximum(m2_total, 0.0) / total)


def _codec(zarr):
    from zarr.codecs import BloscCodec

    return [BloscCodec(cname="lz4", clevel=5, shuffle="bitshuffle")]


class Writer:
    """Appends clip results to a store and commits them; one per build, in the process that gathers results.

    Parameters
    ----------
    path : path of the store (a directory, ``*.zarr`` by convention)
    config : dict of the build settings (features, fps, dtype, skeleton, window, stride)
    overwrite : start afresh (deletes an existing store first; only a quatrig dataset is ever deleted)
    """

    def __init__(self, path, config: dict, overwrite: bool = False) -> None:
        self.zarr = zarr_module()
        self.path = Path(path)
        self._row_texts: dict = {}  # each manifest row's JSON text, by the row's identity (dumps_manifest)
        self._prepare(config, overwrite)
        shutil.rmtree(self.path / STAGING, ignore_errors=True)  # a killed build's
        self.root = self.zarr.open_group(str(self.path), mode="a", zarr_format=3)
        self._pending: list[dict] = []  # process() results received, not committed
        self._pending_bytes = 0
        self._arrays: dict[str, object] = {}
        self._chunk_writers: dict[str, ChunkWriter | None] = {}  # per array: None = through zarr
        self._zgroups: dict[str, object] = {}
        self._reserved: dict[str, int] = {}  # per group: frames placed for workers to write (see place())
        #: Bytes of feature arrays (uncompressed) written by this process, and placed for workers to write.
        self.bytes_here = 0
        self.bytes_placed = 0
        self._carry: dict[tuple[str, str], tuple[int, np.ndarray]] = {}  # see write_edges
        #: CPU seconds workers reported for writing their chunks (``write_batch``).
        self.worker_cpu = 0.0
        self.last_commit = time.monotonic()

    # ------------------------------------------------------------------ opening
    def _prepare(self, config: dict, overwrite: bool) -> None:
        p = self.path
        if p.exists() and not p.is_dir():
            raise QuatrigError(f"{p} exists and is not a folder; choose another output path")
        has_manifest = (p / MANIFEST).is_file()
        if p.is_dir() and any(p.iterdir()) and not has_manifest:
            raise QuatrigError(f"{p} exists and is not a quatrig dataset (no {MANIFEST}); choose another output path")
        if has_manifest and overwrite:
            read_manifest(p)  # only a dataset is deleted
            shutil.rmtree(p)
            has_manifest = False
        if has_manifest:
            m = read_manifest(p)
            old = m.get("config", {})
            diff = [k for k in STORED_SETTINGS if old.get(k) != config.get(k)]
            if diff:
                was = ", ".join(f"{k}={old.get(k)!r}" for k in diff)
                now = ", ".join(f"{k}={config.get(k)!r}" for k in diff)
                raise QuatrigError(f"{p} was built with {was}, not {now}: build into a new output, or pass "
                                   "overwrite=True (--force) to rebuild it from scratch")  # fmt: skip
            m["config"] = dict(config)
            self.manifest = m
        else:
            p.mkdir(parents=True, exist_ok=True)
            self.manifest = {"format": FORMAT, "version": VERSION, "config": dict(config), "groups": {}, "rows": [],
                             "complete": False}  # fmt: skip
            self.commit_manifest()

    # ------------------------------------------------------------------ the manifest
    def rows_by_path(self) -> dict[str, list[dict]]:
        out: dict[str, list[dict]] = {}
        for r in self.manifest["rows"]:
            out.setdefault(r["path"], []).append(r)
        return out

    def set_pending(self, todo: list[tuple[str, int]]) -> None:
        """Mark files about to be processed as "pending" (their old rows stay until they are redone)."""
        have = self.rows_by_path()
        rows = self.manifest["rows"]
        for path, size in todo:
            if path not in have:
                rows.append({"path": path, "status": "pending", "size": int(size)})
        self._sort_rows()
        self.commit_manifest()

    def _sort_rows(self) -> None:
        self.manifest["rows"].sort(key=lambda r: (r["path"], r.get("animation") or 0))

    def commit_manifest(self, complete: bool | None = None) -> None:
        if complete is not None:
            self.manifest["complete"] = bool(complete)
        self.manifest["updated"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        write_json_atomic(self.path / MANIFEST, self.manifest, self._row_texts)
        self.last_commit = time.monotonic()

    # ------------------------------------------------------------------ appending
    def add(self, result: dict) -> None:
        """Queue one :func:`~quatrig.dataset._worker.process` result (committed by the next :meth:`flush`)."""
        self._pending.append(result)
        for c in result["clips"]:
            if c.get("features") is not None:
                self._pending_bytes += sum(a.nbytes for a in c["features"].values())

    @property
    def pending_bytes(self) -> int:
        return self._pending_bytes

    def _group(self, key: str, clip: dict):
        groups = self.manifest["groups"]
        if key not in groups:
            groups[key] = {"frames": 0, "slots": 0, "names": clip["names"], "parents": clip["parents"],
                           "end_sites": clip["end_sites"], "contact_joints": clip["contact_joints"]}  # fmt: skip
        return groups[key]

    def _zgroup(self, path: str):
        """The Zarr group at ``path`` (created when missing), opened once per build: each open is a round trip
        through zarr's event loop and a metadata read."""
        g = self._zgroups.get(path)
        if g is None:
            g = self._zgroups[path] = self.root.require_group(path)
        return g

    def _array(self, group, gname: str, name: str, shape_tail: tuple, dtype, chunk0: int, dims: tuple):
        key = f"{gname}/{name}"
        a = self._arrays.get(key)
        if a is None:
            # every chunk is written as it is: zarr's default compares each with the fill value first (a
            # pass over the data costing ~1/3 of the write) to skip empty ones, which motion never has
            with self.zarr.config.set({"array.write_empty_chunks": True}):
                try:
                    a = group[name]
                except KeyError:
                    a = group.create_array(name, shape=(0,) + shape_tail, dtype=dtype,
                                           chunks=(chunk0,) + shape_tail, compressors=_codec(self.zarr),
                                           fill_value=0, dimension_names=dims)  # fmt: skip
            self._arrays[key] = a
        return a

    def _feature_array(self, group, gname: str, name: str, tail: tuple, dtype, chunk0: int | None = None,
                       dims: tuple | None = None):  # fmt: skip
        if chunk0 is None:
            chunk0 = chunk_frames(int(np.prod(tail, dtype=np.int64)) * np.dtype(dtype).itemsize)
        if dims is None:  # a feature: frames, then joints (if any), then its components
            last = "contact_joint" if name == "contacts" else f"{name}_c"
            dims = ("frame",) + (("joint",) if len(tail) == 2 else ()) + (last,)
        return self._array(group, gname, name, tail, dtype, chunk0, dims)

    def _append(self, group, gname: str, name: str, start: int, data: np.ndarray, chunk0: int | None = None,
                dims: tuple | None = None) -> None:  # fmt: skip
        tail = data.shape[1:]
        a = self._feature_array(group, gname, name, tail, data.dtype, chunk0, dims)
        stop = start + data.shape[0]
        if a.shape != (stop,) + tail:
            a.resize((stop,) + tail)
        self._write_frames(f"{gname}/{name}", a, start, data)

    def _write_frames(self, key: str, a, start: int, data: np.ndarray) -> None:
        """``a[start:start + len(data)] = data`` (whole chunks through :class:`~._chunks.ChunkWriter`)."""
        if key not in self._chunk_writers:
            self._chunk_writers[key] = ChunkWriter.for_array(a)
        write_frames(a, start, data, self._chunk_writers[key])

    # ------------------------------------------------------------------ workers writing their own frames
    def staging_dir(self) -> Path:
        """A folder in the store for pool workers' staging files (features between their two tasks; each
        file lives for a moment; the folder is deleted when the build ends, or by the next build)."""
        d = self.path / STAGING
        d.mkdir(exist_ok=True)
        return d

    def place(self, batch: dict) -> dict:
        """Reserve the frames of one batch of results (:func:`~quatrig.dataset._worker.compute_batch`), in
        source order, right after the frames placed before it; grow the feature arrays to hold them.

        Returns the placement a worker needs to write them (:func:`~quatrig.dataset._worker.write_batch`):
        ``{group: {"start": frame, "chunks": {feature: frames per chunk}}}``.  Each clip of the batch gets its
        ``start``; :meth:`flush` commits them at those frames (their features are not in memory here).
        Placements follow one another without gaps, so the arrays are laid out exactly as when this process
        writes everything itself: the same store whoever writes.
        """
        groups = self.manifest["groups"]
        out: dict = {}
        starts: dict[str, int] = {}
        for res in batch["results"]:
            for clip in res["clips"]:
                key = clip["skeleton"]
                self._group(key, clip)
                if key not in starts:
                    starts[key] = self._reserved.get(key, groups[key]["frames"])
                    out[key] = {"start": starts[key], "chunks": {}}
                clip["start"] = starts[key]
                starts[key] += clip["frames"]
        for key, info in batch["groups"].items():
            zg = self._zgroup(key)
            stop = starts[key]
            for name, (dtype, tail) in info["features"].items():
                tail = tuple(tail)
                self.bytes_placed += info["frames"] * int(np.prod(tail, dtype=np.int64)) * np.dtype(dtype).itemsize
                a = self._feature_array(zg, key, name, tail, np.dtype(dtype))
                if a.shape != (stop,) + tail:
                    a.resize((stop,) + tail)
                out[key]["chunks"][name] = int(a.chunks[0])
            self._reserved[key] = stop
        return out

    def write_edges(self, edges: dict) -> None:
        """Write the frames a worker left (``{group: {feature: [(start, frames), ...]}}``: the parts of its
        range that share a chunk with a neighbour's), in source order, so that no chunk has two writers.

        A batch's last frames, when they end inside a chunk, wait here for the next batch's first frames (the
        rest of that chunk): the chunk is then written once, whole.  :meth:`flush` writes what still waits.
        """
        for key, feats in edges.items():
            for name, pieces in feats.items():
                ck = (key, name)
                for start, data in pieces:
                    self.bytes_here += data.nbytes
                    self.bytes_placed -= data.nbytes
                    carry = self._carry.pop(ck, None)
                    if carry is not None:
                        if carry[0] + len(carry[1]) == start:
                            start, data = carry[0], np.concatenate([carry[1], data])
                        else:
                            self._write_piece(key, name, *carry)
                    self._carry[ck] = (start, data)
                start, data = self._carry[ck]
                a = self._feature_array(self._zgroup(key), key, name, data.shape[1:], data.dtype)
                if (start + len(data)) % a.chunks[0] == 0:
                    self._write_piece(key, name, *self._carry.pop(ck))

    def _write_piece(self, key: str, name: str, start: int, data: np.ndarray) -> None:
        a = self._feature_array(self._zgroup(key), key, name, data.shape[1:], data.dtype)
        self._write_frames(f"{key}/{name}", a, start, data)

    def _write_carry(self) -> None:
        for (key, name), (start, data) in list(self._carry.items()):
            self._write_piece(key, name, start, data)
        self._carry.clear()

    def flush(self) -> int:
        """Write the queued results into the arrays, then commit the manifest; returns the files committed."""
        self._write_carry()
        if not self._pending:
            return 0
        results, self._pending, self._pending_bytes = self._pending, [], 0
        groups = self.manifest["groups"]
        # lay out: which slot and frame range every clip gets, per group (in the order received)
        per_group: dict[str, list[dict]] = {}
        new_rows: dict[str, list[dict]] = {}
        cursor = {k: (g["frames"], g["slots"]) for k, g in groups.items()}
        for res in results:
            rows = []
            base = {"path": res["path"], "size": int(res["size"]), "hash": res["hash"],
                    "seconds": round(res["seconds"], 4)}  # fmt: skip
            if res["status"] != "ok":
                rows.append({**base, "status": "error", "error": res["error"], "error_type": res["error_type"]})
            for k, clip in enumerate(res["clips"]):
                key = clip["skeleton"]
                self._group(key, clip)
                f0, s0 = cursor.get(key, (0, 0))
                n = clip["frames"]
                if clip.get("start") is not None:  # placed, and written by a worker
                    if clip["start"] != f0:
                        raise QuatrigError(f"internal: {res['path']} was placed at frame {clip['start']} of "
                                           f"{key}, committed up to {f0}")  # fmt: skip
                cursor[key] = (f0 + n, s0 + 1)
                per_group.setdefault(key, []).append(clip)
                rows.append({**base, "status": "ok", "error": None, "name": clip["name"],
                             "animation": k if res["multi"] else None, "frames": n, "fps": clip["fps"],
                             "source_fps": clip["source_fps"], "source_frames": clip["source_frames"],
                             "skeleton": key, "slot": s0, "start": f0, "stop": f0 + n})  # fmt: skip
            new_rows[res["path"]] = rows
        features = self.manifest["config"]["features"]
        for key, clips in per_group.items():
            g = groups[key]
            zg = self._zgroup(key)
            f0, s0 = g["frames"], g["slots"]
            in_memory = [c.get("features") is not None for c in clips]
            if all(in_memory):
                for name in features:
                    data = np.concatenate([c["features"][name] for c in clips], axis=0)
                    self._append(zg, key, name, f0, data)
                    self.bytes_here += data.nbytes
            elif any(in_memory):
                raise QuatrigError("internal: a commit mixes clips written here and by workers")
            stops = np.cumsum([c["frames"] for c in clips]) + f0
            ranges = np.stack([stops - [c["frames"] for c in clips], stops], axis=1).astype(np.int64)
            self._append(zg, key, "clips", s0, ranges, 4096, ("clip", "start_stop"))
            self._append(zg, key, "bone_offsets", s0, np.stack([c["offsets"] for c in clips]), 1024,
                         ("clip", "joint", "xyz"))  # fmt: skip
            self._append(zg, key, "rest_rotations", s0, np.stack([c["rest_rotations"] for c in clips]), 1024,
                         ("clip", "joint", "wxyz"))  # fmt: skip
            mg = self._zgroup(key + "/moments")
            for name in features:
                data = np.stack([np.stack(c["moments"][name]) for c in clips])
                dims = ("clip", "mean_m2") + (("joint",) if data.ndim == 4 else ()) + (f"{name}_c",)
                self._append(mg, key + "/moments", name, s0, data, 1024, dims)
            if not zg.attrs.get("names"):
                zg.attrs.update({"names": g["names"], "parents": g["parents"], "end_sites": g["end_sites"],
                                 "contact_joints": g["contact_joints"], "features": list(features)})  # fmt: skip
            g["frames"], g["slots"] = int(stops[-1]), s0 + len(clips)
        # the manifest last: rows of redone files replace their old rows
        self.manifest["rows"] = [r for r in self.manifest["rows"] if r["path"] not in new_rows]
        for rows in new_rows.values():
            self.manifest["rows"].extend(rows)
        self._sort_rows()
        self.commit_manifest()
        return len(results)

    # ------------------------------------------------------------------ the end of a build
    def finish(self) -> None:
        """Flush, write the dataset statistics and the manifest copy into the Zarr attributes."""
        self.flush()
        shutil.rmtree(self.path / STAGING, ignore_errors=True)
        from ._open import group_stats

        stats = group_stats(self.root, self.manifest)
        for key, feats in stats.items():
            self.root[key].attrs["stats"] = {
                name: {"mean": st["mean"].tolist(), "std": st["std"].tolist(), "count": int(st["count"])}
                for name, st in feats.items()
            }
        pending = sum(r["status"] == "pending" for r in self.manifest["rows"])
        self.manifest["complete"] = pending == 0
        self.root.attrs["quatrig_dataset"] = self.manifest
        self.commit_manifest()
