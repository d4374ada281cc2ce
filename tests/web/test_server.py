"""``quatrig serve``'s security model, over real sockets: only the page, the player, the config and the motions.

No browser needed: raw HTTP requests (``http.client`` sends paths as given, so ``..`` and ``%2e%2e`` reach
the server unnormalised).
"""

from __future__ import annotations

import http.client
import json
import os
import socket

import pytest

from quatrig.errors import FormatError, RenderError
from quatrig.io.gltf._container import unpack_glb
from quatrig.web.motion import motion, pack_gltf
from quatrig.web.server import PlayerServer, is_loopback
from support import FIXTURES
from web.clips import travelling_wave


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from quatrig.web.bundle import has_bundle

    if not has_bundle():
        pytest.skip("the player bundle is not built (python -m quatrig.web.build)")
    srv = PlayerServer([motion(travelling_wave()), motion(FIXTURES / "bvh" / "simple.bvh")], "127.0.0.1", 0)
    srv.start()
    yield srv
    srv.shutdown()
    srv.server_close()


def get(srv, path: str, host: str | None = None, method: str = "GET") -> tuple[int, bytes, dict]:
    c = http.client.HTTPConnection(*srv.server_address[:2], timeout=10)
    c.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    if host is not False:
        c.putheader("Host", f"127.0.0.1:{srv.server_address[1]}" if host is None else host)
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, body, dict(r.getheaders())


def test_binds_loopback_by_default(server):
    assert server.server_address[0] == "127.0.0.1"
    assert server.url.startswith("http://127.0.0.1:")
    assert PlayerServer.__init__.__defaults__[0] == "127.0.0.1"
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4")


def test_serves_the_page_the_player_and_the_motions(server):
    status, body, headers = get(server, "/")
    assert status == 200 and b'id="quatrig-config"' in body
    assert "script-src 'self'" in headers["Content-Security-Policy"]
    assert headers["X-Content-Type-Options"] == "nosniff"
    status, js, headers = get(server, "/player.js")
    assert status == 200 and headers["Content-Type"].startswith("text/javascript") and len(js) > 100_000
    config = json.loads(get(server, "/config.json")[1])
    urls = [it["url"] for it in config["items"]]
    assert len(urls) == 2 and len(set(urls)) == 2
    for url, m in zip(urls, server.motions, strict=True):
        assert "simple" not in url and "travel" not in url  # opaque ids, not file names
        status, glb, headers = get(server, "/" + url)
        assert status == 200 and glb == m.glb and headers["Content-Type"] == "model/gltf-binary"


@pytest.mark.parametrize(
    "path",
    ["/..", "/../", "/../../../../etc/passwd", "/m/../player.js/..", "/%2e%2e/%2e%2e/etc/passwd",
     "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd", "/..%2f..%2fetc%2fpasswd", "//etc/passwd", "/etc/passwd",
     "/tmp", f"/{os.getcwd()}", "/m/", "/m", "/static/", "/static/player.js", "/src/quatrig/web/static/player.js",
     "/simple.bvh", "/tests/fixtures/bvh/simple.bvh", "/m/simple.glb", "/index.html/..", "/\\..\\..\\etc\\passwd",
     "/player.js%00.html", "http://evil.example/etc/passwd"],
)  # fmt: skip
def test_refuses_everything_else(server, path):
    status, body, _ = get(server, path)
    if path == "http://evil.example/etc/passwd":  # an absolute URI: its path /etc/passwd is not served either
        assert status in (404, 421)
    else:
        assert status == 404, (path, status)
    assert b"root:" not in body and b"HIERARCHY" not in body


def test_no_directory_listing(server):
    for path in ("/m/", "/./", "/?C=M;O=D"):
        status, body, _ = get(server, path)
        assert b"Directory listing" not in body and b"<li>" not in body
    assert get(server, "/?x=1")[0] == 200  # a query string does not change what is served


@pytest.mark.parametrize("host", ["evil.example", "evil.example:{port}", "127.0.0.1.nip.io:{port}", "localhost.evil",
                                  "127.0.0.1:1", "192.168.0.10:{port}", "", "[::2]:{port}"])  # fmt: skip
