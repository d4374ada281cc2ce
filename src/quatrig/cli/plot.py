"""``quatrig plot``: rotation curves, angular speed, trajectories and a 3D pose of a motion file."""

from __future__ import annotations

from . import _args
from .render import add_input_options


def register(sub) -> None:
    p = sub.add_parser(
        "plot",
        help="plot joint rotation curves of a motion file to PNG/SVG/PDF",
        description="Plot the chosen joints of a motion file: quaternion components (unrolled), Euler angles in "
        "the file's rotation order (flips show), angular speed, and a 3D pose. Without --joint the joints that "
        "move most are chosen; `quatrig info FILE` lists the joint names.",
    )
    p.add_argument("file", metavar="FILE", help="motion file (anything quatrig.load reads)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output image (.png, .svg or .pdf)")
    p.add_argument("-j", "--joint", action="append", metavar="NAME", help="joint to plot (repeat; default: auto)")
    p.add_argument("--kind", choices=["overview", "rotations", "speed", "trajectories", "pose"], default="overview",
                   help="which figure (default overview: all on one page)")  # fmt: skip
    p.add_argument("--time", type=_args.nonnegative_float, metavar="SECONDS",
                   help="--kind pose: time of the 3D pose in seconds, within the clip (default its start)")  # fmt: skip
    p.add_argument("--dpi", type=_args.positive_int, default=110, metavar="N",
                   help="resolution of PNG output, > 0 (default 110)")  # fmt: skip
    p.add_argument("-f", "--force", action="store_true", help="replace an existing output file")
    add_input_options(p)
    p.set_defaults(func=run, parser=p)


def run(args) -> int:
    from pathlib import Path

    from ..errors import QuatrigError
    from .render import load_clips

    out = Path(args.out)
    if out.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise QuatrigError(f"{out}: output must end in .png, .svg or .pdf")
    if args.time is not None and args.kind != "pose":
        args.parser.error("--time is for --kind pose (the time of the 3D pose)")
    _args.check_output(out, args.force)
    (clip,) = load_clips([args.file], args, one=True)
    names = list(clip.skeleton.names)
    for j in args.joint or []:
        if j not in names:
            raise _args.joint_error(j, names, args.file)
    if args.time is not None and not (clip.start - 1e-9 <= args.time <= clip.end + 1e-9):
        raise QuatrigError(f"--time must be within {clip.start:g}..{clip.end:.4g} s (the clip's time span)")
    from .. import plot

    plot.use_agg()
    joints = args.joint
    if args.kind == "overview":
        fig = plot.overview(clip, joints)
    elif args.kind == "rotations":
        fig = plot.rotation_curves(clip, joints)
    elif args.kind == "speed":
        fig = plot.angular_speed(clip, joints)
    elif args.kind == "trajectories":
        fig = plot.trajectories(clip, joints)
    else:
        fig = plot.pose_3d(clip, args.time)
    fig.savefig(out, dpi=args.dpi)
    print(f"wrote {out}")
    return 0
