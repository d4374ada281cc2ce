"""``quatrig serve FILE...``: play files in the browser, from a local server on 127.0.0.1."""

from __future__ import annotations

import argparse


def add_player_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``serve`` and ``export-html``."""
    p.add_argument("files", nargs="+", metavar="FILE", help="BVH, glTF/GLB or timeline files, shown side by side")
    p.add_argument("--body", action="store_true", help="add quatrig's capsule body to files without a mesh")
    p.add_argument("--time", type=float, default=None, help="start at this time (seconds)")
    p.add_argument("--paused", action="store_true", help="start paused")
    p.add_argument("--speed", type=float, default=None, help="playback speed (default 1)")
    p.add_argument("--clip", default=None, help="animation to show first (name or index)")
    p.add_argument("--dqs", action="store_true", help="dual quaternion skinning (default LBS)")
    p.add_argument("--follow", action="store_true", help="camera follows the first figure")


def player_options(args) -> dict:
    clip = args.clip
    if clip is not None and clip.isdigit():
        clip = int(clip)
    return {
        "time": args.time,
        "playing": False if args.paused else None,
        "speed": args.speed,
        "clip": clip,
        "skinning": "dqs" if args.dqs else None,
        "follow": True if args.follow else None,
    }


def register(sub) -> None:
    what = (
        "Play files in the browser from a local server (127.0.0.1 unless --host says otherwise). It serves "
        "only the player and the given files, converted to glb in memory."
    )
    p = sub.add_parser("serve", help="play files in the browser (local server, 127.0.0.1)", description=what)
    add_player_options(p)
    p.add_argument("--port", type=int, default=8765, help="port (default 8765; a free one when busy; 0: any)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--verbose", action="store_true", help="log every request")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..web.server import serve

    serve(args.files, host=args.host, port=args.port, open_browser=not args.no_browser, body=args.body,
          verbose=args.verbose, **player_options(args))  # fmt: skip
    return 0
