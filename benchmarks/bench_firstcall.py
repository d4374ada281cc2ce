"""First-call latency: wall time of CLI commands in a fresh process, with a cold and a warm numba cache.

What a user meets first, and what a script that runs one process per file pays every time
(issue 9): ``python -c "import quatrig"``, then ``quatrig info``, ``quatrig render --frame 0``
(a PNG, offscreen) and ``quatrig convert`` (to .glb) on a ~2 MB and a ~10 MB BVH file.  Each cell
is the best of ``--repeat`` fresh processes (``python -m quatrig ...``, the worktree's sources): wall
seconds, and the CPU seconds (user + system) of the process, which another job on the machine
changes much less.

- **cold**: ``NUMBA_CACHE_DIR`` is a new, empty folder for every process (nothing compiled yet:
  what a user gets right after ``pip install``);
- **warm**: ``NUMBA_CACHE_DIR`` is a folder that one run of the same command filled first.

The 2 MB file is the corpus CMU file ``fairmotion_cmu_01_01.bvh`` when the corpus is there
(``../shared/corpus`` or ``QUATRIG_CORPUS``), otherwise a 2,000-frame CMU-like file written by
``quatrig.save``; the 10 MB one is always a 10,000-frame CMU-like file (``bench_bvh``'s).  The
last column says whether the process imported numba (below ~24 MB of BVH and 2 M joint-frames of
FK a fresh process stays on numpy: no compilation to wait for).

Targets (issue 9, this 2-core machine): ``quatrig info`` on 2 MB ≤ 1.0 s cold and ≤ 0.5 s warm, on
10 MB ≤ 2.0 s cold.

Run: ``python benchmarks/bench_firstcall.py`` (``--repeat N``).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT_DIR = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT_DIR / "src"))
sys.path.insert(0, str(ROOT_DIR / "benchmarks"))

#: Printed after a command by the wrapper: whether numba ended up imported.
_WRAP = (
    "import runpy, sys, atexit\n"
    "atexit.register(lambda: sys.stderr.write('\\nNUMBA=%d\\n' % ('numba' in sys.modules)))\n"
    "sys.argv = ['quatrig'] + sys.argv[1:]\n"
    "runpy.run_module('quatrig', run_name='__main__')\n"
)


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def fresh_process(args: list[str], cache_dir: Path, cwd: Path) -> tuple[float, float, bool, str]:
    """Wall and CPU seconds of ``python -m quatrig *args`` (``python -c`` when args[0] == '-c') in a new process."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT_DIR / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env["NUMBA_CACHE_DIR"] = str(cache_dir)
    env.pop("QUATRIG_NUMBA", None)
    cmd = [sys.executable, "-c", args[1]] if args[0] == "-c" else [sys.executable, "-c", _WRAP, *args]
    c0, t0 = _child_cpu(), time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, timeout=900)
    sec, cpu = time.perf_counter() - t0, _child_cpu() - c0
    if res.returncode != 0:
        return float("nan"), float("nan"), False, (res.stderr.strip().splitlines() or ["failed"])[-1][:70]
    return sec, cpu, "NUMBA=1" in res.stderr, ""


def measure(args: list[str], work: Path, repeat: int, out: Path | None) -> dict:
    """Best cold and warm wall times of one command (outputs removed between runs)."""
    inf = float("inf")
    cell: dict = {"cold": inf, "warm": inf, "cold_cpu": inf, "warm_cpu": inf, "numba": False, "error": ""}

    def clean():
        if out is not None and out.exists():
            out.unlink()

    for _ in range(repeat):
        cold = Path(tempfile.mkdtemp(dir=work, prefix="cold_cache_"))
        clean()
        sec, cpu, used, err = fresh_process(args, cold, work)
        shutil.rmtree(cold, ignore_errors=True)
        cell["cold"] = min(cell["cold"], sec)
        cell["cold_cpu"] = min(cell["cold_cpu"], cpu)
        cell["numba"] |= used
        cell["error"] = cell["error"] or err
    warm = work / "warm_cache"
    clean()
    fresh_process(args, warm, work)  # fills the cache
    for _ in range(repeat):
        clean()
        sec, cpu, used, err = fresh_process(args, warm, work)
        cell["warm"] = min(cell["warm"], sec)
        cell["warm_cpu"] = min(cell["warm_cpu"], cpu)
        cell["numba"] |= used
    clean()
    return cell


def main(argv: list[str] | None = None) -> list[tuple[str, dict]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="fresh processes per cell (best is kept)")
    args = ap.parse_args(argv if argv is not None else [])
    if os.environ.get("QUATRIG_BENCH_QUICK"):
        args.repeat = 1
    import quatrig
    from bench_bvh import CORPUS, bvh_clip

    rows: list[tuple[str, dict]] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        corpus_2mb = CORPUS / "bvh" / "fairmotion_cmu_01_01.bvh"
        if corpus_2mb.is_file():
            small, small_label = corpus_2mb, "CMU 01_01 (corpus)"
        else:
            small, small_label = work / "cmu_like_2000.bvh", "CMU-like 2,000 frames"
            quatrig.save(bvh_clip(2000), small)
        big = work / "cmu_like_10000.bvh"
        quatrig.save(bvh_clip(10_000), big)
        files = [(f"{small.stat().st_size / 1e6:.1f} MB {small_label}", small),
                 (f"{big.stat().st_size / 1e6:.1f} MB CMU-like 10,000 frames", big)]  # fmt: skip
        rows.append(("python -c 'import quatrig'", measure(["-c", "import quatrig"], work, args.repeat, None)))
        for label, path in files:
            png, glb = work / "frame.png", work / "out.glb"
            for name, cmd, out in (
                ("quatrig info", ["info", str(path)], None),
                ("quatrig render --frame 0", ["render", str(path), "--frame", "0", "-o", str(png), "-q"], png),
                ("quatrig convert → .glb", ["convert", str(path), str(glb)], glb),
            ):
                rows.append((f"{name}, {label}", measure(cmd, work, args.repeat, out)))
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"First call in a fresh process (wall seconds, best of {args.repeat}; {os.cpu_count()} cores, load average "
          f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} while running)")  # fmt: skip
    print("(wall: what the user waits; CPU: user + system seconds of the process, less sensitive to other load)")
    print(f"{'command':<58} {'cold wall s':>11} {'warm wall s':>11} {'cold CPU s':>10} {'warm CPU s':>10}  numba")
    for name, c in rows:
        if c["error"]:
            print(f"{name:<58} {'n/a':>11} {'n/a':>11} {'':>10} {'':>10}  ({c['error']})")
            continue
        print(f"{name:<58} {c['cold']:>11.2f} {c['warm']:>11.2f} {c['cold_cpu']:>10.2f} {c['warm_cpu']:>10.2f}  "
              f"{'yes' if c['numba'] else 'no'}")  # fmt: skip
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
