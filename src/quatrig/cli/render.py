"""``quatrig render``: clips to PNG, GIF or MP4 with no display."""

from __future__ import annotations

import sys


def add_view_options(p) -> None:
    """Options shared by render, play and demo (what to show and how)."""
    g = p.add_argument_group("view")
    views = "front, back, left, right, side, top, three-quarter (default)"
    g.add_argument("--camera", metavar="VIEW",
                   help=f"{views}, or YAW,PITCH[,DIST] in degrees; 'follow' (or follow,VIEW) tracks travelling "
                   "figures. The camera frames what is rendered (one frame for a PNG)")  # fmt: skip
    g.add_argument("--axes", action="store_true", help="draw each joint's local axes (X red, Y green, Z blue)")
    g.add_argument("--names", action="store_true", help="draw joint names")
    g.add_argument("--no-grid", dest="grid", action="store_false", help="hide the ground grid")
    g.add_argument("--color", action="append", metavar="#RRGGBB", help="character colour (repeat for several files)")


def add_output_options(p, default_size: str = "1280x720") -> None:
    g = p.add_argument_group("output")
    g.add_argument("--size", default=default_size, metavar="WxH", help=f"image size in pixels (default {default_size})")
    g.add_argument("--fps", type=float, help="frames per second of the output (default: the clip's; GIF at most 25)")
    g.add_argument("--frames", metavar="A:B", help="only frames A to B-1 (indices at the output fps)")
    g.add_argument("--samples", type=int, default=None,
                   help="multisampling of the figures (0 = off; default 4 on a GPU, 0 on llvmpipe)")  # fmt: skip
    g.add_argument("-f", "--force", action="store_true", help="overwrite an existing output file")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def build_scene(clips, args):
    from ..render.scene import Character, Scene

    colors = list(getattr(args, "color", None) or [])
    chars = [Character(c, color=colors[k] if k < len(colors) else None) for k, c in enumerate(clips)]
    sizes = [ch.size for ch in chars]
    if len(chars) > 1 and max(sizes) > 2.5 * min(sizes):
        # different units (cm, m, inches): show them at the first figure's size
        for ch in chars[1:]:
            ch.scale = sizes[0] / ch.size
            ch.size = sizes[0]
        print(
            f"note: figures of different sizes ({', '.join(f'{s:.3g}' for s in sizes)}) shown at the first's size",
            file=sys.stderr,
        )
    scene = Scene(chars, show_axes=args.axes, show_names=args.names, show_grid=args.grid)
    scene.arrange()
    return scene


def load_clips(paths):
    from .. import load
    from ..anim import Clip
    from ..errors import QuatrigError

    clips = []
    for p in paths:
        c = load(p)
        if not isinstance(c, Clip):
            raise QuatrigError(f"{p}: holds no animation clip to draw (got {type(c).__name__})")
        clips.append(c)
    return clips


def register(sub) -> None:
    p = sub.add_parser(
        "render",
        help="render a motion file to PNG, GIF or MP4 (no display needed)",
        description="Render one or more motion files (anything quatrig.load reads: .bvh, .glb/.gltf, .toml/.json "
        "timelines) to an image or a video, offscreen through EGL. Several files stand side by side.",
        epilog="examples:\n  quatrig render walk.bvh -o walk.mp4\n  quatrig render walk.bvh --frame 40 -o shot.png\n"
        "  quatrig render a.bvh b.bvh -o both.gif --size 640x360 --frames 0:120",
        formatter_class=__import__("argparse").RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="motion file(s)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output .png, .gif or .mp4")
    p.add_argument("--frame", type=int, metavar="N", help="render only frame N (for a .png)")
    add_output_options(p)
    add_view_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import QuatrigError
    from ..render.offscreen import parse_size
    from ..render.output import parse_frames, render_file
    from ..render.video import check_output, output_kind

    kind = output_kind(args.out)
    check_output(args.out, args.force)
    size = parse_size(args.size)
    if args.frame is not None and args.frames is not None:
        raise QuatrigError("give --frame N or --frames A:B, not both")
    frames = parse_frames(args.frames, 0)
    if args.frame is not None:
        if args.frame < 0:
            raise QuatrigError(f"--frame must be >= 0, got {args.frame}")
        frames = slice(args.frame, args.frame + 1)
    scene = build_scene(load_clips(args.files), args)
    if args.frame is not None:
        from ..render.output import frame_times

        n = len(frame_times(scene, args.fps))
        if args.frame >= n:
            raise QuatrigError(f"--frame must be 0..{n - 1} ({n} frames at {args.fps or scene.fps:g} fps); "
                               f"frame {args.frame} is past the end, the selection is empty")  # fmt: skip
    path, n = render_file(
        scene, args.out, size=size, fps=args.fps, frames=frames, camera=args.camera,
        overwrite=args.force, samples=args.samples, progress=False if args.quiet else None,
    )  # fmt: skip
    what = "1 frame" if n == 1 else f"{n} frames"
    print(f"wrote {path} ({kind}, {size[0]}x{size[1]}, {what})", file=sys.stdout)
    return 0
