"""``quatrig demo [NAME]``: a built-in choreography, or a demo with its own scene (gimbal lock, the candy
wrapper), in a window or to a video.  :data:`SCENE_DEMOS` holds the latter, one entry each."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import _args
from .play import add_window_options
from .render import add_output_options, add_view_options


@dataclass(frozen=True)
class SceneDemo:
    """A demo that builds its own scene (not a choreography of :data:`quatrig.anim.demos.DEMOS`).

    ``build(args)`` returns (scene, data); ``plot(data)`` a matplotlib figure saved beside a rendered video
    (NAME-curves.png) or to ``--plot``; ``what`` says what the plot shows.
    """

    build: Callable
    description: str
    plot: Callable | None = None
    what: str = ""


def _gimbal(args):
    from ..render.gimbal import gimbal_scene

    return gimbal_scene()


def _gimbal_plot(data):
    from .. import plot

    return plot.gimbal_curves(data)


def _twist(args):
    from ..render.twist import twist_scene

    return twist_scene(show_bones=True)


def _reach(args):
    from ..render.ik_targets import reach_scene

    return reach_scene()[0], None


def _twist_plot(data):
    from ..render.twist import twist_curves

    return twist_curves(data)


#: name -> demo with its own scene; one entry per demo.
SCENE_DEMOS: dict[str, SceneDemo] = {
    "gimbal": SceneDemo(_gimbal, "one limb moved between the same two orientations by Euler-angle interpolation and "
                        "by slerp, side by side, with their tip paths", _gimbal_plot,
                        "Euler angles and angular speed of both paths"),
    "twist": SceneDemo(_twist, "the candy wrapper: one arm skinned by linear blend (LBS) and by dual quaternions "
                       "(DQS) side by side, the forearm twisting to 179 degrees and the elbow bending 135, with "
                       "the volume each keeps", _twist_plot, "volume kept by LBS and DQS"),
    "reach": SceneDemo(_reach, "the humanoid's hand following a moving target by IK, joint limits on next to limits "
                       "off"),
}  # fmt: skip


def demo_names() -> list[str]:
    from ..anim.demos import DEMOS

    return sorted(DEMOS) + list(SCENE_DEMOS)


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="show a built-in demo (window, or quatrig-demo.mp4 with no display)",
        description="Play a built-in demo in a window. Names: the choreographies of quatrig.anim.demos "
        "(e.g. wave: the generated body with its bones); "
        + "; ".join(f"'{k}' ({v.description})" for k, v in SCENE_DEMOS.items())
        + ". A demo with a plot writes it beside a rendered video (NAME-curves.png) or to --plot. "
        "With no display and no --out the demo is rendered to quatrig-demo.mp4 (quatrig-demo-NAME.mp4) in the "
        "current folder, or to the next free name (quatrig-demo-2.mp4, ...) when that exists. An explicit --out "
        "is never replaced without --force (nor quatrig-demo.mp4: --force without --out replaces it).",
    )
    p.add_argument("name", nargs="?", default="wave", metavar="NAME", help="demo name (default wave; see above)")
    p.add_argument("-o", "--out", metavar="OUT", help="render to .mp4/.gif/.png instead of opening a window")
    plotted = ", ".join(k for k, v in SCENE_DEMOS.items() if v.plot is not None)
    p.add_argument("--plot", metavar="PNG", help=f"{plotted}: where to save the plot (default: beside the video)")
    p.add_argument("--list", action="store_true", help="list the demo names and exit")
    add_window_options(p)
    add_view_options(p)
    add_output_options(p)
    p.set_defaults(func=run, parser=p)


def build(name: str, args):
    """(scene, the demo's data or None) of a demo."""
    from ..anim.demos import DEMOS
    from ..errors import QuatrigError
    from .render import build_scene

    if name in SCENE_DEMOS:
        scene, data = SCENE_DEMOS[name].build(args)
        scene.show_axes, scene.show_names, scene.show_grid = args.axes, args.names, args.grid
        if getattr(args, "bones", False):
            scene.show_bones = True
        if getattr(args, "skin", None) and scene.has_meshes:
            scene.skin = args.skin
        return scene, data
    if name not in DEMOS:
        raise QuatrigError(f"no demo {name!r}; demos: {', '.join(demo_names())}")
    # a choreography of the built-in humanoid: the generated body (the seed's human model) with its bones
    return build_scene([DEMOS[name]()], args, body=True, bones=True), None


def save_plot(name: str, data, path: Path, force: bool) -> Path:
    from .. import plot

    _args.check_output(path, force)
    plot.use_agg()
    fig = SCENE_DEMOS[name].plot(data)
    fig.savefig(path, dpi=100)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _curves_path(video: Path) -> Path:
    """Where a demo's plot goes beside ``video``: NAME-curves.png."""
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
        has_plot = name in SCENE_DEMOS and SCENE_DEMOS[name].plot is not None
        while not args.force and (out.exists() or (has_plot and _curves_path(out).exists())):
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
    if name in SCENE_DEMOS and SCENE_DEMOS[name].plot is not None and (args.plot or args.out):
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
        save_plot(name, data, plot_path, args.force)
        print(f"wrote {plot_path.resolve()} ({SCENE_DEMOS[name].what})")
    return code
