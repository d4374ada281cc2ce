"""Shared test fixtures: the third-party corpus (skipped when absent) and small helpers."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from support import CORPUS, FIXTURES


@pytest.fixture
def corpus_dir() -> Path:
    """The corpus folder; the test is skipped when it is absent."""
    if not CORPUS.is_dir():
        pytest.skip(f"third-party corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture
def fixtures_dir() -> Path:
    return FIXTURES


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def calls(monkeypatch) -> list[str]:
    """Names of the numba kernels (``quatrig._kernels.run``) run during the test."""
    from quatrig import _kernels

    seen: list[str] = []
    real = _kernels.run

    def spy(name, *args):
        seen.append(name)
        return real(name, *args)

    monkeypatch.setattr(_kernels, "run", spy)
    return seen


@pytest.fixture(scope="session")
def xvfb():
    """A private Xvfb display (':N') for real-window tests; skipped when Xvfb is not installed."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(10)
