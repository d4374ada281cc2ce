"""Build the browser player: ``python -m quatrig.web.build`` (runs ``npm ci`` and ``npm run build`` in ``web/``).

The bundle (``src/quatrig/web/static/player.js``) is made from ``web/package-lock.json`` (three.js and
esbuild pinned), never fetched at run time.  ``setup.py`` calls :func:`build_bundle` when the package is
built (``pip install .``, ``pip install -e .``, ``pip wheel .``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = ["build_bundle", "find_web_dir", "main"]


def find_web_dir(start: Path | None = None) -> Path | None:
    """The ``web/`` folder of a quatrig source tree above ``start`` (this file), or None in an installed copy."""
    here = Path(start or __file__).resolve()
    for parent in here.parents:
        cand = parent / "web"
        if (cand / "package.json").is_file() and (cand / "build.mjs").is_file():
            return cand
    return None


def build_bundle(web_dir: Path, out: Path | None = None, *, install: bool = True, quiet: bool = False) -> Path:
    """Run ``npm ci`` (when ``install`` and node_modules is missing or older than the lockfile) and the build.

    Returns the bundle path; raises ``RuntimeError`` when npm is missing or fails.
    """
    npm = shutil.which("npm")
    if npm is None:
        raise RuntimeError("npm is not installed: install Node.js 18+ (with npm) to build the browser player")
    web_dir = Path(web_dir)
    out = Path(out) if out is not None else web_dir.parent / "src" / "quatrig" / "web" / "static" / "player.js"
    stdout = subprocess.DEVNULL if quiet else None
    lock = web_dir / "package-lock.json"
    stamp = web_dir / "node_modules" / ".package-lock.json"
    if install and (not stamp.is_file() or stamp.stat().st_mtime < lock.stat().st_mtime):
        cmd = [npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts"]
        subprocess.run(cmd, cwd=web_dir, check=True, stdout=stdout)
    subprocess.run([npm, "run", "--silent", "build", "--", str(out)], cwd=web_dir, check=True, stdout=stdout)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quatrig.web.build", description=__doc__.splitlines()[0])
    parser.add_argument("--web", type=Path, help="the web/ folder (default: the one of this source tree)")
    parser.add_argument("-o", "--output", type=Path, help="bundle path (default: src/quatrig/web/static/player.js)")
    args = parser.parse_args(argv)
    web = args.web or find_web_dir()
    if web is None:
        from .bundle import has_bundle

        state = "is already built" if has_bundle() else "is missing"
        print(f"quatrig.web.build: no web/ folder here (an installed quatrig); the player {state}. Clone quatrig "
              "and run this in the clone to build it.", file=sys.stderr)  # fmt: skip
        return 1
    try:
        out = build_bundle(web, args.output)
    except (RuntimeError, subprocess.CalledProcessError, OSError) as exc:
        print(f"quatrig.web.build: error: {exc}", file=sys.stderr)
        return 1
    print(f"built {os.path.relpath(out)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
