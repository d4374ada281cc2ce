"""Helpers importable from every test module (``from support import corpus_files``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "fixtures"
#: ../shared/corpus beside the project (override with QUATRIG_CORPUS).
CORPUS = Path(os.environ.get("QUATRIG_CORPUS", ROOT.parent / "shared" / "corpus"))


def corpus_files(kind: str, pattern: str = "*") -> list[Path]:
    """Files of ``CORPUS/kind`` matching ``pattern`` ([] when the corpus is absent)."""
    d = CORPUS / kind
    return sorted(d.glob(pattern)) if d.is_dir() else []


def same_rotation(a, b, atol: float = 1e-9) -> bool:
    """True where unit quaternions a and b are the same rotation (q ~ -q)."""
    d = np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1))
    return bool(np.all(np.abs(d - 1.0) <= atol))
