"""Build hook: bundle the browser player (web/ → src/quatrig/web/static/player.js) when the package is built.

Everything else about the package is in pyproject.toml.  ``pip install .``, ``pip install -e .`` (PEP 660) and
``pip wheel .`` run ``build_py``; when npm is on PATH and the bundle is missing or older than web/'s sources,
it runs ``npm ci`` and ``npm run build`` in web/ (three.js and esbuild pinned by web/package-lock.json).  Without
npm the package still installs, without the player (``quatrig serve`` then says how to build it).
Set ``QUATRIG_SKIP_WEB_BUILD=1`` to skip the step.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
WEB = ROOT / "web"
BUNDLE = ROOT / "src" / "quatrig" / "web" / "static" / "player.js"


def _stale() -> bool:
    if not BUNDLE.is_file():
        return True
    sources = [WEB / "package-lock.json", WEB / "build.mjs", *sorted((WEB / "src").glob("*.js"))]
    newest = max((p.stat().st_mtime for p in sources if p.is_file()), default=0.0)
    return BUNDLE.stat().st_mtime < newest


def build_player() -> None:
    if os.environ.get("QUATRIG_SKIP_WEB_BUILD") or not (WEB / "package.json").is_file() or not _stale():
        return
    npm = shutil.which("npm")
    if npm is None:
        print("quatrig: npm not found; the browser player is not built (install Node.js and run "
              "`python -m quatrig.web.build`)", file=sys.stderr)  # fmt: skip
        return
    lock = WEB / "package-lock.json"
    stamp = WEB / "node_modules" / ".package-lock.json"
    try:
        if not stamp.is_file() or stamp.stat().st_mtime < lock.stat().st_mtime:
            subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts"], cwd=WEB, check=True)
        subprocess.run([npm, "run", "--silent", "build", "--", str(BUNDLE)], cwd=WEB, check=True)
    except (subprocess.CalledProcessError, OSError) as exc:
        print(f"quatrig: building the browser player failed ({exc}); installing without it", file=sys.stderr)


class BuildPyWithPlayer(build_py):
    def run(self):
        build_player()
        super().run()


setup(cmdclass={"build_py": BuildPyWithPlayer})
