"""Shared test fixtures: the third-party corpus (skipped when absent) and small helpers."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "fixtures"
#: ../shared/corpus beside the project (override with QUATRIG_CORPUS).
CORPUS = Path(os.environ.get("QUATRIG_CORPUS", ROOT.parent / "shared" / "corpus"))


def corpus_files(kind: str, pattern: str = "*") -> list[Path]:
    """Files of ``CORPUS/kind`` matching ``pattern`` ([] when the corpus is absent)."""
    d = CORPUS / kind
    return sorted(d.glob(pattern)) if d.is_dir() else []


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


def same_rotation(a, b, atol: float = 1e-9) -> bool:
    """True where unit quaternions a and b are the same rotation (q ~ -q)."""
    d = np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1))
    return bool(np.all(np.abs(d - 1.0) <= atol))
