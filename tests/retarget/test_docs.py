"""docs/retarget.md: its Python examples run as written (in a folder with a walk.bvh, as tests/test_docs.py)."""

from __future__ import annotations

import re

import quatrig
from support import ROOT


def test_retarget_doc_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    quatrig.save(quatrig.load(ROOT / "examples" / "wave.toml"), tmp_path / "walk.bvh")
    text = (ROOT / "docs" / "retarget.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 4
    namespace: dict = {"__name__": "__doc_example__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/retarget.md example {k + 1}", "exec"), namespace)
    assert (tmp_path / "walk_mixamo.bvh").exists()
