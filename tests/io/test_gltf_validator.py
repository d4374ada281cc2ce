"""Everything we write passes the Khronos glTF-Validator with 0 errors and 0 warnings.

Needs Node.js and ``npm ci --prefix tools/gltf-validator`` (skipped with the reason otherwise).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import warnings

import numpy as np
import pytest

import quatrig
from quatrig import FrameClip, KeyframeClip, Skeleton, Track
from quatrig.figures import humanoid
from quatrig.io.gltf import write
from quatrig.quat import from_axis_angle
from support import ROOT, corpus_files

TOOL = ROOT / "tools" / "gltf-validator"
SCRIPT = TOOL / "validate.js"


def _validator_or_skip():
    node = shutil.which("node")
    if node is None:
        pytest.skip("Node.js not installed (the Khronos glTF-Validator runs in Node)")
    if not (TOOL / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("glTF-Validator not installed: run `npm ci --prefix tools/gltf-validator`")
    return node


def validate(paths):
    node = _validator_or_skip()
    out = subprocess.run([node, str(SCRIPT), *map(str, paths)], capture_output=True, text=True, timeout=120)
    assert out.returncode in (0, 1), out.stderr
    return {r["file"]: r for r in json.loads(out.stdout)}


def _files(tmp_path):
    sk = humanoid()
    f = 20
    rot = np.tile(sk.rest_rotations, (f, 1, 1))
    ang = np.linspace(0, 2.5, f)
    rot[:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], ang)
    rot[:, sk.index("RightUpperArm")] = from_axis_angle([1, 0, 0], -ang)
    tr = np.tile(sk.offsets, (f, 1, 1))
    tr[:, 0, 2] += np.linspace(0, 1, f)
    walk = FrameClip(sk, rot, tr, fps=30, name="Walk")
    step = FrameClip(sk, rot[::-1], fps=10, name="Steps", interpolation="step")
    small = Skeleton(["root", "arm", "hand"], [-1, 0, 1], [[0, 1, 0], [0.3, 0, 0], [0.25, 0, 0]],
                     rest_rotations=from_axis_angle([0, 1, 0], [0.3, -0.2, 0.1]))  # fmt: skip
    qs = from_axis_angle([0, 0, 1], [0.0, 0.8, -0.4])
    rng = np.random.default_rng(0)
    keys = KeyframeClip(small, rotations={"arm": Track([0, 0.5, 1.2], qs, "cubic", tangents=rng.normal(size=(3, 2, 4))),
                                          "hand": Track([0, 0.5, 1.2], qs, "step")},
                        translations={"root": Track([0.2, 1.0], [[0, 1, 0], [0, 1.2, 0.5]])}, name="Keys")  # fmt: skip
    cm = FrameClip(sk.replace(offsets=sk.offsets * 100), rot, tr * 100, fps=30, name="cm")
    out = []
    for name, clip, opts in [
        ("walk.glb", walk, {}),
        ("walk.gltf", walk, {}),
        ("two.glb", [walk, step], {}),
        ("nomesh.glb", walk, {"mesh": False}),
        ("keys.gltf", keys, {}),
        ("cm.glb", cm, {}),
        ("resampled.glb", keys, {"fps": 24}),
    ]:
        write(clip, tmp_path / name, **opts)
        out.append(tmp_path / name)
    return out


def test_everything_we_write_is_validator_clean(tmp_path):
    _validator_or_skip()
    paths = _files(tmp_path)
    gltf = corpus_files("gltf", "*.gl*")
    if gltf:  # every Khronos sample, read and written again
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for p in gltf:
                clips = quatrig.load(p, animation="all")
                write(clips, tmp_path / f"re_{p.stem}.glb")
                paths.append(tmp_path / f"re_{p.stem}.glb")
    for p in corpus_files("bvh", "*.bvh"):  # every corpus BVH → glTF as `quatrig convert` does it
        clip = quatrig.load(p)
        write(clip, tmp_path / f"bvh_{p.stem}.glb")
        paths.append(tmp_path / f"bvh_{p.stem}.glb")
    reports = validate(paths)
    assert len(reports) == len(paths)
    bad = {
        f: [(m["code"], m["pointer"]) for m in r["messages"] if m["severity"] in ("error", "warning")][:5]
        for f, r in reports.items()
        if r["numErrors"] or r["numWarnings"]
    }
    assert not bad, bad


def test_validator_does_flag_a_broken_file(tmp_path):
    """The check itself can fail: a file with an out-of-range index is reported."""
    _validator_or_skip()
    write(FrameClip(humanoid(), np.tile(humanoid().rest_rotations, (2, 1, 1))), tmp_path / "ok.gltf")
    doc = json.loads((tmp_path / "ok.gltf").read_text())
    doc["nodes"][0]["children"].append(999)
    (tmp_path / "bad.gltf").write_text(json.dumps(doc))
    r = validate([tmp_path / "bad.gltf"])[str(tmp_path / "bad.gltf")]
    assert r["numErrors"] > 0
