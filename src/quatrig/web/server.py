"""``quatrig serve``: a small local web server for the player and the given files, nothing else.

Security model
--------------
- It binds 127.0.0.1 unless told otherwise (``host=``); another address prints a warning.
- It serves no file system: every file is read and converted to glb in memory at start-up, then served under
  an opaque random id (``/m/<id>.glb``).  A request for anything but the page, the player, the config and
  those ids gets 404 — no directory listing, no path is ever joined with a request, so ``..``, absolute paths,
  ``%2e%2e`` and symlinks cannot reach anything.  A .gltf's own resources are read only from its folder
  (no '..', no symlinks leading out of it: :func:`~quatrig.web.motion.pack_gltf`).
- Bound to a loopback address, it answers only requests whose ``Host`` is ``localhost``, ``127.0.0.1`` or
  ``[::1]`` (with its port): a page on another site cannot reach it by rebinding a DNS name to 127.0.0.1.
- GET and HEAD only; responses carry ``Content-Security-Policy`` (scripts from the server only, no framing),
  ``X-Content-Type-Options: nosniff`` and ``Cache-Control: no-store``.
"""

from __future__ import annotations

import ipaddress
import json
import secrets
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import urlsplit

from ..errors import QuatrigError
from .bundle import bundle_text

__all__ = ["PlayerServer", "serve", "is_loopback", "LOOPBACK_NAMES"]

#: Host names accepted in the Host header when the server is bound to a loopback address.
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")

_CSP = ("default-src 'none'; script-src 'self'; connect-src 'self' blob: data:; img-src 'self' blob: data:; "
        "style-src 'unsafe-inline'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'")  # fmt: skip


def is_loopback(host: str) -> bool:
    """True for 'localhost' and loopback addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class _Handler(BaseHTTPRequestHandler):
    server: PlayerServer
    server_version = "quatrig"
    sys_version = ""

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        if self.server.verbose:
            sys.stderr.write(f"quatrig serve: {self.address_string()} {format % args}\n")

    def _send(self, status: int, body: bytes, ctype: str = "text/plain; charset=utf-8", head: bool = False):
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("X-Frame-Options", "DENY")
        self.send_header("Referrer-Policy", "no-referrer")
        self.send_header("Cross-Origin-Resource-Policy", "same-origin")
        self.send_header("Content-Security-Policy", _CSP)
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _host_ok(self) -> bool:
        host = self.headers.get("Host")
        if host is None:
            return False
        if not self.server.loopback:
            return True
        host = host.strip().lower()
        port = str(self.server.server_address[1])
        for name in LOOPBACK_NAMES:
            if host == name or host == f"{name}:{port}":
                return True
        return False

    def _route(self, head: bool) -> None:
        if not self._host_ok():
            self._send(HTTPStatus.MISDIRECTED_REQUEST, b"quatrig serve: unknown Host\n", head=head)
            return
        path = urlsplit(self.path).path
        res = self.server.resource(path)
        if res is None:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", head=head)
            return
        body, ctype = res
        self._send(HTTPStatus.OK, body, ctype, head=head)

    def do_GET(self):  # noqa: N802 - http.server's name
        self._route(head=False)

    def do_HEAD(self):  # noqa: N802
        self._route(head=True)

    def _refuse(self):
        self._send(HTTPStatus.METHOD_NOT_ALLOWED, b"GET only\n")

    do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _refuse  # noqa: N815


class PlayerServer(ThreadingHTTPServer):
    """Serves the player page, the player bundle and the given motions (glb, under random ids) only.

    Parameters
    ----------
    motions : list of Motion
    host : str
        Address to bind (default 127.0.0.1).
    port : int
        0 picks a free port.
    **options
        Passed to :func:`~quatrig.web.page.player_config` (``camera``, ``time``, ``playing``, …).
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, motions, host: str = "127.0.0.1", port: int = 8765, *, verbose: bool = False, **options):
        from .page import page_html, player_config

        if ":" in host.strip("[]"):
            import socket

            self.address_family = socket.AF_INET6
        self.player_js = bundle_text().encode("utf-8")  # fails early, saying how to build it
        super().__init__((host.strip("[]"), int(port)), _Handler)
        self.loopback = is_loopback(host)
        self.verbose = verbose
        self.motions = list(motions)
        ids = [secrets.token_urlsafe(12) for _ in self.motions]
        config = player_config(self.motions, **options)
        for item, i in zip(config["items"], ids, strict=True):
            item["url"] = f"m/{i}.glb"
        self.config = config
        self._routes: dict[str, tuple[bytes, str]] = {
            "/": (page_html(config, "player.js").encode("utf-8"), "text/html; charset=utf-8"),
            "/player.js": (self.player_js, "text/javascript; charset=utf-8"),
            "/config.json": (json.dumps(config).encode("utf-8"), "application/json"),
        }
        self._routes["/index.html"] = self._routes["/"]
        for m, i in zip(self.motions, ids, strict=True):
            self._routes[f"/m/{i}.glb"] = (m.glb, "model/gltf-binary")

    def resource(self, path: str) -> tuple[bytes, str] | None:
        """(body, content type) for a request path, or None: an exact match in the route table, nothing else."""
        return self._routes.get(path)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        if self.loopback:
            name = "[::1]" if ":" in host else "127.0.0.1"
        else:
            name = f"[{host}]" if ":" in host else host
        return f"http://{name}:{port}/"

    def start(self) -> threading.Thread:
        """Serve in a background thread (for tests and notebooks); ``shutdown()`` stops it."""
        t = threading.Thread(target=self.serve_forever, name="quatrig-serve", daemon=True)
        t.start()
        return t


def _can_open_browser() -> bool:
    import os

    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def serve(sources, *, host: str = "127.0.0.1", port: int = 8765, open_browser: bool = True, body=False,
          block: bool = True, verbose: bool = False, out=None, **options) -> PlayerServer:  # fmt: skip
    """Serve the player for ``sources`` (clips or files, side by side) until interrupted.

    ``port`` busy → a free one is taken.  With ``block=False`` the server runs in a background thread and
    is returned (call ``.shutdown()``).  ``open_browser`` opens the page when there is a display.
    """
    import errno

    from .export import as_motions

    out = out or sys.stdout
    motions = as_motions(sources, body=body)
    try:
        server = PlayerServer(motions, host, port, verbose=verbose, **options)
    except OSError as exc:
        if exc.errno != errno.EADDRINUSE or int(port) == 0:
            raise QuatrigError(f"cannot listen on {host}:{port}: {exc.strerror}") from None
        server = PlayerServer(motions, host, 0, verbose=verbose, **options)
    if not server.loopback:
        print(f"quatrig serve: warning: listening on {host}: anyone who can reach this address can see these "
              "files", file=sys.stderr)  # fmt: skip
    print(f"quatrig serve: {server.url}  ({len(motions)} file{'s' if len(motions) != 1 else ''}; Ctrl+C stops)",
          file=out, flush=True)  # fmt: skip
    if open_browser and _can_open_browser():
        import webbrowser

        threading.Timer(0.3, webbrowser.open, args=(server.url,)).start()
    if not block:
        server.start()
        return server
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("quatrig serve: stopped", file=out)
    finally:
        server.server_close()
    return server
