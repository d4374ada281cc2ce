"""quatrig.dataset.open: clips and windows as a sequence of dicts of numpy arrays; pickles for DataLoader workers."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from quatrig import dataset
from quatrig.errors import QuatrigError


@pytest.fixture(scope="module")
def whole(store64):
    return dataset.open(store64[0])


def test_windows_cover_every_clip_with_the_stride(store64, whole):
    ds = dataset.open(store64[0], window=16, stride=5)
    frames = [whole.info(i)["frames"] for i in range(len(whole))]
    assert len(ds) == sum((f - 16) // 5 + 1 for f in frames if f >= 16)
    assert any(f < 16 for f in frames)  # short clips give no window
    k = 0
    for c, f in enumerate(frames):
        clip = whole[c]
        for s in range(0, f - 16 + 1, 5):
            if k % 7 == 0:  # a sample of the windows, all features
                item, info = ds[k], ds.info(k)
                assert info["path"] == whole.info(c)["path"] and (info["first"], info["end"]) == (s, s + 16)
                for name in ds.features:
                    assert np.array_equal(item[name], clip[name][s : s + 16]), (c, s, name)
            k += 1
    assert k == len(ds)


def test_indexing_like_a_sequence(store64, whole):
    n = len(whole)
    assert np.array_equal(whole[-1]["root"], whole[n - 1]["root"])
    assert np.array_equal(whole[np.int64(3)]["root"], whole[3]["root"])
    with pytest.raises(IndexError):
        whole[n]
    with pytest.raises(IndexError):
        whole[-n - 1]
    with pytest.raises(TypeError):
        whole["0"]
    assert sum(1 for _ in whole) == n  # iteration stops at IndexError
    items = dataset.open(store64[0], window=8)
    assert items.stride == 8 and all(v.shape[0] == 8 for v in items[len(items) - 1].values())
    with pytest.raises(QuatrigError, match="window and stride"):
        dataset.open(store64[0], window=0)


def test_pickles_by_path_and_reads_the_same(whole):
    _ = whole[0]  # open handles and fill the cache first
    again = pickle.loads(pickle.dumps(whole))
    assert again._root is None and not again._cache
    for i in (0, 5, len(whole) - 1):
        a, b = whole[i], again[i]
        assert all(np.array_equal(a[k], b[k]) for k in whole.features)
    assert "clips" in repr(whole) and "6 failed files" in repr(whole)


def test_items_are_copies(whole):
    a = whole[2]["world_positions"]
    a[...] = 0
    assert not np.all(whole[2]["world_positions"] == 0)


def test_a_torch_dataloader_takes_it_as_it_is(store64):
    torch = pytest.importorskip("torch")
    from torch.utils.data import DataLoader

    ds = dataset.open(store64[0], window=12, stride=12)
    batch = next(iter(DataLoader(ds, batch_size=4, shuffle=False, num_workers=0)))
    assert batch["world_positions"].shape == (4, 12, 31, 3) and batch["contacts"].dtype == torch.bool


def test_skeletons_and_stats(whole):
    (key,) = whole.skeletons
    sk = whole.skeletons[key]
    assert len(sk) == 31 and sk.names[0] == "Hips"
    assert set(whole.stats[key]) == set(whole.features)
    s = whole.stats[key]["world_positions"]
    frames = sum(r["frames"] for r in whole.manifest if r["status"] == "ok")
    assert s["mean"].shape == (31, 3) and s["std"].shape == (31, 3) and s["count"] == frames
