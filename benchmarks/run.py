"""Run the benchmarks: every ``benchmarks/bench_*.py`` module's ``main()``, one after another.

    python benchmarks/run.py              # all of them
    python benchmarks/run.py core bvh     # a subset, by the name after ``bench_``
    python benchmarks/run.py --list       # what there is
    python benchmarks/run.py --quick      # smaller sizes, for modules that read QUATRIG_BENCH_QUICK

Each module prints its own table; a module that fails is reported (with its traceback) and the
others still run; the exit code is 1 if any failed.  Every module also runs alone:
``python benchmarks/bench_<name>.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def available() -> dict[str, Path]:
    """Benchmark names (``core`` for ``bench_core.py``) and their files, sorted, core first."""
    found = {p.stem.removeprefix("bench_"): p for p in HERE.glob("bench_*.py")}
    return dict(sorted(found.items(), key=lambda kv: (kv[0] != "core", kv[0])))


def load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    benches = available()
    ap = argparse.ArgumentParser(description="Run quatrig's benchmarks and print their tables.")
    ap.add_argument("names", nargs="*", metavar="NAME", help=f"benchmarks to run (default all: {', '.join(benches)})")
    ap.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (sets QUATRIG_BENCH_QUICK=1)")
    args = ap.parse_args(argv)
    if args.list:
        for name, path in benches.items():
            print(f"{name:10s} {path.relative_to(HERE.parent)}")
        return 0
    unknown = [n for n in args.names if n not in benches]
    if unknown:
        ap.error(f"unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(benches)}")
    if args.quick:
        os.environ["QUATRIG_BENCH_QUICK"] = "1"
    sys.path.insert(0, str(HERE))
    failed = []
    start = time.perf_counter()
    for name in args.names or list(benches):
        t0 = time.perf_counter()
        print(f"\n=== bench_{name} ===", flush=True)
        saved_argv = sys.argv
        sys.argv = [str(benches[name])]  # a main() that parses sys.argv sees no options of ours
        try:
            module = load(name, benches[name])
            code = module.main()
            if isinstance(code, int) and not isinstance(code, bool) and code != 0:  # mains may return results
                failed.append(name)
        except SystemExit as exc:  # a main() that parses sys.argv-like options and exits
            if exc.code not in (None, 0):
                failed.append(name)
        except Exception:
            traceback.print_exc()
            failed.append(name)
        finally:
            sys.argv = saved_argv
        print(f"(bench_{name}: {time.perf_counter() - t0:.0f} s)", flush=True)
    print(
        f"\nall benchmarks: {time.perf_counter() - start:.0f} s" + (f"; FAILED: {', '.join(failed)}" if failed else "")
    )
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
