"""``quatrig serve`` and ``quatrig export-html`` from the command line."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

from quatrig.cli.main import main
from support import FIXTURES

ROOT = Path(__file__).resolve().parents[2]
BVH = FIXTURES / "bvh" / "simple.bvh"


@pytest.fixture
def bundle():
    from quatrig.web.bundle import BUILD_HELP, has_bundle

    if not has_bundle():
        pytest.skip(BUILD_HELP)


def test_export_html_writes_one_self_contained_file(tmp_path, bundle, capsys):
    out = tmp_path / "clip.html"
    assert main(["export-html", str(BVH), "-o", str(out), "--paused", "--time", "0.5"]) == 0
    assert "wrote" in capsys.readouterr().out
    page = out.read_text(encoding="utf-8")
    assert page.count('<script type="module">') == 1 and 'src="' not in page  # nothing fetched
    assert "https://" not in page.split("quatrig-config")[1][:2000]
    assert re.search(r'id="quatrig-glb-0">\s*Z2xURg', page)  # base64 of b"glTF"
    assert str(BVH.parent) not in page  # a mailed page does not tell where the file was
    # never overwritten without --force
    assert main(["export-html", str(BVH), "-o", str(out)]) == 1
    assert "--force" in capsys.readouterr().err
    assert main(["export-html", str(BVH), str(BVH), "-o", str(out), "--force"]) == 0
    assert out.read_text(encoding="utf-8").count('id="quatrig-glb-') == 2


def test_export_html_errors_are_one_line(tmp_path, bundle, capsys):
    assert main(["export-html", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "x.html")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("quatrig export-html: error:") and "missing.bvh" in err and "\n" not in err


def test_serve_prints_the_url_and_serves_the_page(tmp_path, bundle):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    env.pop("DISPLAY", None)
    proc = subprocess.Popen([sys.executable, "-m", "quatrig", "serve", str(BVH), "--port", "0", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:\d+/", line)
        assert m, line + proc.stderr.read()
        page = urllib.request.urlopen(m.group(0), timeout=10).read().decode()
        assert 'id="quatrig-config"' in page and "simple.bvh" in page
    finally:
        proc.terminate()
        proc.wait(10)


def test_serve_help_lists_the_options(capsys):
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    text = capsys.readouterr().out
    for opt in ("--port", "--host", "--no-browser", "127.0.0.1"):
        assert opt in text


def test_export_html_reads_timelines_and_refuses_bad_files(tmp_path, bundle, capsys):
    assert main(["export-html", str(ROOT / "examples" / "wave.toml"), "-o", str(tmp_path / "wave.html")]) == 0
    assert "wave.toml" in (tmp_path / "wave.html").read_text(encoding="utf-8")
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    assert main(["export-html", str(bad), "-o", str(tmp_path / "bad.html")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("quatrig export-html: error:") and "\n" not in err
    assert not (tmp_path / "bad.html").exists()


@pytest.mark.parametrize(("args", "says"), [
    (["--clip", "Nope"], "clip: no animation 'Nope'; the files have 'simple' (or an index from 0 to 0)"),
    (["--clip", "3"], "clip: no animation 3;"),
    (["--speed", "-1"], "speed: expected a number > 0 (1 is real time), got -1"),
    (["--speed", "0"], "speed: expected a number > 0"),
    (["--time", "99"], "time: expected 0 to 0.5 s (the longest animation), got 99"),
    (["--time", "-1"], "time: expected 0 to 0.5 s"),
])  # fmt: skip
def test_export_html_refuses_settings_the_player_would_ignore(tmp_path, bundle, capsys, args, says):
    out = tmp_path / "x.html"
    assert main(["export-html", str(BVH), "-o", str(out), *args]) == 1
    err = capsys.readouterr().err
    assert err.startswith("quatrig export-html: error: ") and says in err and err.count("\n") == 1, err
    assert not out.exists()


def test_export_html_writes_only_html_files(tmp_path, bundle, capsys):
    assert main(["export-html", str(BVH), "-o", str(tmp_path / "m.txt")]) == 1
    assert "m.txt: expected an .html file name" in capsys.readouterr().err and not (tmp_path / "m.txt").exists()
    assert main(["export-html", str(BVH), "-o", str(tmp_path / "m.HTM"), "--clip", "0", "--time", "0.5"]) == 0
