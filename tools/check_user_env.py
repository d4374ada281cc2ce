"""What a user gets from ``pip install "quatrig[all]"``: every module imports, every command runs.

Run in a virtual environment that has exactly ``pip install ".[all]"`` (no test extras: no pytest,
scipy, hypothesis), as CI does in a second, clean venv (see ``.ci/run``)::

    python tools/check_user_env.py

It imports every module of the package, runs every CLI command's ``--help`` and one real invocation
of each on a small generated BVH file, and checks that numba's threading layer is fork-safe.  A
missing dependency (a library module importing a test-only package, an undeclared extra) fails here
with the command and its output.  Exit code 0 when all is well; 1 with a list of failures otherwise.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: packages of the test extra: the user's environment must not need them
TEST_ONLY = ("pytest", "hypothesis", "scipy", "ruff")


def main() -> int:
    import quatrig
    from quatrig.cli.main import COMMANDS

    failures: list[str] = []
    present = [name for name in TEST_ONLY if importlib.util.find_spec(name) is not None]
    if present:
        print(f"note: test-only packages present ({', '.join(present)}): this is not a user's environment")

    # 1. every module imports
    n = 0
    for mod in pkgutil.walk_packages(quatrig.__path__, "quatrig."):
        if mod.name.endswith("__main__"):  # runs the CLI
            continue
        try:
            importlib.import_module(mod.name)
            n += 1
        except Exception as exc:  # noqa: BLE001 - report every failure
            failures.append(f"import {mod.name}: {type(exc).__name__}: {exc}")
    print(f"imported {n} modules")

    work = Path(tempfile.mkdtemp(prefix="quatrig-user-env-"))
    try:
        bvh = work / "walk.bvh"
        clip = quatrig.anim.demos.wave(fps=30)
        quatrig.save(clip, bvh)
        display = bool(os.environ.get("DISPLAY"))
        real = {
            "demo": ["demo", "wave", "--out", str(work / "demo.png"), "--frames", "10:11"],
            "play": ["play", str(bvh), "--quit-after", "1"]
            if display
            else ["play", str(bvh), "-o", str(work / "p.png")],
            "render": ["render", str(bvh), "--frame", "5", "-o", str(work / "frame.png")],
            "plot": ["plot", str(bvh), "-o", str(work / "plot.png")],
            "info": ["info", str(bvh)],
            "convert": ["convert", str(bvh), str(work / "walk.glb")],
        }
        real.update(_extra_invocations(work, bvh))

        # 2. every command: --help and one real run
        for cmd in COMMANDS:
            runs = [[cmd.replace("_", "-"), "--help"]]  # module export_html is command export-html
            if cmd in real:
                runs.append(real[cmd])
                if f"{cmd} info" in real:
                    runs.append(real[f"{cmd} info"])
            else:
                failures.append(f"{cmd}: no real invocation in tools/check_user_env.py (add one)")
            for argv in runs:
                out = _quatrig(argv, work)
                status = "ok" if out.returncode == 0 else f"FAILED (exit {out.returncode})"
                print(f"quatrig {' '.join(argv[:2])} ... {status}")
                if out.returncode != 0 or "Traceback" in out.stderr:
                    failures.append(f"quatrig {' '.join(argv)}: exit {out.returncode}\n{out.stderr[-2000:]}")

        # 3. numba's layer: fork-safe (TBB from the wheel on x86-64, else workqueue)
        code = (
            "import numpy as np, numba, quatrig\n"
            "q = quatrig.quat.random(100000, np.random.default_rng(0)); quatrig.quat.mul(q, q)\n"
            "print(numba.threading_layer())\n"
        )
        env = {k: v for k, v in os.environ.items() if not k.startswith(("OMP_", "NUMBA_THREADING"))}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        layer = out.stdout.strip().split()[-1] if out.stdout.strip() else "?"
        print(f"numba threading layer: {layer}")
        if layer not in ("tbb", "workqueue"):
            failures.append(f"numba threading layer is {layer!r}, expected tbb or workqueue\n{out.stderr[-2000:]}")
    finally:
        shutil.rmtree(work, ignore_errors=True)

    if failures:
        print(f"\n{len(failures)} failure(s):", file=sys.stderr)
        for f in failures:
            print(f"- {f}", file=sys.stderr)
        return 1
    print("user environment OK")
    return 0


def _extra_invocations(work: Path, bvh: Path) -> dict[str, list[str]]:
    """Real runs of the commands added after 0.1 (each only when the command exists)."""
    store = work / "data.zarr"
    return {
        "retarget": ["retarget", str(bvh), "--to", str(bvh), "-o", str(work / "re.bvh")],
        "export_html": ["export-html", str(bvh), "-o", str(work / "clip.html")],
        "serve": ["serve", str(bvh), "--port", "0", "--no-browser"],
        "batch": ["batch", str(bvh), "-o", str(store), "--workers", "1"],
        "batch info": ["info", str(store)],
    }


def _quatrig(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("quatrig")
    cmd = [exe] if exe else [sys.executable, "-m", "quatrig"]
    if argv[0] == "serve" and "--help" not in argv:
        return _serve_once(cmd + argv, cwd)
    return subprocess.run(cmd + argv, capture_output=True, text=True, cwd=cwd, timeout=600)


def _serve_once(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """Start ``quatrig serve``, fetch the page at the URL it prints, stop it; returncode 0 when the page came."""
    import re
    import time
    import urllib.request

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd)
    lines, code, url = [], 1, None
    deadline = time.monotonic() + 120
    try:
        while url is None and time.monotonic() < deadline and proc.poll() is None:
            line = proc.stdout.readline()
            lines.append(line)
            m = re.search(r"http://[^\s]+", line)
            url = m.group(0) if m else None
        if url:
            with urllib.request.urlopen(url, timeout=30) as resp:
                code = 0 if resp.status == 200 and b"<html" in resp.read().lower() else 1
    finally:
        proc.terminate()
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    return subprocess.CompletedProcess(cmd, code, "".join(lines), err if code else "")


if __name__ == "__main__":
    sys.exit(main())
