"""Whole chunks written straight into a local Zarr v3 store, byte for byte as zarr writes them.

A build's workers write most of the store as runs of whole chunks (~1 MB each).  Through
``array[a:b] = data``, zarr-python 3 costs a pool worker 0.11-0.14 s of CPU for a typical batch (37.7 MB of
float32 features from 34 MB of BVH): its event loop, a thread hop, a buffer and a directory check per chunk.
Encoding and writing the same chunks directly costs 0.06 s, about half of it Blosc compression.
:class:`ChunkWriter` does just that, with the array's own settings read from its metadata: the same
``numcodecs.Blosc`` call zarr's ``BloscCodec`` makes, the same chunk keys (``metadata.encode_chunk_key``), and
each file written whole under a temporary name, then renamed, as zarr's ``LocalStore`` does.

It takes only arrays whose layout it reproduces exactly: codecs ``bytes`` (little-endian) then ``blosc``, a
``LocalStore`` open for writing, no sharding or storage transformers, numcodecs 0.16 or later.  For anything
else :meth:`ChunkWriter.for_array` returns None and :func:`write_frames` writes through zarr.
``tests/dataset/test_chunks.py`` checks the files against zarr's own, byte for byte.  Every chunk gets a file,
as with zarr's ``array.write_empty_chunks`` on (what a build sets: motion has no empty chunks); zarr's default
would skip chunks equal to the fill value.
"""

from __future__ import annotations

import os
import sys
import uuid
from pathlib import Path

import numpy as np

__all__ = ["ChunkWriter", "write_frames"]

_SHUFFLE = {"noshuffle": 0, "shuffle": 1, "bitshuffle": 2}


