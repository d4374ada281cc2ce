"""quatrig.dataset.build: features equal per-file quatrig.load(...).fk(), the same store on every scheduler,
bad files recorded with file:line, settings checked, nothing overwritten by accident."""

from __future__ import annotations

import importlib.util
import re

import numpy as np
import pytest
from dataset_helpers import assert_same_store, manifest_core

import quatrig
from quatrig import dataset
from quatrig.anim import contacts
from quatrig.errors import FormatError, QuatrigError
from quatrig.quat import rotate, to_matrix


@pytest.fixture(scope="module")
def store32(humanoid_set, tmp_path_factory):
    """Every feature, float32 (the default), in this process, for 30 of the files."""
    out = tmp_path_factory.mktemp("store32") / "h.zarr"
    dataset.build(humanoid_set["files"][:30], out, "all", workers=1)
    return out


def _check_against_fk(ds, i, exact_dtype, every_feature: bool = True) -> None:
    row = ds.info(i)
    clip = quatrig.load(row["path"])
    w = clip.fk()
    item = ds[i]
    cast = (lambda a: a) if exact_dtype == np.float64 else (lambda a: np.asarray(a, dtype=exact_dtype))
    assert row["frames"] == len(clip) and row["fps"] == clip.fps
    assert np.array_equal(item["local_rotations"], cast(clip.rotations))
    assert np.array_equal(item["world_positions"], cast(w.positions))
    assert np.array_equal(item["world_rotations"], cast(w.rotations))
    if not every_feature:
        return
    assert np.array_equal(item["velocities"], cast(np.gradient(w.positions, 1.0 / clip.fps, axis=0)))
    assert np.array_equal(item["contacts"], contacts(clip).mask)
    m = to_matrix(clip.rotations)  # Zhou et al.: the first two columns of R (v' = R v)
    six = np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)
    tol = 1e-12 if exact_dtype == np.float64 else 1e-6
    assert np.allclose(item["rot6d"], six, atol=tol, rtol=0)
    root = item["root"]
    p = w.positions[:, 0]
    assert np.array_equal(root[:, :3], cast(np.stack([p[:, 0], p[:, 2], p[:, 1]], axis=-1)))
    fwd = rotate(w.rotations[:, 0], np.array([0.0, 0.0, 1.0]))
    h = root[:, 3].astype(np.float64)
    horiz = np.hypot(fwd[:, 0], fwd[:, 2])
    assert np.allclose(np.sin(h) * horiz, fwd[:, 0], atol=tol) and np.allclose(np.cos(h) * horiz, fwd[:, 2], atol=tol)
    assert np.all(np.abs(np.diff(h)) < np.pi)  # unwrapped
    sk = ds.skeleton(i)
    assert sk.names == clip.skeleton.names and np.array_equal(sk.offsets, clip.skeleton.offsets)


def test_every_clip_equals_load_and_fk_float64(store64, humanoid_set):
    out, report = store64
    ds = dataset.open(out)
    n_bad = len(humanoid_set["broken"])
    assert report.ok == len(ds) == len(humanoid_set["files"]) - n_bad and report.errors == n_bad
    assert ds.complete and ds.features == tuple(dataset.FEATURES)
    assert [r["path"] for r in ds.manifest] == sorted(humanoid_set["files"])  # manifest order: by path
    for i in range(len(ds)):  # every clip: FK features; every 4th: all of them (contacts detection is slow)
        _check_against_fk(ds, i, np.float64, every_feature=i % 4 == 0)
    assert len({r["fps"] for r in ds.manifest if r["status"] == "ok"}) == 4  # several frame rates


def test_float32_is_the_cast_of_the_same_numbers(store32):
    ds = dataset.open(store32)
    for i in range(0, len(ds), 3):
        _check_against_fk(ds, i, np.float32)


def test_broken_files_recorded_with_file_and_line(store64, humanoid_set):
    out, _ = store64
    rows = {r["path"]: r for r in dataset.open(out).manifest}
    assert humanoid_set["broken"]
    for path, how in humanoid_set["broken"].items():
        r = rows[path]
        assert r["status"] == "error" and r["error_type"] == "FormatError", (how, r)
        assert re.match(re.escape(path) + r":\d+(:\d+)?: ", r["error"]), r["error"]
        with pytest.raises(FormatError) as exc:
            quatrig.load(path)
        # the reader's own error, less its hint for loading a truncated file alone (a build has no such option)
        assert str(exc.value).replace("; strict=False loads them)", ")") == r["error"]
        assert "strict=False" not in r["error"]
    assert sum(r["status"] == "error" for r in rows.values()) == len(humanoid_set["broken"])


