"""Pool workers keep glibc's malloc from handing memory back between files (``_worker.tune_malloc``)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's mallopt only")

_PROBE = textwrap.dedent(
    """
    import resource, sys
    from quatrig.dataset._worker import tune_malloc
    SIZES = (1_300_000, 3 << 20, 40 << 20)  # a file's bytes, its arrays, a batch's features (bytes)
    applied = tune_malloc() if sys.argv[1] == "tuned" else False
    def faults():
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    def round_of_work():  # what a worker does file after file: buffers of the same sizes, used, freed
        for size in SIZES:
            b = bytearray(size); b[::4096] = b"x" * len(b[::4096]); del b
    round_of_work()
    f0 = faults()
    for _ in range(20):
        round_of_work()
    print(applied, faults() - f0)
    """
)


def _probe(mode: str, **env) -> tuple[str, int]:
    e = {**os.environ, **env}
    for k in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):
        if k not in env:
            e.pop(k, None)
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], env=e, capture_output=True, text=True, check=True)
    applied, faults = out.stdout.split()
    return applied, int(faults)


def test_tuned_worker_reuses_its_memory_instead_of_faulting_it_in_again():
    applied, tuned = _probe("tuned")
    _, default = _probe("default")
    assert applied == "True"
    # 20 rounds: glibc's defaults map the 40 MB buffer (past its 32 MB dynamic limit) afresh every time
    # (~10,000 faults a round); tuned, the heap keeps it
    assert default > 20_000
    assert tuned < default / 20


def test_a_users_malloc_environment_is_left_alone():
    applied, _ = _probe("tuned", MALLOC_TRIM_THRESHOLD_="65536")
    assert applied == "False"


def test_pool_workers_tune_malloc(monkeypatch):
    from quatrig.dataset import _worker

    calls = []
    monkeypatch.setattr(_worker, "tune_malloc", lambda *a: calls.append(a) or True)
    monkeypatch.setattr(_worker, "WORKER_ENV", {})  # this process's environment stays as it is
    monkeypatch.setattr("signal.signal", lambda *a: None)  # init_worker leaves Ctrl-C to the parent
    _worker.init_worker()
    assert calls == [()]
