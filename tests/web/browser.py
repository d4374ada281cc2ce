"""Waiting on a page without Playwright's ``wait_for_function``.

Its polling evaluates the predicate inside the page with ``eval``, which a page's Content-Security-Policy
without 'unsafe-eval' (the standalone player's, the server's) forbids; ``evaluate`` is exempt.
"""

from __future__ import annotations

import time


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
