"""Generated datasets for the dataset tests, built once per session (helpers: dataset_helpers.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from support import corpus_files

pytest.importorskip("zarr", minversion="3")
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def humanoid_set(tmp_path_factory):
    """200 small BVH files of the built-in humanoid (no corpus needed): 4 frame rates, 6 broken."""
    from quatrig.dataset._synthetic import make_dataset

    d = tmp_path_factory.mktemp("humanoid_set")
    info = make_dataset(d, 200, seed=1, frames=(12, 60), broken=6)
    info["dir"] = d
    return info


@pytest.fixture(scope="session")
def corpus_set(tmp_path_factory):
    """80 small files made from the corpus BVH files (several skeletons), 4 broken; skipped without it."""
    files = corpus_files("bvh", "*.bvh")
    if not files:
        pytest.skip("third-party corpus not found")
    from quatrig.dataset._synthetic import make_dataset

    d = tmp_path_factory.mktemp("corpus_set")
    info = make_dataset(d, 80, seed=2, sources=files, frames=(10, 50), broken=4)
    info["dir"] = d
    return info


@pytest.fixture(scope="session")
def store64(humanoid_set, tmp_path_factory):
    """The humanoid set with every feature, float64, built in this process: (path, report)."""
    from quatrig import dataset

    out = tmp_path_factory.mktemp("store64") / "h.zarr"
    report = dataset.build(humanoid_set["dir"], out, "all", workers=1, dtype="float64")
    return out, report
