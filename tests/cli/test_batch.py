"""``quatrig batch`` and ``quatrig info OUT.zarr``: through main() and once as a process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quatrig
from quatrig.cli.main import main

pytest.importorskip("zarr", minversion="3")
SRC = str(Path(quatrig.__file__).resolve().parents[1])


@pytest.fixture(scope="module")
def motion_dir(tmp_path_factory):
    from quatrig.dataset._synthetic import make_dataset

    d = tmp_path_factory.mktemp("batch_src")
    info = make_dataset(d, 14, seed=5, frames=(20, 40), broken=2)
    return d, info


def run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_batch_then_info(capsys, motion_dir, tmp_path):
    d, info = motion_dir
    out = tmp_path / "m.zarr"
    code, text, err = run(capsys, "batch", d, "-o", out, "--features", "world_positions,root,contacts",
                          "--window", "16", "--stride", "4", "--workers", "1", "-q")  # fmt: skip
    assert code == 0, err
    assert "12 clips ok, 2 failed, 0 pending" in text and "skipped 0 unchanged" in text
    for path in info["broken"]:
        assert f"failed: {path}:" in text
    code, text, err = run(capsys, "info", out)
    assert code == 0, err
    assert "14 (" in text and "12 clips ok, 2 failed; complete" in text
    assert "features    world_positions, root, contacts  (float32)" in text
    assert "windows" in text and "of 16 frames, stride 4" in text
    frames = sum(len(quatrig.load(p)) for p in info["files"] if p not in info["broken"])
    assert f"world_positions  ({frames} × 31 × 3) float32  mean" in text
    assert f"root             ({frames} × 4) float32" in text and "contact joints: LeftFoot" in text
    for path in info["broken"]:
        assert f"    {path}:" in text
    code, text, _ = run(capsys, "info", out, "--json")
    j = json.loads(text)
    assert j["clips_ok"] == 12 and len(j["failed"]) == 2 and j["complete"] and j["frames"] == frames
    (g,) = j["groups"]
    assert g["arrays"]["contacts"]["dtype"] == "bool" and g["arrays"]["contacts"]["shape"] == [frames, 4]
    assert np.isfinite(g["stats"]["world_positions"]["std"]).all()
    # again: everything is skipped
    code, text, _ = run(capsys, "batch", d, "-o", out, "--features", "world_positions,root,contacts",
                        "--window", "16", "--stride", "4", "--workers", "1", "-q")  # fmt: skip
    assert code == 0 and "read 0 files" in text and "skipped 14 unchanged" in text


def test_batch_errors_are_one_line(capsys, motion_dir, tmp_path):
    d, info = motion_dir
    out = tmp_path / "e.zarr"
    code, _, err = run(capsys, "batch", d, "-o", out, "--strict", "--workers", "1", "-q")
    assert code == 1 and err.count("\n") == 1 and "strict" in err and ":" in err
    assert any(err.startswith(f"quatrig batch: error: {p}:") for p in info["broken"]), err
    code, _, err = run(capsys, "batch", d, "-o", out, "--features", "root", "--workers", "1", "-q")
    assert code == 1 and "--force" in err  # other settings than the store's
    code, _, err = run(capsys, "batch", tmp_path / "nothing", "-o", tmp_path / "n.zarr")
    assert code == 1 and "no such file or folder" in err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--features", "speed"], "unknown feature"),
        (["--stride", "4"], "--stride needs --window"),
        (["--workers", "2", "--scheduler", "local"], "not allowed with"),
        (["--window", "0"], "positive"),
    ],
)
def test_batch_usage_errors(capsys, motion_dir, tmp_path, args, message):
    d, _ = motion_dir
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(d), "-o", str(tmp_path / "u.zarr"), *args])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_batch_as_a_process(motion_dir, tmp_path):
    d, _ = motion_dir
    out = tmp_path / "p.zarr"
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), QUATRIG_PROGRESS="1")
    res = subprocess.run([sys.executable, "-m", "quatrig", "batch", str(d), "-o", str(out), "--workers", "2"],
                         capture_output=True, text=True, timeout=120, env=env)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "pool of 2 processes" in res.stdout
    assert "14/14 files" in res.stderr and "MB/s" in res.stderr and "eta" in res.stderr  # the progress bar
    res = subprocess.run([sys.executable, "-m", "quatrig", "info", str(out)], capture_output=True, text=True,
                         timeout=120, env=env)  # fmt: skip
    assert res.returncode == 0 and "12 clips ok, 2 failed; complete" in res.stdout
