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
    namespace: dict = {"__name__": "__doc_example__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/dataset.md example {k + 1}", "exec"), namespace)
    ds = quatrig.dataset.open(tmp_path / "mocap.zarr")
    assert [r["status"] for r in ds.manifest].count("error") == 1
