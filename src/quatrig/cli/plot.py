"""``quatrig plot``: rotation curves, angular speed, trajectories and a 3D pose of a motion file."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "plot",
        help="plot joint rotation curves of a motion file to PNG/SVG/PDF",
        description="Plot the chosen joints of a motion file: quaternion components (unrolled), Euler angles in "
        "the file's rotation order (flips show), angular speed, and a 3D pose. Without --joint the joints that "
        "move most are chosen.",
    )
    p.add_argument("file", metavar="FILE", help="motion file (anything quatrig.load reads)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output image (.png, .svg or .pdf)")
    p.add_argument("-j", "--joint", action="append", metavar="NAME", help="joint to plot (repeat; default: auto)")
    p.add_argument("--kind", choices=["overview", "rotations", "speed", "trajectories", "pose"], default="overview",
                   help="which figure (default overview: all on one page)")  # fmt: skip
    p.add_argument("--time", type=float, help="time of the 3D pose (--kind pose), seconds")
    p.add_argument("--dpi", type=int, default=110, help="resolution of PNG output (default 110)")
    p.add_argument("-f", "--force", action="store_true", help="overwrite an existing output file")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from ..errors import QuatrigError
    from .render import load_clips

    out = Path(args.out)
    if out.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise QuatrigError(f"{out}: output must end in .png, .svg or .pdf")
    if out.exists() and not args.force:
        raise QuatrigError(f"{out}: already exists (use --force to overwrite)")
    if not out.parent.exists():
        raise QuatrigError(f"{out.parent}: no such folder")
    from .. import plot

    plot.use_agg()
    (clip,) = load_clips([args.file])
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
