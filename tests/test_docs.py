"""The Python examples in README.md and docs/*.md run as written (in a folder with a walk.bvh)."""

from __future__ import annotations

import os
import re

import pytest

import quatrig
from support import ROOT

DOCS = ["README.md", "docs/quaternions.md", "docs/skeleton.md", "docs/rendering.md", "docs/web.md"]
NEEDS_DISPLAY = "# needs a display"


def python_blocks(path) -> list[str]:
    text = (ROOT / path).read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_every_listed_doc_has_examples():
    for doc in DOCS:
        assert python_blocks(doc), doc


@pytest.mark.parametrize("doc", DOCS)
def test_doc_examples_run(doc, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # the docs say: `quatrig convert examples/wave.toml walk.bvh` gives a walk.bvh to try things on
    quatrig.save(quatrig.load(ROOT / "examples" / "wave.toml"), tmp_path / "walk.bvh")
    namespace: dict = {"__name__": "__doc_example__"}
    ran = 0
    for block in python_blocks(doc):
        if block.lstrip().startswith(NEEDS_DISPLAY):
            continue
        if "quatrig.render" in block:
            pytest.importorskip("moderngl")
            from quatrig.render.context import create_offscreen_context

            try:
                create_offscreen_context()
            except quatrig.RenderError as exc:
                pytest.skip(f"no OpenGL context: {exc}")
        exec(compile(block, f"{doc} example {ran + 1}", "exec"), namespace)
        ran += 1
    assert ran > 0
    if doc == "docs/rendering.md":
        assert os.path.getsize("walk.mp4") > 0 and os.path.getsize("two.png") > 0
