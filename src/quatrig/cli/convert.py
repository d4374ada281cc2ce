"""``quatrig convert IN OUT``: between every format quatrig reads and writes (BVH ⇄ glTF now).

Examples::

    quatrig convert walk.bvh walk.glb            # scale inferred (cm, inch, CMU unit → metres)
    quatrig convert fox.glb fox_walk.bvh --animation Walk
    quatrig convert fox.glb all.gltf --animation all --no-mesh
    quatrig convert walk.bvh walk.glb --scale 0.01 --fps 30 --force
"""

from __future__ import annotations

import os
from pathlib import Path

GLTF_EXTS = (".glb", ".gltf")


def register(sub) -> None:
    p = sub.add_parser(
        "convert",
        help="convert motion files (BVH ⇄ glTF)",
        description="Convert a motion file to another format, chosen by OUT's extension (.bvh, .glb, .gltf). "
        "OUT is never replaced without --force.",
    )
    p.add_argument("input", metavar="IN", help="file to read (.bvh, .glb, .gltf)")
    p.add_argument("output", metavar="OUT", help="file to write (.bvh, .glb, .gltf)")
    p.add_argument("--animation", metavar="NAME", help="glTF input: animation name or index, or 'all' (glTF output)")
    p.add_argument("--scale", metavar="S", default=None,
                   help="multiply positions by S; 'auto' infers metres from the figure's size (default: auto "
                        "for BVH → glTF, else 1)")  # fmt: skip
    p.add_argument("--fps", type=float, default=None, help="resample to this frame rate")
    p.add_argument("--no-mesh", action="store_true", help="glTF output: skeleton only, no generated body")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=run)


def _parse_animation(value: str | None):
    if value is None or value == "all":
        return value
    try:
        return int(value)
    except ValueError:
        return value


def _scale_arg(value: str | None):
    if value is None or value == "auto":
        return value
    try:
        s = float(value)
    except ValueError:
        s = float("nan")
    from ..errors import QuatrigError

    if not (s > 0 and s != float("inf")):
        raise QuatrigError(f"--scale must be a positive number or 'auto', got {value!r}")
    return s


def run(args) -> int:
    import numpy as np

    from .. import io
    from .._progress import Progress
    from ..errors import QuatrigError

    src, dst = Path(args.input), Path(args.output)
    dst_ext = io._ext(dst)
    src_ext = io._ext(src)
    if dst_ext not in io.writers():
        raise QuatrigError(f"cannot write {dst_ext or 'files without an extension'!r}; supported: "
                           f"{', '.join(io.writers())}")  # fmt: skip
    if not src.exists():
        raise QuatrigError(f"{src}: no such file")
    if dst.exists() and not args.force:
        raise QuatrigError(f"{dst} exists; pass --force to replace it")
    if dst.exists() and os.path.samefile(src, dst):
        raise QuatrigError(f"{dst} is the input file; write to another name")
    if args.fps is not None and not (np.isfinite(args.fps) and args.fps > 0):
        raise QuatrigError(f"--fps must be a positive number, got {args.fps}")
    scale = _scale_arg(args.scale)
    animation = _parse_animation(args.animation)
    to_gltf = dst_ext in GLTF_EXTS

    read_opts = {}
    if animation is not None:
        if src_ext not in GLTF_EXTS:
            raise QuatrigError(f"--animation applies to glTF input; {src.name} holds one clip")
        read_opts["animation"] = animation
    with Progress(3, f"converting {src.name}", enabled=None, unit="steps") as bar:
        loaded = io.load(src, **read_opts)
        bar.update(1)
        clips = loaded if isinstance(loaded, list) else [loaded]
        if len(clips) > 1 and not to_gltf:
            names = ", ".join(c.name or "?" for c in clips)
            raise QuatrigError(f"{dst_ext} holds one clip but {src.name} gave {len(clips)} ({names}); "
                               "choose one with --animation")  # fmt: skip
        n_frames = sum(len(c.frame_times) for c in clips)
        if to_gltf:
            from ..io import gltf

            report = gltf.write(clips if len(clips) > 1 else clips[0], dst, scale=scale, mesh=not args.no_mesh,
                                fps=args.fps, progress=None if n_frames > 2000 else False)  # fmt: skip
            bar.update(2)
            s, reason = report.scale, report.scale_reason
        else:
            clip = clips[0]
            if args.fps is not None:
                clip = clip.to_frames(args.fps)
            if scale == "auto":
                from ..io.gltf import infer_scale

                choice = infer_scale(clip)
                s, reason = choice.scale, choice.reason
            else:
                s = 1.0 if scale is None else scale
                reason = "units unchanged" if scale is None else f"scale {s:g} given"
            bar.update(1)
            opts = {"scale": s} if s != 1.0 else {}
            io.save(clip, dst, overwrite=True, **opts)
            bar.update(1)
    clip = clips[0]
    names = ", ".join(repr(c.name) for c in clips if c.name) or "unnamed"
    print(f"wrote {dst}: {len(clip.skeleton)} joints, {len(clips)} clip(s) ({names}), {clip.duration:.3f} s")
    print(f"scale: {s:.6g} — {reason}")
    return 0
