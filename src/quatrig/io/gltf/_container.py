"""The GLB container: a 12-byte header, a JSON chunk and an optional BIN chunk.

Parsing checks every length against the bytes actually present before using it.
"""

from __future__ import annotations

import struct

from ...errors import FormatError

__all__ = ["pack_glb", "unpack_glb", "GLB_MAGIC", "CHUNK_JSON", "CHUNK_BIN"]

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942


def pack_glb(json_bytes: bytes, bin_bytes: bytes | None) -> bytes:
    """A GLB file from JSON text and a binary buffer (each padded to 4 bytes: spaces / zeros).

    Examples
    --------
    >>> data = pack_glb(b'{"asset":{"version":"2.0"}}', b"abc")
    >>> len(data) % 4, data[:4]
    (0, b'glTF')
    >>> unpack_glb(data)[1]
    b'abc\\x00'
    """
    j = json_bytes + b" " * (-len(json_bytes) % 4)
    parts = [struct.pack("<II", len(j), CHUNK_JSON), j]
    if bin_bytes is not None:
        b = bin_bytes + b"\0" * (-len(bin_bytes) % 4)
        parts += [struct.pack("<II", len(b), CHUNK_BIN), b]
    body = b"".join(parts)
    return struct.pack("<4sII", GLB_MAGIC, 2, 12 + len(body)) + body


def unpack_glb(data: bytes, path: str | None = None) -> tuple[bytes, bytes | None]:
    """(JSON chunk, BIN chunk or None) of a GLB file; FormatError on any inconsistency.

    Unknown chunk types after the JSON chunk are skipped, as the spec says.
    """

    def bad(msg: str) -> FormatError:
        return FormatError(msg, path=path)

    if len(data) < 12:
        raise bad(f"truncated GLB: expected a 12-byte header, found {len(data)} bytes")
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != GLB_MAGIC:
        raise bad(f"not a GLB file: expected magic b'glTF', found {magic!r}")
    if version != 2:
        raise bad(f"unsupported GLB version: expected 2, found {version}")
    if length > len(data):
        raise bad(f"truncated GLB: header says {length} bytes, the file has {len(data)}")
    if length < len(data):
        raise bad(f"GLB length mismatch: header says {length} bytes, the file has {len(data)}")
    pos = 12
    json_chunk: bytes | None = None
    bin_chunk: bytes | None = None
    k = 0
    while pos < length:
        if length - pos < 8:
            raise bad(f"truncated GLB: chunk {k} header at byte {pos} needs 8 bytes, {length - pos} left")
        clen, ctype = struct.unpack_from("<II", data, pos)
        pos += 8
        if clen > length - pos:
            raise bad(f"GLB chunk {k} says {clen} bytes but only {length - pos} are left in the file")
        chunk = data[pos : pos + clen]
        pos += clen
        if k == 0:
            if ctype != CHUNK_JSON:
                raise bad(f"the first GLB chunk must be JSON (0x4E4F534A), found type 0x{ctype:08X}")
            json_chunk = chunk
        elif ctype == CHUNK_BIN:
            if k != 1:
                raise bad(f"the BIN chunk must be the second chunk, found it as chunk {k}")
            bin_chunk = chunk
        elif ctype == CHUNK_JSON:
            raise bad(f"GLB chunk {k} is a second JSON chunk")
        k += 1
    if json_chunk is None:
        raise bad("GLB has no JSON chunk")
    return json_chunk, bin_chunk
