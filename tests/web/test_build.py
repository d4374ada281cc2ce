"""The player bundle is a build product of web/ with three.js and esbuild pinned, never committed."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WEB = ROOT / "web"


def test_versions_are_pinned_exactly_and_locked():
    pkg = json.loads((WEB / "package.json").read_text())
    lock = json.loads((WEB / "package-lock.json").read_text())
    wanted = {**pkg["dependencies"], **pkg["devDependencies"]}
    assert set(wanted) == {"three", "esbuild"}
    for name, version in wanted.items():
        assert version[0].isdigit(), f"{name} {version} is not an exact version"
        entry = lock["packages"][f"node_modules/{name}"]
        assert entry["version"] == version and entry["integrity"].startswith("sha512-")


def test_the_bundle_is_not_committed():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    tracked = subprocess.run(["git", "ls-files", "src/quatrig/web/static", "web/node_modules"], cwd=ROOT,
                             capture_output=True, text=True).stdout  # fmt: skip
    assert tracked == ""
    assert "/src/quatrig/web/static/player.js" in (ROOT / ".gitignore").read_text()


def test_build_makes_one_inlinable_es_module(tmp_path):
    if shutil.which("npm") is None or not (WEB / "node_modules" / "three").is_dir():
        pytest.skip("npm or web/node_modules missing (cd web && npm ci)")
    from quatrig.web.build import build_bundle

    out = build_bundle(WEB, tmp_path / "player.js", install=False, quiet=True)
    js = out.read_text(encoding="utf-8")
    assert 400_000 < len(js) < 900_000  # three.js + GLTFLoader + OrbitControls + ours ≈ 674 KB
    assert "</script" not in js.lower() and "<!--" not in js  # safe inside <script type="module">
    assert re.search(r"export\s*\{[^}]*\bas default\b", js)  # anywidget's entry: the default export
    for cdn in ("unpkg.com", "jsdelivr", "cdnjs", "esm.sh", "skypack"):
        assert cdn not in js  # nothing fetched from a CDN