class ChunkWriter:
    """Encodes and stores whole chunks of one Zarr v3 array along its first axis.

    Parameters
    ----------
    folder : the array's folder in the store
    key : function of chunk coordinates giving the chunk's key (``metadata.encode_chunk_key``)
    codec : the ``numcodecs.Blosc`` instance zarr's ``BloscCodec`` would use
    chunk_shape : (c, ...) frames per chunk, then the array's other axes (each whole)
    dtype : the array's dtype
    """

    def __init__(self, folder: Path, key, codec, chunk_shape: tuple[int, ...], dtype: np.dtype) -> None:
        self.folder, self.key, self.codec = folder, key, codec
        self.chunk_shape, self.dtype = tuple(chunk_shape), np.dtype(dtype)

    @classmethod
    def for_array(cls, array) -> ChunkWriter | None:
        """A writer for a zarr ``Array``, or None when its layout is not one this module reproduces exactly.

        Parameters
        ----------
        array : a ``zarr.Array`` opened for writing

        Returns
        -------
        ChunkWriter or None
            None for anything but: Zarr format 3, a ``LocalStore``, a regular chunk grid whose chunks span
            every axis but the first, codecs ``bytes`` (little-endian, or none for one-byte types) then
            ``blosc``, no storage transformers, a little-endian machine and dtype.
        """
        try:
            from numcodecs import Blosc
            from zarr.codecs import BloscCodec, BytesCodec
            from zarr.storage import LocalStore
        except ImportError:  # pragma: no cover - zarr without these: write through zarr
            return None
        meta = array.metadata
        if getattr(meta, "zarr_format", None) != 3 or not isinstance(array.store, LocalStore):
            return None
        if getattr(array, "read_only", False) or getattr(array.store, "read_only", False):
            return None  # zarr says why it cannot write
        if getattr(meta, "storage_transformers", ()) or sys.byteorder != "little":
            return None
        chunks = tuple(int(c) for c in getattr(meta.chunk_grid, "chunk_shape", ()))
        shape = tuple(int(s) for s in array.shape)
        if len(chunks) != len(shape) or not chunks or chunks[1:] != shape[1:]:
            return None
        codecs = tuple(meta.codecs)
        if len(codecs) != 2 or type(codecs[0]) is not BytesCodec or type(codecs[1]) is not BloscCodec:
            return None
        dtype = np.dtype(array.dtype)
        endian = codecs[0].endian
        endian = None if endian is None else getattr(endian, "value", endian)
        if dtype.byteorder == ">" or (endian != "little" and not (endian is None and dtype.itemsize == 1)):
            return None
        blosc = codecs[1]
        shuffle = getattr(blosc.shuffle, "value", blosc.shuffle)
        cname = getattr(blosc.cname, "value", blosc.cname)
        if shuffle not in _SHUFFLE or blosc.typesize != dtype.itemsize:
            return None
        try:  # numcodecs >= 0.16, where zarr passes the typesize too; before, zarr's bytes differ: through zarr
            codec = Blosc(cname=cname, clevel=int(blosc.clevel), shuffle=_SHUFFLE[shuffle],
                          blocksize=int(blosc.blocksize), typesize=int(blosc.typesize))  # fmt: skip
        except TypeError:
            return None
        folder = Path(array.store.root) / array.path if array.path else Path(array.store.root)
        return cls(folder, meta.encode_chunk_key, codec, chunks, dtype)

    def write(self, first: int, data: np.ndarray) -> int:
        """Store ``data`` as the whole chunks ``first``, ``first + 1``, …

        Parameters
        ----------
        first : index of the first chunk along the first axis
        data : (k·c, ...) array of the array's dtype: k whole chunks

        Returns
        -------
        int
            Bytes written (compressed).
        """
        c = self.chunk_shape[0]
        if data.dtype != self.dtype or data.shape[1:] != self.chunk_shape[1:] or len(data) % c:
            raise ValueError(f"expected whole chunks of shape (k*{c}, {', '.join(map(str, self.chunk_shape[1:]))}) "
                             f"and dtype {self.dtype}, got {data.shape} {data.dtype}")  # fmt: skip
        rest = (0,) * (len(self.chunk_shape) - 1)
        written = 0
        for k in range(len(data) // c):
            encoded = self.codec.encode(np.ascontiguousarray(data[k * c : (k + 1) * c]))
            path = self.folder / self.key((first + k,) + rest)
            parent = path.parent
            parent.mkdir(parents=True, exist_ok=True)  # a folder per chunk with zarr's default "/" keys
            tmp = parent / f".{path.name}.{uuid.uuid4().hex}.partial"  # unique, as zarr's own
            try:
                with open(tmp, "wb") as f:
                    written += f.write(encoded)
                os.replace(tmp, path)
            except BaseException:  # a full disk, Ctrl-C: no partial file left behind
                tmp.unlink(missing_ok=True)
                raise
        return written


def write_frames(array, start: int, data: np.ndarray, chunks: ChunkWriter | None = None) -> None:
    """``array[start : start + len(data)] = data``, its whole chunks through a :class:`ChunkWriter`.

    Parameters
    ----------
    array : a ``zarr.Array`` holding at least ``start + len(data)`` frames along its first axis
    start : first frame to write
    data : (n, ...) frames, of the array's dtype and trailing shape
    chunks : the array's writer (:meth:`ChunkWriter.for_array`), or None to make one here

    The frames before the first whole chunk and after the last (chunks shared with frames outside
    ``data``) are written by zarr, which reads such a chunk, merges and rewrites it; so is everything when
    the array is not one :class:`ChunkWriter` reproduces.
    """
    stop = start + len(data)
    c = int(array.chunks[0])
    lo, hi = -(-start // c) * c, stop // c * c
    if lo < hi and chunks is None:
        chunks = ChunkWriter.for_array(array)
    fits = 0 <= start and stop <= array.shape[0]  # else as zarr does it (no chunk file past the array)
    if lo >= hi or chunks is None or chunks.chunk_shape[0] != c or data.dtype != chunks.dtype or not fits:
        array[start:stop] = data
        return
    if start < lo:
        array[start:lo] = data[: lo - start]
    chunks.write(lo // c, data[lo - start : hi - start])
    if hi < stop:
        array[hi:stop] = data[hi - start :]
