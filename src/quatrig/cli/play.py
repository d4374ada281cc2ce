"""``quatrig play``: a motion file in the interactive window."""

from __future__ import annotations

import sys

from . import _args
from .render import add_input_options, add_output_options, add_view_options, build_scene, load_clips


def add_window_options(p) -> None:
    g = p.add_argument_group("window")
    g.add_argument("--window-size", default="1280x720", metavar="WxH", type=_args.size,
                   help="window size (default 1280x720)")  # fmt: skip
    g.add_argument("--screenshot-after", type=_args.nonnegative_float, metavar="SECONDS",
                   help="save a screenshot this many seconds after the window opens (for tests and docs)")  # fmt: skip
    g.add_argument("--screenshot", metavar="PNG", help="where --screenshot-after saves (default: quatrig-NNN.png)")
    g.add_argument(
        "--quit-after", type=_args.nonnegative_float, metavar="SECONDS", help="close the window after this many seconds"
    )
    g.add_argument("--paused", action="store_true", help="start paused")


def register(sub) -> None:
    p = sub.add_parser(
        "play",
        help="play a motion file in a window (orbit, scrub, step)",
        description="Open a window on one or more motion files (anything quatrig.load reads). Mouse: left-drag "
        "orbit, right/middle-drag pan, wheel zoom, drag the timeline bar to scrub. Keys: space play/pause, "
        "left/right step a frame, [ ] or -/+ speed, Home restart, L loop, A axes, N names, G grid, F frame the "
        "figure, K skinning (DQS/LBS), B bones over the mesh, S screenshot, Esc quit. A file's own skinned meshes "
        "are drawn (GPU-skinned; --skin, --bones, --body, --no-mesh). "
        "With no display, use --out to render to a file instead. Several files (or "
        "--animation all on a glTF file) play side by side.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="motion file(s)")
    p.add_argument("-o", "--out", metavar="OUT", help="render to .png/.gif/.mp4 instead of opening a window")
    add_input_options(p)
    add_window_options(p)
    add_view_options(p)
    add_output_options(p)
    p.set_defaults(func=run, parser=p)


def open_window(scene, args, title: str, announce: str | None = None) -> int:
    from ..render.camera import Camera
    from ..render.output import camera_from_spec
    from ..render.viewer import Viewer

    size = args.window_size
    cam = camera_from_spec(args.camera, scene, size[0] / size[1]) if args.camera else None
    v = Viewer(scene, size=size, title=title, screenshot_after=args.screenshot_after,
               screenshot_path=args.screenshot, quit_after=args.quit_after, camera=cam,
               samples=args.samples)  # fmt: skip
    if args.paused:
        v.player.playing = False
    if announce:
        print(announce, file=sys.stderr)
    assert cam is None or isinstance(cam, Camera) or hasattr(cam, "at")
    v.run()
    return 0


def render_out(scene, args) -> int:
    from ..render.output import render_file

    size = args.size
    path, n = render_file(scene, args.out, size=size, fps=args.fps, frames=args.frames,
                          camera=args.camera, overwrite=args.force, samples=args.samples,
                          progress=False if args.quiet else None)  # fmt: skip
    print(f"wrote {path.resolve()} ({n} frame{'s' if n != 1 else ''}, {size[0]}x{size[1]})")
    return 0


def run(args) -> int:
    from ..errors import QuatrigError
    from ..render.context import has_display
    from ..render.video import output_kind

    if args.out:
        output_kind(args.out)
        _args.check_output(args.out, args.force)
    clips = load_clips(args.files, args)  # a missing or broken file is the first thing to report
    if not args.out and not has_display():
        raise QuatrigError(
            "no display to open a window on (DISPLAY is not set); render to a file instead: "
            f"quatrig play {' '.join(args.files)} --out motion.mp4"
        )
    scene = build_scene(clips, args)
    if args.out:
        return render_out(scene, args)
    title = "quatrig - " + ", ".join(c.clip.name or "clip" for c in scene.characters)
    return open_window(scene, args, title, f"playing {title[10:]} ({scene.duration:.2f} s); Esc closes the window")
