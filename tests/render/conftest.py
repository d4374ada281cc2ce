"""GL fixtures for the render tests: one offscreen context per session, skipped cleanly when none can be made."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def gl_ctx():
    from quatrig.errors import RenderError
    from quatrig.render.context import create_offscreen_context

    try:
        ctx = create_offscreen_context()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")
    yield ctx
    ctx.release()
