"""Headless Chromium for the web tests, and waiting on a page without Playwright's ``wait_for_function``.

``wait_for_function`` polls by evaluating the predicate inside the page with ``eval``, which a page's
Content-Security-Policy without 'unsafe-eval' (the standalone player's, the server's) forbids; ``evaluate``
is exempt.
"""

from __future__ import annotations

import contextlib
import shutil
import time

import pytest

#: WebGL2 on SwiftShader in headless Chromium (``--use-gl=swiftshader`` gives no WebGL at all).
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-gpu-sandbox", "--mute-audio"]  # fmt: skip


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@contextlib.contextmanager
def launch(extra_args=()):
    """A headless Chromium (skips the test, with the reason, when chromium or playwright is missing)."""
    exe = chromium_path()
    if exe is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright)")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=[*CHROMIUM_ARGS, *extra_args])
        try:
            yield browser
        finally:
            browser.close()


def wait_js(target, expression: str, timeout: float = 30.0, every: float = 0.05):
    """Evaluate ``expression`` in ``target`` (a page or frame) until it is truthy; return its value."""
    deadline = time.monotonic() + timeout
    while True:
        value = target.evaluate(expression)
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {expression}")
        time.sleep(every)
