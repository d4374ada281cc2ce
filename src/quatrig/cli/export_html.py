"""``quatrig export-html FILE... -o clip.html``: one HTML file with the player and the motion, opens offline."""

from __future__ import annotations

from .serve import add_player_options, player_options


def register(sub) -> None:
    p = sub.add_parser("export-html", help="write a self-contained HTML player (opens from disk, offline)",
                       description="Write one HTML file with the player and the motion inlined: it opens from "
                       "disk, offline, and can be mailed to someone.")  # fmt: skip
    add_player_options(p)
    p.add_argument("-o", "--output", required=True, help="the .html file to write")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from ..web.export import export_html

    out = export_html(args.files, args.output, overwrite=args.force, body=args.body, **player_options(args))
    print(f"wrote {out} ({Path(out).stat().st_size / 1e6:.1f} MB)")
    return 0
