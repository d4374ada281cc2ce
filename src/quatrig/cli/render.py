"""``quatrig render``: clips to PNG, GIF or MP4 with no display."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import QuatrigError
from . import _args


def add_view_options(p) -> None:
    """Options shared by render, play and demo (what to show and how)."""
    g = p.add_argument_group("view")
    views = "front, back, left, right, side, top, three-quarter (default)"
    g.add_argument("--camera", metavar="VIEW", type=_args.camera,
                   help=f"{views}, or YAW,PITCH[,DIST] in degrees (DIST > 0); 'follow' (or follow,VIEW) tracks "
                   "travelling figures. The camera frames what is rendered (one frame for a PNG)")  # fmt: skip
    g.add_argument("--axes", action="store_true", help="draw each joint's local axes (X red, Y green, Z blue)")
    g.add_argument("--names", action="store_true", help="draw joint names")
    g.add_argument("--no-grid", dest="grid", action="store_false", help="hide the ground grid")
    g.add_argument("--color", action="append", metavar="#RRGGBB", type=_args.color,
                   help="character colour, '#rrggbb' or a name (repeat: at most one per figure)")  # fmt: skip
    g = p.add_argument_group("skinned meshes (a file's own meshes are drawn, GPU-skinned)")
    g.add_argument("--skin", choices=("dqs", "lbs"), default="dqs",
                   help="dqs: dual-quaternion skinning (keeps volume at twisted joints, default); lbs: linear "
                   "blend skinning (the glTF formula)")  # fmt: skip
    g.add_argument("--bones", action="store_true", help="draw the skeleton over the mesh (seen through it)")
    g.add_argument("--body", action="store_true",
                   help="put the generated capsule body on the skeleton (for files without a mesh, e.g. BVH; "
                   "replaces a file's own meshes)")  # fmt: skip
    g.add_argument("--no-mesh", dest="mesh", action="store_false", help="bones only: do not draw any mesh")


def add_output_options(p, default_size: str = "1280x720") -> None:
    g = p.add_argument_group("output")
    g.add_argument("--size", default=default_size, metavar="WxH", type=_args.size,
                   help=f"image size in pixels, 16 to 8192 each (default {default_size})")  # fmt: skip
    g.add_argument("--fps", type=_args.positive_float, metavar="N",
                   help="frames per second of the output, > 0 (default: the clip's; for a GIF at most 25)")  # fmt: skip
    g.add_argument("--frames", metavar="A:B", type=_args.frames,
                   help="only frames A to B-1 (indices at the output fps; either side may be left out)")  # fmt: skip
    g.add_argument("--samples", type=_args.samples, default=None, metavar="N",
                   help="multisampling: 0 (off), 2, 4, 8 or 16 (default 4 on a GPU, 0 on llvmpipe)")  # fmt: skip
    g.add_argument("-f", "--force", action="store_true", help="replace an existing output file")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def add_input_options(p) -> None:
    """Options of the commands that read motion files (play, render, plot, info)."""
    g = p.add_argument_group("input")
    g.add_argument("--animation", metavar="NAME|INDEX|all", type=_args.animation,
                   help="glTF: the animation with this name (an exact name wins), else this index (0 is the first), "
                   "or 'all' (render/play: every animation side by side); default: the first. "
                   "`quatrig info FILE` lists them")  # fmt: skip
    g.add_argument("--lenient", action="store_true",
                   help="BVH: load what a damaged file holds (the complete frames of a truncated one)")  # fmt: skip


def build_scene(clips, args, body: bool = False, bones: bool = False):
    """The scene of ``clips`` side by side, with the view options of ``args`` (``body``/``bones``: defaults)."""
    from ..render.scene import Character, Scene, match_sizes

    colors = list(getattr(args, "color", None) or [])
    if len(colors) > len(clips):
        raise QuatrigError(
            f"{len(colors)} --color for {len(clips)} figure{'s' if len(clips) != 1 else ''}: give at most one "
            "colour per figure"
        )
    body = body or bool(getattr(args, "body", False))
    chars = [Character(c, color=colors[k] if k < len(colors) else None, body=body) for k, c in enumerate(clips)]
    sizes = match_sizes(chars)  # different units (cm, m, inches): shown at the first figure's size
    if sizes is not None:
        print(
            f"note: figures of different sizes ({', '.join(f'{s:.3g}' for s in sizes)}) shown at the first's size",
            file=sys.stderr,
        )
    scene = Scene(chars, show_axes=args.axes, show_names=args.names, show_grid=args.grid,
                  skin=getattr(args, "skin", "dqs"), show_bones=bones or bool(getattr(args, "bones", False)),
                  show_meshes=bool(getattr(args, "mesh", True)))  # fmt: skip
    scene.arrange()
    return scene


GLTF_EXTS = (".glb", ".gltf")


def is_gltf(path) -> bool:
    return os.fspath(path).lower().endswith(GLTF_EXTS)


def load_file(path, animation=None, lenient: bool = False):
    """What :func:`quatrig.load` reads from ``path`` (a Clip, or a list with ``animation='all'`` on glTF).

    ``animation`` picks a glTF animation (name, index as text, or 'all'); for other formats it must be
    '0', 'all' or the clip's own name.  ``lenient`` loads a damaged BVH (``strict=False``), its warnings on
    stderr.  The reader's hint "strict=False loads them" becomes "use --lenient".
    """
    import warnings

    from .. import load
    from ..errors import FormatError

    _args.check_input(path)
    opts = {}
    if animation is not None and is_gltf(path):
        opts["animation"] = animation
    bvh = os.fspath(path).lower().endswith(".bvh")
    try:
        if lenient and bvh:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                obj = load(path, strict=False)
            for w in caught:
                print(f"quatrig: warning: {w.message}", file=sys.stderr)
        else:
            obj = load(path, **opts)
    except FormatError as exc:
        text = str(exc)
        if "strict=False loads them" in text:
            raise QuatrigError(text.replace("; strict=False loads them", "; use --lenient to load them")) from exc
        raise
    if animation is not None and not is_gltf(path):
        name = getattr(obj, "name", "") or ""
        if str(animation) not in ("0", "all") and str(animation) != name:
            raise QuatrigError(
                f"{path}: --animation {animation!r}: this file holds one clip{f' ({name!r})' if name else ''}; "
                "--animation chooses among the animations of a glTF file"
            )
        if animation == "all":
            obj = [obj]
    return obj


def load_clips(paths, args=None, one: bool = False):
    """The clips of the files (every animation of a glTF file with ``--animation all``).

    ``one``: the command draws one clip (plot): ``--animation all`` is refused.
    """
    from ..anim import Clip

    animation = getattr(args, "animation", None)
    lenient = bool(getattr(args, "lenient", False))
    if one and animation == "all":
        raise QuatrigError("this command draws one animation: choose it with --animation NAME|INDEX")
    clips = []
    for p in paths:
        c = load_file(p, animation, lenient)
        for clip in c if isinstance(c, list) else [c]:
            if not isinstance(clip, Clip):
                raise QuatrigError(f"{p}: holds no animation clip to draw (got {type(clip).__name__})")
            clips.append(clip)
    return clips


def register(sub) -> None:
    p = sub.add_parser(
        "render",
        help="render a motion file to PNG, GIF or MP4 (no display needed)",
        description="Render one or more motion files (anything quatrig.load reads: .bvh, .glb/.gltf, .toml/.json "
        "timelines) to an image or a video, offscreen through EGL. Several files (or --animation all) stand "
        "side by side. A .png gets one frame: --frame N (default the first).",
        epilog="examples:\n  quatrig render walk.bvh -o walk.mp4\n  quatrig render walk.bvh --frame 40 -o shot.png\n"
        "  quatrig render a.bvh b.bvh -o both.gif --size 640x360 --frames 0:120\n"
        "  quatrig render Fox.glb --animation all -o fox.mp4\n"
        "  quatrig render CesiumMan.glb --skin lbs --bones -o man.png\n"
        "  quatrig render walk.bvh --body --bones -o body.mp4\n\n"
        "exit status: 0 written, 1 error (one line), 2 usage error",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="motion file(s)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output .png, .gif or .mp4")
    p.add_argument("--frame", type=_args.nonnegative_int, metavar="N",
                   help="render only frame N (0 is the first, at the output fps) to a .png")  # fmt: skip
    add_input_options(p)
    add_output_options(p)
    add_view_options(p)
    p.set_defaults(func=run, parser=p)


def run(args) -> int:
    from ..render.output import frame_times, render_file
    from ..render.video import output_kind

    kind = output_kind(args.out)
    if args.frame is not None and args.frames is not None:
        args.parser.error("give --frame N or --frames A:B, not both")
    if args.frame is not None and kind != "png":
        args.parser.error(f"--frame N renders one still to a .png; for a {kind} give --frames A:B")
    _args.check_output(args.out, args.force)
    frames = args.frames
    scene = build_scene(load_clips(args.files, args), args)
    if args.frame is not None:
        n = len(frame_times(scene, args.fps))
        if args.frame >= n:
            raise QuatrigError(f"--frame must be within 0..{n - 1} ({n} frames at {args.fps or scene.fps:g} fps)")
        frames = slice(args.frame, args.frame + 1)
    elif frames is not None:
        n = len(frame_times(scene, args.fps))
        if (frames.start or 0) >= n:
            raise QuatrigError(f"--frames must start within 0..{n - 1} ({n} frames at {args.fps or scene.fps:g} fps)")
    size = args.size
    path, n = render_file(
        scene, args.out, size=size, fps=args.fps, frames=frames, camera=args.camera,
        overwrite=args.force, samples=args.samples, progress=False if args.quiet else None,
    )  # fmt: skip
    what = "1 frame" if n == 1 else f"{n} frames"
    print(f"wrote {path} ({kind}, {size[0]}x{size[1]}, {what})", file=sys.stdout)
    return 0
