"""Resume and safety: a build killed (SIGKILL), interrupted (SIGINT through the CLI) or losing a pool worker
leaves a store that opens and says what is missing; building again gives the same store as a clean run.
An edited source is redone, an untouched one (same content hash) skipped."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from dataset_helpers import assert_same_store, child_env, manifest_core

import quatrig
from quatrig import dataset
from quatrig.errors import QuatrigError

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

KILLABLE = """
import sys
import quatrig.dataset as d
import quatrig.dataset._build as b
b.FLUSH_SECONDS = 0.05  # commit often: the kill lands between commits, or inside one
d.build(sys.argv[1:-1], sys.argv[-1], "all", workers=1, dtype="float64")
"""


def _manifest(out: Path) -> dict | None:
    try:
        return json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return None


def _wait_for(out: Path, pred, proc, timeout: float = 60.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        m = _manifest(out)
        if m is not None and pred(m):
            return m
        if proc.poll() is not None:
            pytest.fail(f"the build ended before the signal (exit {proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.01)
    pytest.fail("the build made no progress")


def _count(m: dict, status: str) -> int:
    return sum(r["status"] == status for r in m["rows"])


def _same_items_by_path(a, b) -> None:
    """Every ok clip of b is in a, with bit-identical features."""
    index = {(r["path"], r.get("animation")): k for k, r in enumerate(r for r in a.manifest if r["status"] == "ok")}
    for i in range(len(b)):
        row = b.info(i)
        x, y = a[index[(row["path"], row.get("animation"))]], b[i]
        for k in b.features:
            assert np.array_equal(x[k], y[k]), (row["path"], k)


def test_sigkill_midway_then_resume_gives_the_clean_store(humanoid_set, store64, tmp_path):
    src = humanoid_set["files"][:60]
    out, clean = tmp_path / "killed.zarr", tmp_path / "clean.zarr"
    proc = subprocess.Popen([sys.executable, "-c", KILLABLE, *src, str(out)], env=child_env(),
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        _wait_for(out, lambda m: _count(m, "ok") >= 15, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGKILL
    ds = dataset.open(out)  # the store opens and says what is missing
    rows = ds.manifest
    assert not ds.complete and _count({"rows": rows}, "pending") > 0
    assert len(rows) == len(src)
    assert len(ds) == _count({"rows": rows}, "ok") >= 15
    _same_items_by_path(dataset.open(store64[0]), ds)  # what it holds is complete and right
    report = dataset.build(src, out, "all", workers=1, dtype="float64")
    assert report.skipped == sum(r["status"] != "pending" for r in rows)
    assert report.processed == len(rows) - report.skipped and report.pending == 0
    dataset.build(src, clean, "all", workers=1, dtype="float64")
    assert_same_store(clean, out)  # bit-identical arrays (data is only appended, in source order), same manifest
    again = dataset.build(src, out, "all", workers=1, dtype="float64")
    assert again.processed == 0 and again.skipped == len(rows)  # broken files (FormatError) are not retried


def test_ctrl_c_through_the_cli_commits_and_resumes(humanoid_set, store64, tmp_path):
    src = humanoid_set["files"][:60]
    out = tmp_path / "int.zarr"
    cmd = [sys.executable, "-m", "quatrig", "batch", *src, "-o", str(out), "--features", "all", "--dtype", "float64",
           "--workers", "2"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(out, lambda m: _count(m, "pending") > 0 or _count(m, "ok") > 0, proc)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 1, err
    assert "interrupted" in err and "pending" in err and "Traceback" not in err
    m = _manifest(out)
    assert len(m["rows"]) == len(src) and _count(m, "pending") > 0 and not m["complete"]
    done_before = len(src) - _count(m, "pending")
    report = dataset.build(src, out, "all", workers=1, dtype="float64")
    assert report.skipped == done_before and report.pending == 0
    _same_items_by_path(dataset.open(store64[0]), dataset.open(out))
    assert len(dataset.open(out)) == sum(1 for p in src if p not in humanoid_set["broken"])


def _grandchildren() -> list[int]:
    """Processes whose parent is a child of this one (pool workers under the forkserver)."""
    me = os.getpid()
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    parent[int(d)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    kids = {p for p, pp in parent.items() if pp == me}
    return [p for p, pp in parent.items() if pp in kids]


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc to find the pool workers")
def test_a_killed_pool_worker_stops_the_build_cleanly(humanoid_set, store64, tmp_path, monkeypatch):
    import quatrig.dataset._build as b

    monkeypatch.setattr(b, "FLUSH_SECONDS", 0.0)
    monkeypatch.setattr(b, "BATCH_FILES", 4)  # 20 tasks: the build is still running when the killer strikes
    src = humanoid_set["files"][:80]
    out = tmp_path / "w.zarr"
    killed = []

    def killer() -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:
            m = _manifest(out)
            if m is not None and _count(m, "ok") >= 10:
                for pid in _grandchildren():
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
            time.sleep(0.01)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    with pytest.raises(QuatrigError, match="worker process died"):
        dataset.build(src, out, "all", workers=2, dtype="float64")
    t.join(5)
    assert killed
    monkeypatch.setattr(b, "FLUSH_SECONDS", 2.0)
    ds = dataset.open(out)
    assert not ds.complete and len(ds) >= 10
    _same_items_by_path(dataset.open(store64[0]), ds)
    report = dataset.build(src, out, "all", workers=2, dtype="float64")
    assert report.pending == 0 and report.skipped >= 10
    _same_items_by_path(dataset.open(store64[0]), dataset.open(out))
    assert len(dataset.open(out)) == sum(1 for p in src if p not in humanoid_set["broken"])


def test_an_edited_source_is_redone_and_only_it(humanoid_set, tmp_path):
    good = [p for p in humanoid_set["files"] if p not in humanoid_set["broken"]][:12]
    d = tmp_path / "src"
    d.mkdir()
    for p in good:
        shutil.copy(p, d / Path(p).name)
    out = tmp_path / "e.zarr"
    first = dataset.build(d, out, ["world_positions", "root"], workers=1)
    assert first.processed == 12
    before = manifest_core(out)
    # touch one file without changing it, edit another (a different number in its first frame)
    files = sorted(d.iterdir())
    os.utime(files[3], (time.time() + 5, time.time() + 5))
    lines = files[7].read_text().splitlines(keepends=True)
    k = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 1
    vals = lines[k].split()
    vals[0] = f"{float(vals[0]) + 12.5:.6f}"
    lines[k] = " ".join(vals) + "\n"
    files[7].write_text("".join(lines))
    second = dataset.build(d, out, ["world_positions", "root"], workers=1)
    assert second.processed == 1 and second.skipped == 11
    after = manifest_core(out)
    changed = [b["path"] for a, b in zip(before, after, strict=True) if a != b]
    assert changed == [str(files[7])]
    ds = dataset.open(out)
    i = next(i for i in range(len(ds)) if ds.info(i)["path"] == str(files[7]))
    assert np.array_equal(ds[i]["world_positions"], quatrig.load(files[7]).fk().positions.astype(np.float32))
    assert ds.info(i)["hash"] == dataset.file_hash(files[7]) != before[7]["hash"]
    # a new file is added, a deleted one keeps its row (the store is appendable)
    shutil.copy(humanoid_set["files"][-1], d / "new.bvh")
    third = dataset.build(d, out, ["world_positions", "root"], workers=1)
    assert third.processed == 1 and len(dataset.open(out)) == 13


def test_manifest_commits_encode_only_the_new_rows(monkeypatch):
    from quatrig.dataset import _store

    rows = [{"path": f"/data/f{i}.bvh", "status": "pending", "size": i} for i in range(6)]
    manifest = {"format": "quatrig-dataset", "rows": rows}
    texts: dict = {}
    assert _store.dumps_manifest(manifest, texts) == _store.dumps_manifest(manifest)
    encoded = []
    dumps = json.dumps

    def counting(obj, *a, **k):
        if isinstance(obj, dict) and "path" in obj:
            encoded.append(obj["path"])
        return dumps(obj, *a, **k)

    monkeypatch.setattr(_store.json, "dumps", counting)
    rows[2] = {"path": "/data/f2.bvh", "status": "ok", "size": 2, "frames": 120}  # a done file's new row
    rows.append({"path": "/data/g.bvh", "status": "pending", "size": 7})
    text = _store.dumps_manifest(manifest, texts)
    assert encoded == ["/data/f2.bvh", "/data/g.bvh"]  # the other five rows came from the cache
    monkeypatch.setattr(_store.json, "dumps", dumps)
    assert text == _store.dumps_manifest(manifest)  # what encoding everything again gives
    assert json.loads(text)["rows"][2]["status"] == "ok"
    assert set(texts) == {id(r) for r in rows}  # replaced rows leave the cache


def test_a_worker_killed_while_sending_its_result_stops_the_build(tmp_path):
    """The executor's reader waits for ever on a result its worker was killed in the middle of (CPython's
    ProcessPoolExecutor): no future completes and no BrokenProcessPool comes.  The build sees the dead worker
    itself, and ends the others so that the pool shuts down."""
    from concurrent.futures import ProcessPoolExecutor

    from dataset_helpers import half_sent_then_killed

    from quatrig.dataset._build import _pool_context, _PoolRunner, _stop_pool, _WorkerDied
    from quatrig.dataset._worker import init_worker

    executor = ProcessPoolExecutor(2, mp_context=_pool_context(), initializer=init_worker)
    if not hasattr(executor, "_processes"):  # pragma: no cover - another executor
        pytest.skip("not CPython's ProcessPoolExecutor")
    runner = _PoolRunner(executor, str(tmp_path), str(tmp_path / "x.zarr"))
    busy = executor.submit(time.sleep, 0.2)  # the other worker is up and done
    busy.result(timeout=60)
    fut = executor.submit(half_sent_then_killed)
    died, t0 = None, time.monotonic()
    while died is None and time.monotonic() - t0 < 30:
        try:
            runner.wait([fut], 0.2)
        except _WorkerDied as exc:
            died = exc
        if fut.done() and died is None:  # the executor saw it itself (the message was not half sent)
            pytest.skip("the worker was not caught mid-message")
    assert died is not None and "signal 9" in str(died)
    stopper = threading.Thread(target=_stop_pool, args=(executor, True), daemon=True)
    stopper.start()
    stopper.join(30)
    assert not stopper.is_alive()  # the pool shut down
