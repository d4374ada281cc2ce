"""The Python examples of docs/dataset.md run as written (in a folder with a walk.bvh, like tests/test_docs.py)."""

from __future__ import annotations

import re

import quatrig
from support import ROOT


def test_dataset_doc_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    quatrig.save(quatrig.load(ROOT / "examples" / "wave.toml"), tmp_path / "walk.bvh")
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "dataset.md").read_text(encoding="utf-8"), re.S)
    assert blocks
    namespace: dict = {"__name__": "__main__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/dataset.md example {k + 1}", "exec"), namespace)
    ds = quatrig.dataset.open(tmp_path / "mocap.zarr")
    assert [r["status"] for r in ds.manifest].count("error") == 1


def test_the_first_dataset_example_runs_as_a_script(tmp_path):
    """As a user saves and runs it (``python example.py``): the process pool's workers import the script."""
    import subprocess
    import sys

    quatrig.save(quatrig.load(ROOT / "examples" / "wave.toml"), tmp_path / "walk.bvh")
    block = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "dataset.md").read_text(encoding="utf-8"), re.S)[0]
    (tmp_path / "example.py").write_text(block, encoding="utf-8")
    run = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "3 clips ok, 1 failed" in run.stdout and "pool" in run.stdout, run.stdout
