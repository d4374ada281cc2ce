"""Whole datasets: ``quatrig.dataset.build`` over ≥ 2,000 BVH files and ≥ 2 GB, on one process, the process pool
and a Dask LocalCluster (2 workers), beside the same loop written with a peer parser (upc-pymotion
load + get_data + its FK; bvhio ``readAsBvh`` parse only), on a sample of the files, extrapolated.

The files are generated in a temporary folder (deleted afterwards): ``--takes`` distinct takes made from the
corpus CMU files (perturbed bone offsets and rotations, 120 or 60 fps, cropped to 1,000–1,600 frames; the
built-in humanoid when the corpus is absent), each then written in variants whose OFFSET lines are scaled
(every file distinct: other bones, other content hash).  Every mode builds the default features
(local_rotations, world_positions; float32) into a fresh Zarr store; MB/s counts BVH bytes read, end to end
(planning, parsing, FK, transfer, compression, writing, manifest).  The Dask row runs on a LocalCluster
started beforehand (its start-up is reported apart), and the cluster's per-task overhead is measured with
no-op tasks.  The machine is shared: the load average is printed before and after.

Run: ``python benchmarks/bench_dataset.py [--files 2000] [--gb 2] [--takes 40] [--peer-sample 12]``;
``--small`` runs 200 files / 0.2 GB.  The disk is checked first and the size scaled down (with a note) when the
temporary folder's disk is short.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

CORPUS = Path(os.environ.get("QUATRIG_CORPUS", ROOT.parent / "shared" / "corpus"))
CMU = ["fairmotion_cmu_01_01.bvh", "bvh11_cmu_131_01.bvh", "bvh11_cmu_131_03.bvh"]
_OFFSET = re.compile(rb"^(\s*OFFSET)\s+(\S+)\s+(\S+)\s+(\S+)", re.MULTILINE)


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "n/a"


def generate(folder: Path, n_files: int, target_bytes: int, takes: int, seed: int = 0) -> tuple[list[str], int]:
    """Write the files; returns (paths, total bytes)."""
    from quatrig.dataset._synthetic import make_dataset

    sources = [CORPUS / "bvh" / f for f in CMU if (CORPUS / "bvh" / f).is_file()]
    tdir = folder / "takes"
    t0 = time.perf_counter()
    info = make_dataset(tdir, takes, sources=sources, seed=seed, fps_choices=(120.0, 60.0), frames=(1000, 1600),
                        folders=1)  # fmt: skip
    templates = [Path(p).read_bytes() for p in info["files"]]
    mean = sum(len(t) for t in templates) / len(templates)
    n = max(n_files, int(np.ceil(target_bytes / mean)))
    rng = np.random.default_rng(seed + 1)
    paths, total = [], 0
    for i in range(n):
        text = templates[i % len(templates)]
        cut = text.index(b"MOTION")
        scale = 1.0 + rng.uniform(-0.05, 0.05)

        def scaled(m, s=scale):
            vals = [float(v) * s for v in m.group(2, 3, 4)]
            return m.group(1) + b" " + b" ".join(f"{v:.6f}".encode() for v in vals)

        head = _OFFSET.sub(scaled, text[:cut])
        d = folder / "files" / f"subject{i % 20:02d}"
        d.mkdir(parents=True, exist_ok=True)
        p = d / f"take_{i:05d}.bvh"
        p.write_bytes(head + text[cut:])
        total += len(head) + len(text) - cut
        paths.append(str(p))
    shutil.rmtree(tdir)
    print(f"generated {n} files, {total / 1e9:.2f} GB ({takes} takes x variants) in {time.perf_counter() - t0:.0f} s")
    return paths, total


def dask_overhead(client, n: int = 400) -> tuple[float, float]:
    """(ms per no-op task in a stream of n, ms for one task's round trip)."""
    client.gather(client.map(_noop, range(20), pure=False))  # warm
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(n), pure=False))
    stream = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for k in range(20):
        client.submit(_noop, k, pure=False).result()
    single = (time.perf_counter() - t0) / 20
    return stream * 1e3, single * 1e3


def writer_rate(paths: list[str], out: Path, repeat: int = 8) -> tuple[float, float]:
    """(BVH MB/s, array MB/s) the single writer sustains alone: results of a few files, appended ``repeat`` times."""
    from quatrig.dataset._store import Writer
    from quatrig.dataset._worker import Task, process

    results = [process(Task(p, ("local_rotations", "world_positions"), None, "float32")) for p in paths]
    config = {"features": ["local_rotations", "world_positions"], "fps": None, "dtype": "float32", "skeleton": None,
              "window": None, "stride": None}  # fmt: skip
    w = Writer(out, config, overwrite=True)
    src = arr = 0
    t0 = time.perf_counter()
    for k in range(repeat):
        for r in results:
            w.add(dict(r, path=f"{r['path']}#{k}"))
            src += r["size"]
            arr += sum(a.nbytes for c in r["clips"] for a in c["features"].values())
        w.flush()
    w.finish()
    dt = time.perf_counter() - t0
    shutil.rmtree(out)
    return src / 1e6 / dt, arr / 1e6 / dt