def test_stats_are_the_mean_and_std_of_every_frame(store64):
    ds = dataset.open(store64[0])
    (key,) = ds.stats
    for name in ds.features:
        x = np.concatenate([ds[i][name] for i in range(len(ds))]).astype(np.float64)
        s = ds.stats[key][name]
        assert s["count"] == len(x)
        assert np.allclose(s["mean"], x.mean(axis=0), rtol=1e-12, atol=1e-12)
        assert np.allclose(s["std"], x.std(axis=0), rtol=1e-9, atol=1e-12)
    import zarr

    attrs = zarr.open_group(str(store64[0]), mode="r")[key].attrs["stats"]
    assert np.array_equal(np.array(attrs["world_positions"]["mean"]), ds.stats[key]["world_positions"]["mean"])


def test_pool_builds_the_same_store(store64, humanoid_set, tmp_path):
    out = tmp_path / "pool.zarr"
    report = dataset.build(humanoid_set["dir"], out, "all", workers=2, dtype="float64")
    assert report.scheduler.startswith("pool of 2")
    assert_same_store(store64[0], out)


@pytest.fixture(scope="module")
def corpus_store(corpus_set, tmp_path_factory):
    """The corpus-made set (several skeletons), three features, in this process."""
    out = tmp_path_factory.mktemp("corpus_store") / "c.zarr"
    dataset.build(corpus_set["dir"], out, FEW, workers=1)
    return out


FEW = ["local_rotations", "world_positions", "contacts"]


@pytest.fixture
def dask_case(request, humanoid_set, tmp_path):
    """(sources, the same built in one process): the corpus-made set, else 20 humanoid files."""
    try:
        return request.getfixturevalue("corpus_set")["dir"], request.getfixturevalue("corpus_store")
    except pytest.skip.Exception:
        src = humanoid_set["files"][:20]
        one = tmp_path / "one.zarr"
        dataset.build(src, one, FEW, workers=1)
        return src, one


def test_dask_local_cluster_builds_the_same_store(dask_case, tmp_path):
    pytest.importorskip("distributed")
    src, one = dask_case
    out = tmp_path / "dask.zarr"
    report = dataset.build(src, out, FEW, scheduler="local", workers=2)
    assert report.scheduler == "dask (2 workers)" and report.processed == report.sources
    assert_same_store(one, out)


def test_mixed_skeletons_get_one_group_each(corpus_set, corpus_store):
    ds = dataset.open(corpus_store)
    assert len(ds.skeletons) > 3 and ds.stats.keys() == ds.skeletons.keys()
    for i in range(0, len(ds), 5):
        clip = quatrig.load(ds.info(i)["path"])
        sk = ds.skeleton(i)
        assert sk.names == clip.skeleton.names and np.array_equal(sk.parents, clip.skeleton.parents)
        assert np.array_equal(sk.offsets, clip.skeleton.offsets)
        assert np.array_equal(ds[i]["world_positions"], clip.fk().positions.astype(np.float32))
        assert ds[i]["contacts"].shape == (len(clip), len(quatrig.anim.foot_joints(clip.skeleton)))
    errors = [r for r in ds.manifest if r["status"] == "error"]
    assert len(errors) == len(corpus_set["broken"])


def test_resample_to_one_rate(humanoid_set, tmp_path):
    src = humanoid_set["files"][:12]
    out = tmp_path / "r.zarr"
    dataset.build(src, out, "world_positions", fps=50, workers=1, dtype="float64")
    ds = dataset.open(out)
    for i in range(len(ds)):
        row = ds.info(i)
        clip = quatrig.load(row["path"])
        expect = clip if clip.fps == 50 else clip.resample(50)
        assert row["fps"] == 50 and row["source_fps"] == clip.fps and row["source_frames"] == len(clip)
        assert np.array_equal(ds[i]["world_positions"], expect.fk().positions)


def test_strict_stops_at_the_first_bad_file(humanoid_set, tmp_path):
    bad = sorted(humanoid_set["broken"])[0]
    files = humanoid_set["files"]
    k = files.index(bad)
    src = files[max(0, k - 3) : k + 4]
    out = tmp_path / "s.zarr"
    with pytest.raises(FormatError, match=re.escape(bad) + r":\d+") as e:
        dataset.build(src, out, workers=1, strict=True)
    assert e.value.path == bad and e.value.line is not None and str(e.value).startswith(f"{bad}:{e.value.line}")
    rows = {r["path"]: r for r in dataset.open(out).manifest}
    assert rows[bad]["status"] == "error"
    assert all(rows[p]["status"] == "ok" for p in src[: src.index(bad)])
    assert all(rows[p]["status"] == "pending" for p in src[src.index(bad) + 1 :])


