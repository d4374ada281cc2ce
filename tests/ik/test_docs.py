"""docs/ik.md: every ```python block runs as written, every ```toml block is a valid timeline."""

import pytest

from quatrig.io.timeline import loads
from support import ROOT, code_blocks

DOC = ROOT / "docs/ik.md"
PYTHON = code_blocks("docs/ik.md", "python")
TOML = code_blocks("docs/ik.md", "toml")


def test_the_doc_has_examples():
    assert len(PYTHON) >= 5 and len(TOML) >= 1


@pytest.mark.parametrize("k", range(len(PYTHON)))
def test_python_blocks_run(k):
    exec(compile(PYTHON[k], f"{DOC}:python block {k}", "exec"), {"__name__": "__doc_example__"})


@pytest.mark.parametrize("k", range(len(TOML)))
def test_toml_blocks_are_timelines(k):
    tl = loads(TOML[k], "toml", path=f"{DOC}:toml block {k}")
    assert tl.constraints and tl.skeleton.limits is not None
