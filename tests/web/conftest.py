"""Browser fixtures: Debian's Chromium driven by Playwright (skipped, with the reason, when either is missing)."""

from __future__ import annotations

import numpy as np
import pytest


def need_bundle() -> None:
    from quatrig.web.bundle import BUILD_HELP, has_bundle

    if not has_bundle():
        pytest.skip(BUILD_HELP)


@pytest.fixture(scope="session")
def browser():
    """A headless Chromium (session-wide)."""
    from web.browser import launch

    need_bundle()
    with launch() as b:
        yield b


class Page:
    """A Playwright page at 960×540 that records console errors and page errors."""

    def __init__(self, browser, width: int = 960, height: int = 540) -> None:
        self.context = browser.new_context(viewport={"width": width, "height": height}, device_scale_factor=1)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))

    def open(self, url: str, timeout: float = 30.0) -> None:
        from web.browser import wait_js

        self.page.goto(url)
        wait_js(self.page, "window.quatrigPlayer && (window.quatrigPlayer.isReady || window.quatrigPlayer.error)",
                timeout)  # fmt: skip
        err = self.page.evaluate("window.quatrigPlayer.error")
        assert err is None, err

    def js(self, expr: str, arg=None):
        return self.page.evaluate(expr, arg)

    def state(self) -> dict:
        return self.js("window.quatrigPlayer.state()")

    def canvas_pixels(self) -> np.ndarray:
        """(H, W, 4) uint8 of a freshly drawn frame (read through the player's capture())."""
        import base64
        import io

        from PIL import Image

        url = self.js("window.quatrigPlayer.capture()")
        img = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGBA")
        return np.asarray(img)

    def close(self) -> None:
        self.context.close()


@pytest.fixture
def new_page(browser):
    pages: list[Page] = []

    def make(**kw) -> Page:
        p = Page(browser, **kw)
        pages.append(p)
        return p

    yield make
    for p in pages:
        p.close()
