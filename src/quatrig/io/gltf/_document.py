"""A checked view of a glTF JSON document and its binary buffers.

Every getter validates type and range and raises :class:`~quatrig.FormatError`
with the JSON pointer of the offending value (``/accessors/3/count``).
Buffers are read only from the GLB BIN chunk, base64 ``data:`` URIs, or files
inside the glTF file's own folder; every length is checked against the bytes
actually there before an array is made.

We parse the JSON ourselves instead of through ``pygltflib.GLTF2.from_dict``:
that coerces wrong types silently ("3" → 3), fills in missing required fields
(``asset.version``) and raises bare TypeError/AttributeError on malformed input,
so it cannot point at the bad value.  pygltflib is used for writing.
"""

from __future__ import annotations

import base64
import binascii
import math
import os
import re
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ...errors import FormatError

__all__ = ["Document", "COMPONENT_TYPES", "TYPE_SIZES"]

#: componentType → (numpy little-endian dtype, bytes)
COMPONENT_TYPES = {
    5120: (np.dtype("<i1"), 1),
    5121: (np.dtype("<u1"), 1),
    5122: (np.dtype("<i2"), 2),
    5123: (np.dtype("<u2"), 2),
    5125: (np.dtype("<u4"), 4),
    5126: (np.dtype("<f4"), 4),
}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")
#: accessors without a bufferView are zeros (a broadcast view, no memory); refuse ones whose values as
#: float64/int64 would take more than this many bytes (they are read by whatever uses them)
MAX_IMPLICIT_BYTES = 64 << 20
#: all accessors materialized from one file may take at most this many bytes (as float64/int64) plus
#: 16 × their buffers' size: aliasing accessors cannot multiply a small file into a huge allocation
MAX_ACCESSOR_BYTES = 64 << 20


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) and math.isfinite(v)


