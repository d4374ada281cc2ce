"""``quatrig demo [NAME]``: a built-in choreography (or the gimbal-lock demo) in a window, or to a video."""

from __future__ import annotations

import sys
from pathlib import Path

from . import _args
from .play import add_window_options
from .render import add_output_options, add_view_options


def demo_names() -> list[str]:
    from ..anim.demos import DEMOS

    return sorted(DEMOS) + ["gimbal", "reach"]


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="show a built-in demo (window, or quatrig-demo.mp4 with no display)",
        description="Play a built-in demo in a window. Names: the choreographies of quatrig.anim.demos "
        "(e.g. wave) and 'gimbal' (one limb moved between the same two orientations by Euler-angle "
        "interpolation and by slerp, side by side, with their tip paths and a plot of the angle curves), 'reach' (the "
        "humanoid's hand following a moving target by IK, joint limits on next to limits off). "
        "With no display and no --out the demo is rendered to quatrig-demo.mp4 (quatrig-demo-NAME.mp4) in the "
        "current folder, or to the next free name (quatrig-demo-2.mp4, ...) when that exists. An explicit --out "
        "is never replaced without --force (nor quatrig-demo.mp4: --force without --out replaces it).",
    )
    p.add_argument("name", nargs="?", default="wave", metavar="NAME", help="demo name (default wave; see above)")
    p.add_argument("-o", "--out", metavar="OUT", help="render to .mp4/.gif/.png instead of opening a window")
    p.add_argument(
        "--plot", metavar="PNG", help="gimbal: where to save the angle-curve plot (default: beside the video)"
    )
    p.add_argument("--list", action="store_true", help="list the demo names and exit")
    add_window_options(p)
    add_view_options(p)
    add_output_options(p)
    p.set_defaults(func=run, parser=p)


def build(name: str, args):
    """(scene, gimbal data or None) of a demo."""
    from ..anim.demos import DEMOS
    from ..errors import QuatrigError
    from ..render.gimbal import gimbal_scene
    from .render import build_scene

    if name == "gimbal":
        scene, data = gimbal_scene()
        scene.show_axes, scene.show_names, scene.show_grid = args.axes, args.names, args.grid
        return scene, data
    if name == "reach":  # IK: the humanoid reaching for a moving target, limits on | limits off
        from ..render.ik_targets import reach_scene

        return reach_scene(args.axes, args.names, args.grid)[0], None
    if name not in DEMOS:
        raise QuatrigError(f"no demo {name!r}; demos: {', '.join(demo_names())}")
    return build_scene([DEMOS[name]()], args), None


def save_plot(data, path: Path, force: bool) -> Path:
    from .. import plot

    _args.check_output(path, force)
    plot.use_agg()
    fig = plot.gimbal_curves(data)
    fig.savefig(path, dpi=100)
    return path


def _curves_path(video: Path) -> Path:
    """Where the gimbal demo's angle-curve plot goes beside ``video``: NAME-curves.png."""
    return video.with_name(video.stem + "-curves.png")


def run(args) -> int:
    from ..errors import QuatrigError
    from ..render.context import has_display
    from ..render.video import output_kind
    from .play import open_window, render_out

    if args.list:
        print("\n".join(demo_names()))
        return 0
    name = args.name
    if name not in demo_names():
        raise QuatrigError(f"no demo {name!r}; demos: {', '.join(demo_names())}")
    headless = not args.out and not has_display()
    if headless:
        base = Path("quatrig-demo.mp4" if name == "wave" else f"quatrig-demo-{name}.mp4")
        out = base
        k = 2
        while not args.force and (out.exists() or (name == "gimbal" and _curves_path(out).exists())):
            out = base.with_name(f"{base.stem}-{k}{base.suffix}")
            k += 1
        args.out = str(out)
        if out != base:
            print(f"note: {base.resolve()} exists; writing {out.name} beside it", file=sys.stderr)
    if args.out:
        output_kind(args.out)
        _args.check_output(args.out, args.force)
        if args.fps is None and output_kind(args.out) == "mp4":
            args.fps = 30.0
    plot_path = None
    if name == "gimbal" and (args.plot or args.out):
        plot_path = Path(args.plot) if args.plot else _curves_path(Path(args.out))
        _args.check_output(plot_path, args.force)
    scene, data = build(name, args)
    if headless:
        print(f"no display: rendering the {name!r} demo to {Path(args.out).resolve()}", file=sys.stderr)
    if args.out:
        code = render_out(scene, args)
    else:
        code = open_window(scene, args, f"quatrig demo {name}", f"playing the {name!r} demo; Esc closes the window")
    if plot_path is not None:
        save_plot(data, plot_path, args.force)
        print(f"wrote {plot_path.resolve()} (Euler angles and angular speed of both paths)")
    return code
