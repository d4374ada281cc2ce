"""docs/gltf.md: every ```python block runs as written, in an empty folder."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "gltf.md"
PYTHON = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_the_doc_has_examples():
    assert len(PYTHON) >= 2


@pytest.mark.parametrize("k", range(len(PYTHON)))
def test_python_blocks_run(k, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(PYTHON[k], f"{DOC}:python block {k}", "exec"), {"__name__": "__doc_example__"})