def test_foreign_host_headers_refused(server, host):
    status, body, _ = get(server, "/", host=host.format(port=server.server_address[1]))
    assert status == 421 and b"quatrig-config" not in body
    assert get(server, "/player.js", host=host.format(port=server.server_address[1]))[0] == 421


def test_missing_host_header_refused(server):
    assert get(server, "/", host=False)[0] == 421


@pytest.mark.parametrize("host", ["localhost:{port}", "127.0.0.1:{port}", "LOCALHOST:{port}", "localhost"])
def test_loopback_host_names_accepted(server, host):
    assert get(server, "/", host=host.format(port=server.server_address[1]))[0] == 200


def test_other_methods_refused(server):
    for method in ("POST", "PUT", "DELETE"):
        assert get(server, "/", method=method)[0] == 405
    status, body, _ = get(server, "/", method="HEAD")
    assert status == 200 and body == b""


def test_gltf_resources_stay_in_their_folder(tmp_path):
    """A .gltf may only name files beside it: no '..', no absolute paths, no symlinks out of its folder."""
    secret = tmp_path / "secret.bin"
    secret.write_bytes(b"\0" * 64)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "inside.bin").write_bytes(b"\0" * 64)
    (tmp_path / "d" / "link.bin").symlink_to(secret)

    def gltf(uri: str):
        f = tmp_path / "d" / "x.gltf"
        f.write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 64}],
                                 "bufferViews": [{"buffer": 0, "byteLength": 64}]}))  # fmt: skip
        return f

    assert pack_gltf(gltf("inside.bin"))[:4] == b"glTF"
    # images too: beside the .gltf they are inlined (bufferView + mimeType), elsewhere refused
    (tmp_path / "d" / "skin.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 16)
    f = tmp_path / "d" / "img.gltf"
    for uri, ok in (("skin.png", True), ("../secret.bin", False), (str(tmp_path / "d" / "skin.png"), False)):
        f.write_text(json.dumps({"asset": {"version": "2.0"}, "images": [{"uri": uri}]}))
        if ok:
            doc = json.loads(unpack_glb(pack_gltf(f))[0])
            assert doc["images"][0] == {"bufferView": 0, "mimeType": "image/png"}
        else:
            with pytest.raises(FormatError, match="refusing"):
                pack_gltf(f)
    for uri in ("../secret.bin", "%2e%2e/secret.bin", str(secret), "file:///etc/passwd", "link.bin",
                "sub/../../secret.bin"):  # fmt: skip
        with pytest.raises(FormatError, match="refusing"):
            pack_gltf(gltf(uri))


def test_corpus_gltf_packs_with_its_embedded_buffers(corpus_dir):
    m = motion(corpus_dir / "gltf" / "SimpleSkin.gltf")
    assert m.glb[:4] == b"glTF" and m.animations and len(m.joint_nodes) == 2


def test_without_the_bundle_serve_says_how_to_build_it(monkeypatch, tmp_path):
    from quatrig.web import bundle

    monkeypatch.setattr(bundle, "bundle_path", lambda: tmp_path / "missing" / "player.js")
    with pytest.raises(RenderError, match="python -m quatrig.web.build"):
        PlayerServer([motion(travelling_wave())], "127.0.0.1", 0)


def test_busy_port_falls_back_to_a_free_one(server, capsys):
    from quatrig.web.server import serve

    busy = server.server_address[1]
    srv = serve([travelling_wave()], port=busy, open_browser=False, block=False)
    try:
        assert srv.server_address[1] != busy
        assert srv.url in capsys.readouterr().out
    finally:
        srv.shutdown()
        srv.server_close()


def test_socket_is_not_reachable_on_other_interfaces(server):
    """Bound to 127.0.0.1: a connection to another local address of this machine is refused."""
    try:
        other = socket.gethostbyname(socket.gethostname())
    except OSError:
        pytest.skip("no other address")
    if other.startswith("127."):
        pytest.skip(f"the host name resolves to a loopback address ({other})")
    with pytest.raises(OSError):
        socket.create_connection((other, server.server_address[1]), timeout=2).close()