def test_settings_of_an_existing_store_are_checked(humanoid_set, tmp_path):
    src = humanoid_set["files"][:5]
    out = tmp_path / "x.zarr"
    dataset.build(src, out, "world_positions", workers=1)
    with pytest.raises(QuatrigError, match="features"):
        dataset.build(src, out, "root", workers=1)
    report = dataset.build(src, out, "root", workers=1, overwrite=True)
    assert report.processed == 5 and dataset.open(out).features == ("root",)


def test_a_folder_that_is_not_a_dataset_is_never_touched(humanoid_set, tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    for overwrite in (False, True):
        with pytest.raises(QuatrigError, match="not a quatrig dataset"):
            dataset.build(humanoid_set["files"][:2], d, workers=1, overwrite=overwrite)
    assert (d / "notes.txt").read_text() == "keep me"


def test_bad_arguments_are_named(humanoid_set, tmp_path):
    src = humanoid_set["files"][:2]
    with pytest.raises(QuatrigError, match="unknown feature 'speed'"):
        dataset.build(src, tmp_path / "a.zarr", "speed")
    with pytest.raises(QuatrigError, match="no such file"):
        dataset.build(tmp_path / "missing.bvh", tmp_path / "a.zarr")
    with pytest.raises(QuatrigError, match="stride: needs a window"):
        dataset.build(src, tmp_path / "a.zarr", stride=3)
    with pytest.raises(QuatrigError, match="scheduler"):
        dataset.build(src, tmp_path / "a.zarr", scheduler="nowhere")
    with pytest.raises(QuatrigError, match="not a quatrig dataset"):
        dataset.open(tmp_path)


def test_retarget_onto_one_skeleton(humanoid_set, tmp_path):
    from quatrig.figures import humanoid

    src = humanoid_set["files"][:4]
    out = tmp_path / "t.zarr"
    if importlib.util.find_spec("quatrig.retarget") is None:
        with pytest.raises(QuatrigError, match="quatrig.retarget"):
            dataset.build(src, out, skeleton=humanoid())
        return
    dataset.build(src, out, "world_positions", skeleton=humanoid(), workers=1)
    ds = dataset.open(out)
    assert len(ds.skeletons) == 1 and len(ds) == 4
    assert all(np.isfinite(ds[i]["world_positions"]).all() for i in range(len(ds)))


def test_import_quatrig_loads_neither_zarr_nor_dask():
    import subprocess
    import sys

    from dataset_helpers import child_env

    code = ("import sys, quatrig, quatrig.dataset, quatrig.cli.main; quatrig.cli.main.build_parser(); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('zarr', 'dask', 'distributed')]; "
            "assert not bad, bad")  # fmt: skip
    res = subprocess.run([sys.executable, "-c", code], env=child_env(), capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr


def test_manifest_rows_say_everything(store64):
    rows = manifest_core(store64[0])
    ok = next(r for r in rows if r["status"] == "ok")
    for key in ("path", "size", "hash", "status", "error", "frames", "fps", "skeleton", "slot", "start", "stop"):
        assert key in ok
    assert ok["hash"].startswith("sha256:") and ok["hash"] == dataset.file_hash(ok["path"])


def test_pool_after_parallel_numba_in_this_process(humanoid_set, tmp_path, monkeypatch):
    """The pool's workers come from a forkserver, not forked from this process: OpenMP-parallel numba code run
    here first (GNU OpenMP aborts children forked after it) does not break them."""
    from quatrig._kernels import numba_enabled
    from quatrig.io import bvh
    from quatrig.io.bvh import _numbers

    if not numba_enabled():
        pytest.skip("numba disabled")
    monkeypatch.setattr(_numbers, "PARALLEL_MIN_BYTES", 1 << 12)
    monkeypatch.setattr(_numbers, "NUMBA_MIN_BYTES", 1 << 10)
    big = quatrig.load(humanoid_set["files"][0])
    sk = big.skeleton
    many = quatrig.FrameClip(sk, np.tile(big.rotations, (40, 1, 1)), np.tile(big.translations, (40, 1, 1)), fps=30)
    text = bvh.to_text(many)
    assert len(bvh.read(text)) == len(many)  # threaded scan and FK in this process
    many.fk()
    from quatrig.dataset._build import _pool_context

    assert _pool_context().get_start_method() in ("forkserver", "spawn")
    report = dataset.build(humanoid_set["files"][:6], tmp_path / "f.zarr", workers=2)
    assert report.processed == 6 and report.scheduler.startswith("pool")