def _noop(x):
    return x


def _own_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _warm_up(path):
    from quatrig.dataset._worker import Task, process

    return process(Task(path, ("local_rotations", "world_positions"), None, "float32"))["status"]


def peer_pymotion(paths: list[str]) -> float:
    """Seconds for the same loop with upc-pymotion: load, quaternions (get_data), its FK, float32 arrays."""
    from pymotion.io.bvh import BVH
    from pymotion.ops.skeleton_np import fk

    t0 = time.perf_counter()
    for p in paths:
        b = BVH()
        b.load(p)
        rots, pos, parents, offsets, *_ = b.get_data()
        world, _ = fk(rots, pos[:, 0], offsets, parents)
        _ = rots.astype(np.float32), world.astype(np.float32)
    return time.perf_counter() - t0


def peer_bvhio(paths: list[str]) -> float:
    """Seconds for bvhio.readAsBvh alone (parse to its joint objects; no FK, no arrays)."""
    import bvhio

    t0 = time.perf_counter()
    for p in paths:
        bvhio.readAsBvh(p)
    return time.perf_counter() - t0


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", type=int, default=2000)
    ap.add_argument("--gb", type=float, default=2.0)
    ap.add_argument("--takes", type=int, default=40, help="distinct generated takes (variants fill the rest)")
    ap.add_argument("--peer-sample", type=int, default=12, help="files the peers read (extrapolated)")
    ap.add_argument("--small", action="store_true", help="200 files, 0.2 GB")
    ap.add_argument("--tmp", default=None, help="where to generate (default: the system temp folder)")
    ap.add_argument("--skip", default="", help="comma-separated modes to skip: one,pool,dask,writer,peers")
    args = ap.parse_args(argv)
    if args.small:
        args.files, args.gb, args.takes = 200, 0.2, 12
    skip = set(filter(None, args.skip.split(",")))

    import quatrig.dataset as qd

    base = Path(args.tmp or tempfile.gettempdir())
    free = shutil.disk_usage(base).free
    need = args.gb * 1e9 * 2.2 + 1e9  # the files, one store at a time (~ the files' size), slack
    note = ""
    if need > free:
        scale = max(0.05, (free - 1e9) / (2.2e9 * args.gb))
        note = f" (scaled down from {args.gb} GB: {free / 1e9:.1f} GB free)"
        args.gb *= scale
        args.files = int(args.files * scale)
    workdir = Path(tempfile.mkdtemp(prefix="quatrig-bench-dataset-", dir=base))
    rows: list[dict] = []
    try:
        print(f"load average before: {load_average()}   cores: {os.cpu_count()}{note}")
        paths, total = generate(workdir, args.files, int(args.gb * 1e9), args.takes)
        n, mb = len(paths), total / 1e6

        def run(mode: str, worker_cpu=None, **kw) -> None:
            out = workdir / f"{mode.split()[0]}-{len(rows)}.zarr"
            w0 = worker_cpu() if worker_cpu else 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            rep = qd.build(workdir / "files", out, progress=False, **kw)
            dt, here = time.perf_counter() - t0, time.process_time() - c0
            assert rep.ok == n and rep.errors == 0, rep
            # CPU seconds: this process (all its threads; with workers=1 everything), and the worker processes
            # (the pool: what its tasks measured; Dask: the worker processes' own rusage, their overhead included)
            work = worker_cpu() - w0 if worker_cpu else (0.0 if rep.scheduler == "1 process" else rep.worker_cpu)
            store = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
            share = rep.bytes_by_workers / max(1, rep.bytes_by_workers + rep.bytes_here)
            rows.append({"mode": mode, "files": n, "mb": mb, "s": dt, "store_mb": store / 1e6, "cpu_here": here,
                         "cpu_workers": work, "tasks": rep.tasks, "by_workers": share})  # fmt: skip
            print(f"  {mode:<40} {dt:7.1f} s  {n / dt:7.1f} files/s  {mb / dt:7.1f} MB/s   CPU ms/MB: here "
                  f"{here * 1e3 / mb:5.1f}, workers {work * 1e3 / mb:5.1f}; {(here + work) / dt:.2f} cores busy; "
                  f"{rep.tasks} tasks; workers wrote {rows[-1]['by_workers']:.0%} of the arrays   "
                  f"(load {load_average()})")  # fmt: skip
            shutil.rmtree(out)

        print(f"{n} files, {mb:.0f} MB; default features, float32")
        if "one" not in skip:
            run("quatrig, 1 process", workers=1)
        if "pool" not in skip:
            run(f"quatrig, pool of {qd._build.default_workers()} processes")
        extra = ""
        if "dask" not in skip:
            try:
                import logging

                import distributed
            except ModuleNotFoundError:
                print("  dask: distributed not installed")
            else:
                t0 = time.perf_counter()
                cluster = qd.local_cluster(2, silence_logs=logging.ERROR)
                client = distributed.Client(cluster)
                start = time.perf_counter() - t0
                stream, single = dask_overhead(client)
                t0 = time.perf_counter()
                client.run(_warm_up, paths[0])  # imports and numba's cached kernels in every worker
                warm = time.perf_counter() - t0
                run("quatrig, Dask LocalCluster (2 workers)", scheduler=client,
                    worker_cpu=lambda: sum(client.run(_own_cpu).values()))  # fmt: skip
                client.close()
                cluster.close()
                per_file = rows[-1]["s"] / n * 1e3
                tasks = rows[-1]["tasks"]
                extra = (f"Dask: LocalCluster start-up {start:.1f} s and worker warm-up {warm:.1f} s (not in the row); "
                         f"per-task overhead {stream:.2f} ms in a stream of no-op tasks, {single:.1f} ms for one "
                         f"round trip; the build ran {tasks} batches of files (3 tasks each: compute, its small part, "
                         f"write: ~{3 * tasks * stream / 1e3:.2f} s of overhead in all); {per_file:.1f} ms of wall "
                         f"time per file")  # fmt: skip
        if "writer" not in skip:
            bvh_rate, arr_rate = writer_rate(paths[:24], workdir / "writer.zarr")
            extra_writer = (f"The writer alone (this process: concatenate, lz4 + bitshuffle, write, commit): "
                            f"{arr_rate:.0f} MB/s of float32 arrays = {bvh_rate:.0f} MB/s of BVH")  # fmt: skip
            print("  " + extra_writer)
        else:
            extra_writer = ""
        if "peers" not in skip:
            rng = np.random.default_rng(3)
            sample = [paths[i] for i in rng.choice(n, size=min(args.peer_sample, n), replace=False)]
            peers = (("upc-pymotion loop (load+FK), 1 process", peer_pymotion, len(sample)),
                     ("bvhio readAsBvh (parse only), 1 process", peer_bvhio, max(2, len(sample) // 4)))  # fmt: skip
            for name, fn, k in peers:
                try:
                    dt = fn(sample[:k])
                except ModuleNotFoundError as exc:
                    print(f"  {name}: not installed ({exc.name})")
                    continue
                kmb = sum(os.path.getsize(p) for p in sample[:k]) / 1e6
                rate = kmb / dt
                rows.append({"mode": name + f" ~ ({k} files, extrapolated)", "files": n, "mb": mb, "s": mb / rate,
                             "store_mb": float("nan")})  # fmt: skip
                print(f"  {name:<34} {kmb:.1f} MB in {dt:.1f} s → {rate:.2f} MB/s")
        one = next((r["s"] for r in rows if r["mode"].endswith("1 process") and r["mode"].startswith("quatrig")), None)
        print()
        print(f"| mode | files | MB | seconds | files/s | MB/s | × one process | CPU ms/MB here + workers "
              f"| cores busy |  (load average {load_average()})")  # fmt: skip
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            ratio = f"{one / r['s']:.2f}" if one else "-"
            cpu = (f"{r['cpu_here'] * 1e3 / r['mb']:.1f} + {r['cpu_workers'] * 1e3 / r['mb']:.1f}"
                   if "cpu_here" in r else "-")  # fmt: skip
            busy = f"{(r['cpu_here'] + r['cpu_workers']) / r['s']:.2f}" if "cpu_here" in r else "-"
            print(f"| {r['mode']} | {r['files']} | {r['mb']:.0f} | {r['s']:.1f} | {r['files'] / r['s']:.1f} | "
                  f"{r['mb'] / r['s']:.1f} | {ratio} | {cpu} | {busy} |")  # fmt: skip
        if extra or extra_writer:
            print()
            print("\n".join(x for x in (extra, extra_writer) if x))
        if rows and not np.isnan(rows[0]["store_mb"]):
            print(f"store size: {rows[0]['store_mb']:.0f} MB for {mb:.0f} MB of BVH (lz4 + bitshuffle)")
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
        print(f"load average after: {load_average()}  (temporary folder {workdir} deleted)")
    return rows


if __name__ == "__main__":
    main()
