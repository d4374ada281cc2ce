"""The notebook widget's Python side, and its HTML fallback rendered in Chromium (an iframe of the page)."""

from __future__ import annotations

import pytest

import quatrig
from web.browser import wait_js
from web.clips import travelling_wave, two_animations


@pytest.fixture
def bundle():
    from quatrig.web.bundle import BUILD_HELP, has_bundle

    if not has_bundle():
        pytest.skip(BUILD_HELP)


def test_import_quatrig_stays_free_of_the_notebook():
    import subprocess
    import sys

    code = "import sys, quatrig; print(sorted(m for m in sys.modules if m.split('.')[0] in "
    code += "('anywidget', 'traitlets', 'ipywidgets') or m.startswith('quatrig.web')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert callable(quatrig.show)


def test_widget_traits_carry_the_glb_and_the_state(bundle):
    pytest.importorskip("anywidget")
    clips = two_animations()
    w = quatrig.show([clips], clip="bow", time=0.5, playing=False, speed=0.5)
    assert w.glb[:4] == b"glTF" and w.more_glbs == []
    assert (w.time, w.playing, w.speed, w.clip) == (0.5, False, 0.5, "bow")
    assert w.animations == ["wave", "bow"]
    assert w._config["items"][0]["animations"] == ["wave", "bow"]
    assert "export" in w._esm and len(w._esm) > 100_000  # the same bundle as the page
    w.clip = 1
    w.time = 1.25
    assert w.get_state()["time"] == 1.25 and w.get_state()["clip"] == 1
    bundle_, _ = w._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle_
    assert bundle_["text/html"].startswith("<iframe srcdoc=")
    lean = quatrig.show(clips[0], fallback=False)._repr_mimebundle_()[0]
    assert "text/html" not in lean and "application/vnd.jupyter.widget-view+json" in lean


def test_clip_show_is_quatrig_show(bundle):
    pytest.importorskip("anywidget")
    w = travelling_wave().show(height=300)
    assert w.height == 300 and w._config["items"][0]["name"] == "travel"


def test_html_fallback_plays_in_an_iframe(bundle, new_page, monkeypatch):
    from quatrig.web import widget

    def no_anywidget():
        raise ImportError("anywidget")

    monkeypatch.setattr(widget, "widget_class", no_anywidget)
    out = quatrig.show(travelling_wave(), playing=False, time=1.0)
    assert isinstance(out, widget.HTMLPlayer)
    html = out._repr_html_()
    p = new_page()
    p.page.set_content(f"<!doctype html><body style='margin:0'>{html}</body>")
    frame = p.page.frames[1]
    wait_js(frame, "window.quatrigPlayer && window.quatrigPlayer.isReady", 30)
    st = frame.evaluate("window.quatrigPlayer.state()")
    assert st["time"] == 1.0 and st["playing"] is False and st["items"][0]["joints"] == 31
    assert p.errors == []
