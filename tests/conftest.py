"""Shared test fixtures: the third-party corpus (skipped when absent) and small helpers."""

from __future__ import annotations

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