class Document:
    """The parsed JSON of a glTF file plus its buffers, with checked access."""

    def __init__(self, js: dict, bin_chunk: bytes | None, base_dir: Path | None, path: str | None) -> None:
        self.js = js
        self.bin_chunk = bin_chunk
        self.base_dir = base_dir
        self.path = path
        self._buffers: dict[int, bytes] = {}
        self._accessors: dict[int, np.ndarray] = {}
        self._arrays: dict[str, list] = {}
        self._accessor_bytes = 0
        #: how many times a top-level array was checked (once each; the tests count this)
        self.array_checks = 0
        if not isinstance(js, dict):
            raise self.error(f"expected a JSON object at the top level, found {type(js).__name__}", "")
        asset = self.obj(js, "asset", "", required=True)
        version = self.get(asset, "version", "/asset", str, required=True)
        if not re.match(r"^2\.\d+$", version):
            raise self.error(f"expected glTF version 2.x, found {version!r}", "/asset/version")
        minv = self.get(asset, "minVersion", "/asset", str)
        if minv is not None and minv not in ("2.0",):
            raise self.error(f"file needs glTF {minv}; this reader knows 2.0", "/asset/minVersion")

    # ---------------------------------------------------------------- checked JSON access
    def error(self, message: str, pointer: str) -> FormatError:
        return FormatError(message, path=self.path, pointer=pointer or "/")

    def array(self, key: str) -> list:
        """A top-level array such as ``nodes`` ([] when absent); every item must be an object.

        Checked on the first call and cached, so lookups stay O(1) on files with many objects.
        """
        cached = self._arrays.get(key)
        if cached is not None:
            return cached
        self.array_checks += 1
        v = self.js.get(key, [])
        if not isinstance(v, list):
            raise self.error(f"expected an array, found {type(v).__name__}", f"/{key}")
        for i, item in enumerate(v):
            if not isinstance(item, dict):
                raise self.error(f"expected an object, found {type(item).__name__}", f"/{key}/{i}")
        self._arrays[key] = v
        return v

    def item(self, key: str, index: int, pointer: str) -> dict:
        """``js[key][index]``; ``pointer`` names the reference for the error."""
        arr = self.array(key)
        if not _is_int(index) or not 0 <= index < len(arr):
            raise self.error(f"expected an index into /{key} (0..{len(arr) - 1}), found {index!r}", pointer)
        return arr[index]

    def obj(self, parent: dict, key: str, ptr: str, required: bool = False) -> dict | None:
        v = parent.get(key)
        if v is None:
            if required:
                raise self.error(f"missing required object {key!r}", ptr)
            return None
        if not isinstance(v, dict):
            raise self.error(f"expected an object, found {type(v).__name__}", f"{ptr}/{key}")
        return v

    def get(self, parent: dict, key: str, ptr: str, kind, required: bool = False, default=None):
        """A scalar field: kind is str, bool, 'int' (≥ 0 unless said), 'number' or 'int+' (≥ 1)."""
        v = parent.get(key)
        where = f"{ptr}/{key}"
        if v is None:
            if required:
                raise self.error(f"missing required property {key!r}", ptr)
            return default
        if kind is str or kind is bool:
            if not isinstance(v, kind):
                raise self.error(f"expected a {kind.__name__}, found {v!r}", where)
        elif kind in ("int", "int+"):
            if not _is_int(v) or v < (1 if kind == "int+" else 0):
                raise self.error(f"expected an integer ≥ {1 if kind == 'int+' else 0}, found {v!r}", where)
        elif kind == "number":
            if not _is_number(v):
                raise self.error(f"expected a finite number, found {v!r}", where)
        return v

    def index(self, parent: dict, key: str, ptr: str, collection: str, required: bool = False) -> int | None:
        """An index into a top-level array, range-checked."""
        v = parent.get(key)
        if v is None:
            if required:
                raise self.error(f"missing required index {key!r}", ptr)
            return None
        n = len(self.array(collection))
        if not _is_int(v) or not 0 <= v < n:
            raise self.error(f"expected an index into /{collection} (0..{n - 1}), found {v!r}", f"{ptr}/{key}")
        return v

    def numbers(self, parent: dict, key: str, ptr: str, n: int, default=None) -> np.ndarray | None:
        """A fixed-length array of finite numbers (translation, rotation, matrix …).

        Parameters
        ----------
        parent : dict
            The JSON object holding ``key``; ``ptr`` is its JSON pointer.
        n : int
            Required length (3 for translation, 4 for rotation, 16 for matrix).
        default : array_like, optional
            Returned (as float64) when ``key`` is absent; None then gives None.

        Returns
        -------
        (n,) float64 ndarray or None

        Examples
        --------
        >>> doc = Document({"asset": {"version": "2.0"}}, None, None, "x.gltf")
        >>> doc.numbers({"translation": [1, 2, 3]}, "translation", "/nodes/0", 3)
        array([1., 2., 3.])
        >>> doc.numbers({}, "rotation", "/nodes/0", 4, default=[0, 0, 0, 1]).shape
        (4,)
        """
        v = parent.get(key)
        if v is None:
            return None if default is None else np.asarray(default, dtype=np.float64)
        if not isinstance(v, list) or len(v) != n or not all(_is_number(x) for x in v):
            raise self.error(f"expected an array of {n} finite numbers, found {_short(v)}", f"{ptr}/{key}")
        return np.asarray(v, dtype=np.float64)

    def indices(self, parent: dict, key: str, ptr: str, collection: str) -> list[int]:
        """An array of distinct indices into a top-level array ([] when absent).

        Returns
        -------
        list of int
            Each in 0..len(js[collection]) − 1, none repeated.

        Examples
        --------
        >>> doc = Document({"asset": {"version": "2.0"}, "nodes": [{}, {}, {}]}, None, None, "x.gltf")
        >>> doc.indices({"children": [2, 0]}, "children", "/nodes/1", "nodes")
        [2, 0]
        """
        v = parent.get(key, [])
        n = len(self.array(collection))
        if not isinstance(v, list):
            raise self.error(f"expected an array of indices, found {_short(v)}", f"{ptr}/{key}")
        seen = set()
        for k, x in enumerate(v):
            if not _is_int(x) or not 0 <= x < n:
                raise self.error(f"expected an index into /{collection} (0..{n - 1}), found {x!r}", f"{ptr}/{key}/{k}")
            if x in seen:
                raise self.error(f"index {x} is listed twice", f"{ptr}/{key}/{k}")
            seen.add(x)
        return list(v)

    # ---------------------------------------------------------------- buffers
    def buffer(self, i: int) -> bytes:
        """The bytes of buffer i (exactly ``byteLength`` of them)."""
        if i in self._buffers:
            return self._buffers[i]
        ptr = f"/buffers/{i}"
        b = self.item("buffers", i, ptr)
        length = self.get(b, "byteLength", ptr, "int+", required=True)
        uri = self.get(b, "uri", ptr, str)
        if uri is None:
            if i != 0 or self.bin_chunk is None:
                raise self.error("buffer has no uri and there is no GLB BIN chunk for it", ptr)
            data = self.bin_chunk
            if len(data) < length:
                raise self.error(f"byteLength is {length} but the GLB BIN chunk has {len(data)} bytes", ptr)
        elif uri.startswith("data:"):
            data = self._data_uri(uri, f"{ptr}/uri")
            if len(data) < length:
                raise self.error(f"byteLength is {length} but the data URI holds {len(data)} bytes", ptr)
        else:
            data = self._external(uri, length, f"{ptr}/uri")
        self._buffers[i] = data[:length]
        return self._buffers[i]

    def _data_uri(self, uri: str, ptr: str) -> bytes:
        head, sep, payload = uri.partition(",")
        if not sep or not head.endswith(";base64"):
            raise self.error("expected a base64 data URI ('data:<type>;base64,…')", ptr)
        try:
            return base64.b64decode(payload, validate=True)
        except (binascii.Error, ValueError):
            raise self.error("data URI is not valid base64", ptr) from None

    def _external(self, uri: str, length: int | None, ptr: str) -> bytes:
        if _SCHEME.match(uri):
            raise self.error(f"unsupported URI scheme in {uri[:40]!r}: only relative file names and base64 "
                             "data: URIs are read", ptr)  # fmt: skip
        rel = unquote(uri)
        if "\0" in rel or rel.startswith(("/", "\\")) or _SCHEME.match(rel) or os.path.isabs(rel):
            raise self.error(f"absolute file paths are not read: {uri[:60]!r}", ptr)
        if self.base_dir is None:
            raise self.error(f"external buffer {uri[:60]!r} cannot be read without the file's folder", ptr)
        base = self.base_dir.resolve()
        target = (base / rel).resolve()
        if not target.is_relative_to(base):
            raise self.error(f"buffer file {uri[:60]!r} lies outside the glTF file's folder; not read", ptr)
        if not target.is_file():
            raise self.error(f"buffer file {uri[:60]!r} not found beside the glTF file", ptr)
        size = target.stat().st_size
        if length is None:
            length = size
        if size < length:
            raise self.error(f"byteLength is {length} but {rel!r} has {size} bytes", ptr)
        with open(target, "rb") as f:
            return f.read(length)

    def image_bytes(self, i: int, pointer: str) -> tuple[bytes, str]:
        """The encoded bytes of image i and their JSON pointer (bufferView, data: URI or a file beside the glTF).

        Parameters
        ----------
        i : int
            Index into ``images`` (range-checked here; ``pointer`` names the reference).

        Returns
        -------
        data : bytes
        where : str
            JSON pointer of the image.
        """
        ptr = f"/images/{i}"
        img = self.item("images", i, pointer)
        bvi = self.index(img, "bufferView", ptr, "bufferViews")
        uri = self.get(img, "uri", ptr, str)
        if bvi is not None:
            data, start, _ = self.buffer_view(bvi, f"{ptr}/bufferView")
            return data[start:], ptr
        if uri is None:
            raise self.error("an image needs a uri or a bufferView", ptr)
        if uri.startswith("data:"):
            return self._data_uri(uri, f"{ptr}/uri"), ptr
        return self._external(uri, None, f"{ptr}/uri"), ptr

    def spend(self, nbytes: int, pointer: str) -> None:
        """Count ``nbytes`` about to be allocated (decoded images, derived arrays) against the file's budget."""
        self._spend(nbytes, pointer)

    def buffer_view(self, k: int, pointer: str) -> tuple[bytes, int, int | None]:
        """The bytes of bufferView k, its range checked against its buffer.

        Returns
        -------
        data : bytes
            Exactly ``byteLength`` bytes.
        start : int
            Offset of the view in ``data`` (always 0).
        stride : int or None
            ``byteStride`` (a multiple of 4 in 4..252) or None when tightly packed.
        """
        ptr = f"/bufferViews/{k}"
        bv = self.item("bufferViews", k, pointer)
        bi = self.index(bv, "buffer", ptr, "buffers", required=True)
        off = self.get(bv, "byteOffset", ptr, "int", default=0)
        length = self.get(bv, "byteLength", ptr, "int+", required=True)
        stride = self.get(bv, "byteStride", ptr, "int")
        if stride is not None and not (4 <= stride <= 252 and stride % 4 == 0):
            raise self.error(f"expected byteStride a multiple of 4 in 4..252, found {stride}", f"{ptr}/byteStride")
        data = self.buffer(bi)
        if off + length > len(data):
            raise self.error(f"bufferView bytes {off}..{off + length} lie outside buffer {bi} "
                             f"({len(data)} bytes)", ptr)  # fmt: skip
        return data[off : off + length], 0, stride

    # ---------------------------------------------------------------- accessors
    def accessor_info(self, i: int, pointer: str) -> dict:
        ptr = f"/accessors/{i}"
        a = self.item("accessors", i, pointer)
        ctype = self.get(a, "componentType", ptr, "int", required=True)
        if ctype not in COMPONENT_TYPES:
            raise self.error(f"expected componentType one of {sorted(COMPONENT_TYPES)}, found {ctype}",
                             f"{ptr}/componentType")  # fmt: skip
        gl_type = self.get(a, "type", ptr, str, required=True)
        if gl_type not in TYPE_SIZES:
            raise self.error(f"expected type one of {list(TYPE_SIZES)}, found {gl_type!r}", f"{ptr}/type")
        count = self.get(a, "count", ptr, "int+", required=True)
        return {"componentType": ctype, "type": gl_type, "count": count,
                "normalized": bool(self.get(a, "normalized", ptr, bool, default=False))}  # fmt: skip

    def accessor(self, i: int, pointer: str) -> np.ndarray:
        """Accessor i as a (count, components) array: float64 for float or normalized data, else int64.

        Parameters
        ----------
        i : int
            Accessor index (range-checked by the caller through :meth:`index`).
        pointer : str
            JSON pointer of the reference, for errors about the index itself.

        Returns
        -------
        (count, components) ndarray, read-only
            components = 1, 2, 3, 4, 4, 9, 16 for SCALAR … MAT4 (matrices column-major, flattened).
            Normalized integers are mapped to [0, 1] (unsigned) or [−1, 1] (signed): x / (2^bits − 1)
            or max(x / (2^(bits−1) − 1), −1).  An accessor without a bufferView is a zero broadcast view.
            Cached: a second call returns the same array.

        Raises
        ------
        FormatError
            Range, stride, count, sparse, non-finite or allocation-budget problems, with the pointer.
        """
        if i in self._accessors:
            return self._accessors[i]
        ptr = f"/accessors/{i}"
        info = self.accessor_info(i, pointer)
        a = self.array("accessors")[i]
        dtype, csize = COMPONENT_TYPES[info["componentType"]]
        ncomp = TYPE_SIZES[info["type"]]
        count = info["count"]
        if info["type"] in ("MAT2", "MAT3") and csize < 4 or info["type"] == "MAT3" and csize == 2:
            raise self.error(f"{info['type']} accessors of {csize}-byte components (padded columns) are not supported",
                             ptr)  # fmt: skip
        elem = ncomp * csize
        bvi = self.index(a, "bufferView", ptr, "bufferViews")
        off = self.get(a, "byteOffset", ptr, "int", default=0)
        if info["normalized"] and dtype.kind == "f":
            raise self.error("normalized is only for integer components", f"{ptr}/normalized")
        out_dtype = np.dtype(np.float64) if info["normalized"] or dtype.kind == "f" else np.dtype(np.int64)
        sparse = self.obj(a, "sparse", ptr)
        out_bytes = count * ncomp * 8
        if bvi is None:
            if out_bytes > MAX_IMPLICIT_BYTES:
                raise self.error(f"accessor without a bufferView claims {count} × {info['type']} "
                                 f"({out_bytes >> 20} MB as float64); refusing to allocate", ptr)  # fmt: skip
            if sparse is None:  # all zeros: a read-only broadcast view costs no memory
                out = np.broadcast_to(np.zeros((1, ncomp), dtype=out_dtype), (count, ncomp))
                self._accessors[i] = out
                return out
            self._spend(out_bytes + count * elem, ptr)
            arr = np.zeros((count, ncomp), dtype=dtype)
        else:
            data, start, stride = self.buffer_view(bvi, f"{ptr}/bufferView")
            stride = stride or elem
            if stride < elem:
                raise self.error(f"byteStride {stride} is smaller than one element ({elem} bytes)", ptr)
            need = off + stride * (count - 1) + elem
            if need > len(data):
                raise self.error(f"accessor needs {need} bytes ({count} × {info['type']} from byte {off}) but "
                                 f"bufferView {bvi} has {len(data)}", ptr)  # fmt: skip
            self._spend(out_bytes + count * elem, ptr)
            arr = np.ndarray((count, ncomp), dtype=dtype, buffer=data, offset=start + off,
                             strides=(stride, csize)).copy()  # fmt: skip
        if sparse is not None:
            arr = self._apply_sparse(arr, sparse, f"{ptr}/sparse", dtype, ncomp)
        if info["normalized"]:
            bits = dtype.itemsize * 8
            out = arr.astype(np.float64) / (2 ** (bits - 1) - 1 if dtype.kind == "i" else 2**bits - 1)
            out = np.maximum(out, -1.0)
        elif dtype.kind == "f":
            out = arr.astype(np.float64)
            if not np.all(np.isfinite(out)):
                raise self.error("accessor contains NaN or infinity", ptr)
        else:
            out = arr.astype(np.int64)
        out.flags.writeable = False
        self._accessors[i] = out
        return out

    def _spend(self, nbytes: int, ptr: str) -> None:
        """Count bytes about to be allocated for accessors against the file's budget."""
        budget = MAX_ACCESSOR_BYTES + 16 * sum(len(b) for b in self._buffers.values())
        if self._accessor_bytes + nbytes > budget:
            raise self.error(f"the accessors read so far would take {(self._accessor_bytes + nbytes) >> 20} MB, "
                             f"more than the file's size justifies ({budget >> 20} MB); refusing to allocate",
                             ptr)  # fmt: skip
        self._accessor_bytes += nbytes

    def _apply_sparse(self, arr, sparse: dict, ptr: str, dtype, ncomp: int) -> np.ndarray:
        n = self.get(sparse, "count", ptr, "int+", required=True)
        if n > len(arr):
            raise self.error(f"sparse count {n} exceeds the accessor count {len(arr)}", f"{ptr}/count")
        ind = self.obj(sparse, "indices", ptr, required=True)
        val = self.obj(sparse, "values", ptr, required=True)
        ictype = self.get(ind, "componentType", f"{ptr}/indices", "int", required=True)
        if ictype not in (5121, 5123, 5125):
            raise self.error(f"expected sparse index componentType 5121, 5123 or 5125, found {ictype}",
                             f"{ptr}/indices/componentType")  # fmt: skip
        idt, isize = COMPONENT_TYPES[ictype]
        parts = []
        for sub, dt, size, width in ((ind, idt, isize, 1), (val, dtype, dtype.itemsize, ncomp)):
            sp = f"{ptr}/{'indices' if sub is ind else 'values'}"
            bvi = self.index(sub, "bufferView", sp, "bufferViews", required=True)
            off = self.get(sub, "byteOffset", sp, "int", default=0)
            data, start, _ = self.buffer_view(bvi, f"{sp}/bufferView")
            need = off + n * size * width
            if need > len(data):
                raise self.error(f"sparse data needs {need} bytes but bufferView {bvi} has {len(data)}", sp)
            parts.append(np.frombuffer(data, dtype=dt, count=n * width, offset=start + off).reshape(n, width))
        idx = parts[0][:, 0].astype(np.int64)
        if np.any(idx >= len(arr)) or np.any(np.diff(idx) <= 0):
            raise self.error(f"sparse indices must increase strictly and lie in 0..{len(arr) - 1}", f"{ptr}/indices")
        arr = arr.copy()
        arr[idx] = parts[1]
        return arr


def _short(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."
