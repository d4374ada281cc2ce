"""Helpers importable from every test module (``from support import corpus_files``)."""

from __future__ import annotations

import os
import subprocess
import time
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


# ---------------------------------------------------------------- real windows under Xvfb (see conftest's xvfb)
def display_env(display: str) -> dict:
    """The environment for a program on X display ``display`` (no Wayland)."""
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    return env


def red_mask(img) -> np.ndarray:
    """(H, W) bool: the strongly red pixels of an RGB(A) image (figures drawn in ``#ff1010``)."""
    img = np.asarray(img)[..., :3].astype(int)
    return (img[..., 0] >= 1.6 * img[..., 1:].max(-1)) & (img[..., 0] >= 60)


def wait_for_window(env: dict, proc: subprocess.Popen, timeout: float = 90.0, settle: float = 0.5) -> None:
    """Wait until the quatrig window exists (start-up — Python, numba, GL — is slow on a loaded machine)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"quatrig play exited early ({proc.returncode}): {proc.stderr.read()[-2000:]}")
        found = subprocess.run(["xdotool", "search", "--name", "quatrig"], env=env, capture_output=True, timeout=10)
        if found.returncode == 0 and found.stdout.strip():
            time.sleep(settle)  # let it draw its first frames
            return
        time.sleep(0.3)
    raise AssertionError(f"no quatrig window appeared within {timeout:.0f} s")


def peak_bytes(fn) -> int:
    """Peak bytes Python allocated while ``fn()`` ran (tracemalloc); a FormatError it raises is expected."""
    import tracemalloc
    import warnings

    from quatrig import FormatError

    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                fn()
            except FormatError:
                pass
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def code_blocks(doc: str, lang: str = "python") -> list[str]:
    """The fenced ```lang blocks of ``doc`` (a path relative to the project), in order."""
    import re

    text = (ROOT / doc).read_text(encoding="utf-8")
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)
