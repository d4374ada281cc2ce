"""docs/ik.md: every ```python block runs as written, every ```toml block is a valid timeline."""

import re
from pathlib import Path

import pytest

from quatrig.io.timeline import loads

DOC = Path(__file__).resolve().parents[2] / "docs" / "ik.md"
TEXT = DOC.read_text(encoding="utf-8")
PYTHON = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)
TOML = re.findall(r"```toml\n(.*?)```", TEXT, flags=re.S)


def test_the_doc_has_examples():
    assert len(PYTHON) >= 5 and len(TOML) >= 1


@pytest.mark.parametrize("k", range(len(PYTHON)))
def test_python_blocks_run(k):
    exec(compile(PYTHON[k], f"{DOC}:python block {k}", "exec"), {"__name__": "__doc_example__"})


@pytest.mark.parametrize("k", range(len(TOML)))
def test_toml_blocks_are_timelines(k):
    tl = loads(TOML[k], "toml", path=f"{DOC}:toml block {k}")
    assert tl.constraints and tl.skeleton.limits is not None
