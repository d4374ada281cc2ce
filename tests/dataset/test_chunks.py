"""Whole chunks written without zarr's machinery (``quatrig.dataset._chunks``) are the files zarr itself writes,
byte for byte; anything the writer does not reproduce exactly goes through zarr."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quatrig.dataset._chunks import ChunkWriter, write_frames
from quatrig.dataset._store import _codec

zarr = pytest.importorskip("zarr", minversion="3")
from zarr.codecs import BloscCodec  # noqa: E402


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _pair(tmp_path: Path, shape, chunks, dtype, **kwargs):
    arrays = []
    for name in ("by_zarr", "by_us"):
        with zarr.config.set({"array.write_empty_chunks": True}):
            arrays.append(zarr.create_array(str(tmp_path / name), shape=shape, chunks=chunks, dtype=dtype,
                                            fill_value=0, **kwargs))  # fmt: skip
    return arrays


def _data(shape, dtype, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if np.dtype(dtype) == bool:
        return rng.random(shape) < 0.3
    x = np.cumsum(rng.normal(size=shape), axis=0)  # smooth, like motion: compresses
    return x.astype(dtype)


@pytest.mark.parametrize(
    ("shape", "chunks", "dtype", "compressors"),
    [
        ((96, 5, 4), (16, 5, 4), "float32", "store"),  # local_rotations
        ((96, 5, 3), (32, 5, 3), "float64", "store"),  # world_positions, float64
        ((80, 2), (16, 2), "int64", "store"),  # clips
        ((64, 2, 5, 3), (16, 2, 5, 3), "float64", "store"),  # moments
        ((64, 4), (16, 4), "bool", "store"),  # contacts
        ((96, 5, 4), (16, 5, 4), "float32", BloscCodec(cname="zstd", clevel=3, shuffle="shuffle")),
        ((96, 7), (16, 7), "float32", BloscCodec(cname="lz4", clevel=1, shuffle="noshuffle", blocksize=4096)),
    ],
)
def test_whole_chunks_are_the_bytes_zarr_writes(tmp_path, shape, chunks, dtype, compressors):
    compressors = _codec(zarr) if compressors == "store" else [compressors]
    by_zarr, by_us = _pair(tmp_path, shape, chunks, dtype, compressors=compressors)
    data = _data(shape, dtype)
    with zarr.config.set({"array.write_empty_chunks": True}):
        by_zarr[:] = data
    writer = ChunkWriter.for_array(by_us)
    assert writer is not None
    c = chunks[0]
    written = writer.write(0, data[: 2 * c]) + writer.write(2, data[2 * c :])
    files_zarr, files_us = _files(tmp_path / "by_zarr"), _files(tmp_path / "by_us")
    assert files_us.keys() == files_zarr.keys() and len(files_us) == shape[0] // c + 1  # + zarr.json
    assert files_us == files_zarr
    assert written == sum(len(b) for k, b in files_us.items() if k != "zarr.json")
    np.testing.assert_array_equal(zarr.open_array(str(tmp_path / "by_us"), mode="r")[:], data)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 100), st.integers(0, 100), st.sampled_from([1, 7, 16]))
def test_write_frames_writes_any_run_of_frames(start, n, c):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        shape = (max(start + n, 1), 3, 4)
        by_zarr, by_us = _pair(Path(d), shape, (c, 3, 4), "float32", compressors=_codec(zarr))
        before = _data(shape, "float32", seed=1)  # what the arrays held: a partial chunk keeps the rest
        with zarr.config.set({"array.write_empty_chunks": True}):
            by_zarr[:] = before
            by_us[:] = before
        data = _data((n, 3, 4), "float32", seed=2)
        with zarr.config.set({"array.write_empty_chunks": True}):
            by_zarr[start : start + n] = data
        write_frames(by_us, start, data)
        np.testing.assert_array_equal(by_us[:], by_zarr[:])
        assert _files(Path(d) / "by_us") == _files(Path(d) / "by_zarr")
        assert not list(Path(d).rglob("*.partial"))


def test_arrays_it_does_not_reproduce_go_through_zarr(tmp_path):
    from zarr.codecs import BytesCodec, ZstdCodec

    data = _data((64, 3), "float32")
    cases = {
        "zstd": dict(compressors=[ZstdCodec(level=1)]),
        "none": dict(compressors=None),
        "big_endian": dict(serializer=BytesCodec(endian="big"), compressors=_codec(zarr)),
        "sharded": dict(shards=(32, 3), compressors=_codec(zarr)),
    }
    for name, kwargs in cases.items():
        chunks = (16, 3)
        a = zarr.create_array(str(tmp_path / name), shape=(64, 3), chunks=chunks, dtype="float32", **kwargs)
        assert ChunkWriter.for_array(a) is None, name
        write_frames(a, 0, data)  # through zarr
        np.testing.assert_array_equal(zarr.open_array(str(tmp_path / name), mode="r")[:], data)
    split = zarr.create_array(str(tmp_path / "split"), shape=(64, 4), chunks=(16, 2), dtype="float32",
                              compressors=_codec(zarr))  # fmt: skip
    assert ChunkWriter.for_array(split) is None  # chunks split a trailing axis
    in_memory = zarr.create_array(zarr.storage.MemoryStore(), shape=(64, 3), chunks=(16, 3), dtype="float32",
                                  compressors=_codec(zarr))  # fmt: skip
    assert ChunkWriter.for_array(in_memory) is None
    write_frames(in_memory, 0, data)
    np.testing.assert_array_equal(in_memory[:], data)


def test_only_whole_chunks_of_the_arrays_dtype(tmp_path):
    a = zarr.create_array(str(tmp_path / "a"), shape=(64, 3), chunks=(16, 3), dtype="float32",
                          compressors=_codec(zarr))  # fmt: skip
    writer = ChunkWriter.for_array(a)
    expected = r"expected whole chunks of shape \(k\*16, 3\) and dtype float32, got \(20, 3\)"
    with pytest.raises(ValueError, match=expected):
        writer.write(0, np.zeros((20, 3), np.float32))
    with pytest.raises(ValueError, match="got \\(16, 3\\) float64"):
        writer.write(0, np.zeros((16, 3)))
    assert not (tmp_path / "a" / "c").exists()


def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    a = zarr.create_array(str(tmp_path / "a"), shape=(32, 3), chunks=(16, 3), dtype="float32",
                          compressors=_codec(zarr))  # fmt: skip
    writer = ChunkWriter.for_array(a)

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr("quatrig.dataset._chunks.os.replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        writer.write(0, np.ones((16, 3), np.float32))
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["zarr.json"]


def test_read_only_out_of_bounds_and_old_numcodecs_go_through_zarr(tmp_path, monkeypatch):
    a = zarr.create_array(str(tmp_path / "a"), shape=(32, 3), chunks=(16, 3), dtype="float32",
                          compressors=_codec(zarr))  # fmt: skip
    ro = zarr.open_array(str(tmp_path / "a"), mode="r")
    assert ChunkWriter.for_array(ro) is None
    with pytest.raises(Exception) as info:  # zarr's own error, not a file written behind its back
        write_frames(ro, 0, np.ones((32, 3), np.float32))
    assert not isinstance(info.value, AssertionError)
    assert not (tmp_path / "a" / "c").exists()
    try:  # past the end: whatever zarr does (it clips the selection), but no chunk file past the array
        write_frames(a, 16, np.ones((32, 3), np.float32))
    except Exception:  # noqa: S110
        pass
    assert not (tmp_path / "a" / "c" / "2").exists() and not (tmp_path / "a" / "c" / "3").exists()

    import numcodecs

    class OldBlosc(numcodecs.Blosc):  # numcodecs < 0.16: no typesize argument (zarr then passes none)
        def __init__(self, cname="lz4", clevel=5, shuffle=1, blocksize=0):
            super().__init__(cname, clevel, shuffle, blocksize)

    monkeypatch.setattr(numcodecs, "Blosc", OldBlosc)
    assert ChunkWriter.for_array(a) is None
    write_frames(a, 0, np.ones((32, 3), np.float32))
    np.testing.assert_array_equal(a[:], 1.0)
