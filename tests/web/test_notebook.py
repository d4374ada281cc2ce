"""``clip.show()`` in a real JupyterLab, opened by Playwright: the widget draws, Python moves it, it talks back.

One JupyterLab server (``--allow-root``: root in containers), one notebook of three cells:
``clip.show()``, ``w.time = 1.5`` and a print of ``w.time`` after the page seeks.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from web.browser import wait_js

ROOT = Path(__file__).resolve().parents[2]

CELLS = [
    "from web.clips import travelling_wave\nw = travelling_wave().show(height=360, playing=False)\nw",
    "w.time = 1.5",
    "print('TIME=%.3f' % w.time)",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _notebook(path: Path) -> None:
    cells = [{"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [], "source": c}
             for c in CELLS]  # fmt: skip
    nb = {"cells": cells, "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                      "language": "python"}},  # fmt: skip
          "nbformat": 4, "nbformat_minor": 5}  # fmt: skip
    path.write_text(json.dumps(nb), encoding="utf-8")


@pytest.fixture
def lab(tmp_path):
    pytest.importorskip("jupyterlab")
    pytest.importorskip("anywidget")
    port, token = _free_port(), secrets.token_hex(16)
    (tmp_path / "nb").mkdir()
    _notebook(tmp_path / "nb" / "show.ipynb")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    for var, sub in (("JUPYTER_CONFIG_DIR", "cfg"), ("JUPYTER_RUNTIME_DIR", "run"),
                     ("JUPYTERLAB_WORKSPACES_DIR", "ws"), ("JUPYTERLAB_SETTINGS_DIR", "settings")):  # fmt: skip
        env[var] = str(tmp_path / sub)
    cmd = [sys.executable, "-m", "jupyter", "lab", "--allow-root", "--no-browser", f"--port={port}",
           "--ServerApp.ip=127.0.0.1", f"--ServerApp.token={token}", f"--ServerApp.root_dir={tmp_path / 'nb'}",
           "--LabApp.news_url=", "--ServerApp.port_retries=0"]  # fmt: skip
    log = open(tmp_path / "lab.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=1).read()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail("JupyterLab did not start:\n" + (tmp_path / "lab.log").read_text()[-2000:])
                time.sleep(0.3)
        yield f"{base}/lab/tree/show.ipynb?token={token}"
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def _run_cell(page, index: int) -> None:
    cell = page.locator(".jp-Notebook .jp-Cell").nth(index)
    cell.locator(".jp-InputArea-editor").click()
    page.keyboard.press("Control+Enter")


def test_clip_show_in_jupyterlab_draws_and_follows_python(new_page, lab, tmp_path):
    p = new_page(width=1100, height=800)
    page = p.page
    try:
        _check(p, page, lab)
        page.screenshot(path=str(tmp_path / "lab.png"))
    except Exception:
        page.screenshot(path=str(tmp_path / "failure.png"))
        raise


def _check(p, page, lab) -> None:
    page.goto(lab)
    page.wait_for_selector(".jp-Notebook .jp-Cell .jp-InputArea-editor", timeout=30_000)
    try:  # JupyterLab may ask which kernel to use
        page.locator(".jp-Dialog button.jp-mod-accept").click(timeout=8_000)
    except Exception:  # noqa: BLE001 - no dialog: fine
        pass
    page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=30_000)
    _run_cell(page, 0)
    wait_js(page, "window.quatrigPlayer && window.quatrigPlayer.isReady", 30)
    st = page.evaluate("window.quatrigPlayer.state()")
    assert st["items"][0]["joints"] == 31 and st["playing"] is False
    w, h = st["canvas"]
    assert w > 200 and h == 360
    # the widget drew the figure: its colour in the canvas
    img = p.canvas_pixels()
    blue = (img[..., 2].astype(int) > img[..., 0].astype(int) + 40) & (img[..., 3] > 0)
    assert blue.sum() > 200
    before = np.array(page.evaluate("window.quatrigPlayer.jointWorldPositions(0)"))
    # Python → widget: w.time = 1.5 moves the figure
    _run_cell(page, 1)
    wait_js(page, "Math.abs(window.quatrigPlayer.time - 1.5) < 1e-6", 15)
    after = np.array(page.evaluate("window.quatrigPlayer.jointWorldPositions(0)"))
    assert abs((after - before)[0, 0] - 0.4 * 1.5) < 1e-3  # the hips travel 0.4 units/s along X
    # widget → Python: a seek in the page reaches w.time
    page.evaluate("window.quatrigPlayer.seek(0.75)")
    page.wait_for_timeout(300)
    _run_cell(page, 2)
    out = page.locator(".jp-Notebook .jp-Cell").nth(2).locator(".jp-OutputArea-output")
    out.wait_for(timeout=15_000)
    assert "TIME=0.750" in out.inner_text()
    # keys in the widget are the player's: Space pauses/plays, and D D does not delete the notebook's cell
    page.locator(".qt-root canvas").click()
    page.keyboard.press("Space")
    assert page.evaluate("window.quatrigPlayer.playing") is True
    page.keyboard.press("d")
    page.keyboard.press("d")
    assert page.locator(".jp-Notebook .jp-Cell").count() == len(CELLS)
    errors = [e for e in p.errors if "quatrig" in e.lower() or "pageerror" in e]
    assert errors == []
