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
