"""docs/skinning.md: every ```python block runs as written, in an empty folder; its tables match the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "skinning.md"
TEXT = DOC.read_text(encoding="utf-8")
PYTHON = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)


def test_the_doc_has_examples():
    assert len(PYTHON) >= 2


@pytest.mark.parametrize("k", range(len(PYTHON)))
def test_python_blocks_run(k, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(PYTHON[k], f"{DOC}:python block {k}", "exec"), {"__name__": "__doc_example__"})


def test_the_volume_table_is_what_the_code_measures():
    from test_candy_wrapper import kept

    rows = dict(re.findall(r"\| (twist \d+°|bend \d+°) \| ([\d.]+ \| [\d.]+) \|", TEXT))
    assert len(rows) == 5
    for name, cells in rows.items():
        kind, deg = name.split()
        lbs, dqs = (float(c) for c in cells.split(" | "))
        got = [float(kept(kind, [int(deg[:-1])], m)[0]) for m in ("lbs", "dqs")]
        assert got == pytest.approx([lbs, dqs], abs=6e-4), name
