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

from . import _args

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
    p.add_argument("--animation", metavar="NAME|INDEX|all",
                   help="glTF input: the animation with this name (an exact name wins), else this index (0 is the "
                        "first), or 'all' (glTF output); default: the first")  # fmt: skip
    p.add_argument("--scale", metavar="S", default=None,
                   help="multiply positions by S; 'auto' infers metres from the figure's size (default: auto "
                        "for BVH → glTF; glTF → BVH: back to the source's units when quatrig wrote the glTF "
                        "from a BVH, else 1)")  # fmt: skip
    p.add_argument("--fps", type=_args.positive_float, default=None, help="resample to this frame rate (> 0)")
    p.add_argument("--no-mesh", action="store_true", help="glTF output: skeleton only, no generated body")
    p.add_argument("-f", "--force", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=run)


def _parse_animation(value: str | None):
    """The --animation value as the reader takes it: the string itself (a name first, else an index)."""
    return value


class _Spinner:
    """A one-line spinner with elapsed seconds on stderr while slow work runs (e.g. loading a long file)."""

    def __init__(self, message: str, enabled: bool | None = None) -> None:
        from .._progress import _enabled

        self.message = message
        self.enabled = _enabled(enabled)
        self._stop = None
        self._thread = None

    def _run(self) -> None:
        import sys
        import time

        t0 = time.perf_counter()
        k = 0
        marks = "|/-\\"
        while True:
            sys.stderr.write(f"\r{self.message} {marks[k % 4]} {time.perf_counter() - t0:.1f} s ")
            sys.stderr.flush()
            k += 1
            if self._stop.wait(0.2):
                break
        sys.stderr.write(f"\r{self.message} done in {time.perf_counter() - t0:.1f} s\n")
        sys.stderr.flush()

    def __enter__(self) -> _Spinner:
        if self.enabled:
            import threading

            self._stop = threading.Event()
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()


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


def _back_to_source_units(clip) -> tuple[float, str]:
    """The default scale for writing a clip as BVH: the source's units when a glTF says them, else 1.

    A glTF quatrig wrote from a BVH records the scale it applied (``asset.extras.quatrig.source_scale``,
    metres per source unit); its inverse turns the metres back into the source's units.
    """
    meta = clip.metadata if isinstance(clip.metadata, dict) else {}
    gmeta = meta.get("gltf") if isinstance(meta.get("gltf"), dict) else {}
    ours = gmeta.get("quatrig") if isinstance(gmeta.get("quatrig"), dict) else {}
    ss = ours.get("source_scale")
    if ours.get("source") == "bvh" and isinstance(ss, (int, float)) and not isinstance(ss, bool) and 0 < ss < 1e300:
        unit = ours.get("source_unit")
        what = {"m": "metres"}.get(unit, unit) if isinstance(unit, str) else "units"
        s = 1.0 / float(ss)
        keep = "" if s == 1.0 else "; --scale 1 keeps metres"
        return s, f"back to the source's {what} (from the file's quatrig extras){keep}"
    if gmeta:
        return 1.0, "units unchanged (metres); BVH files are often in cm: --scale 100"
    return 1.0, "units unchanged"


def run(args) -> int:
    import numpy as np

    from .. import io
    from ..errors import QuatrigError

    src, dst = Path(args.input), Path(args.output)
    if dst.is_dir():
        raise QuatrigError(f"{dst} is a folder; give a file name")
    dst_ext = io._ext(dst)
    src_ext = io._ext(src)
    if dst_ext not in io.writers():
        raise QuatrigError(f"cannot write {dst_ext or 'files without an extension'!r}; supported: "
                           f"{', '.join(io.writers())}")  # fmt: skip
    if not src.exists():
        raise QuatrigError(f"{src}: no such file")
    if dst.exists() and not args.force:
        raise QuatrigError(f"{dst} exists; use --force to replace it")
    if dst.exists() and os.path.samefile(src, dst):
        raise QuatrigError(f"{dst} is the input file; write to another name")
    scale = _scale_arg(args.scale)
    animation = _parse_animation(args.animation)
    to_gltf = dst_ext in GLTF_EXTS

    read_opts = {}
    if animation is not None:
        if src_ext not in GLTF_EXTS:
            raise QuatrigError(f"--animation applies to glTF input; {src.name} holds one clip")
        read_opts["animation"] = animation
    with _Spinner(f"loading {src.name}"):
        loaded = io.load(src, **read_opts)
    clips = loaded if isinstance(loaded, list) else [loaded]
    if len(clips) > 1 and not to_gltf:
        names = ", ".join(c.name or "?" for c in clips)
        raise QuatrigError(f"{dst_ext} holds one clip but {src.name} gave {len(clips)} ({names}); "
                           "choose one with --animation")  # fmt: skip
    n_frames = sum(len(c.frame_times) for c in clips)
    if to_gltf:
        from ..io import gltf

        # the writer shows its own bar (keys written) on long clips
        report = gltf.write(clips if len(clips) > 1 else clips[0], dst, scale=scale, mesh=not args.no_mesh,
                            fps=args.fps, progress=None if n_frames > 2000 else False)  # fmt: skip
        s, reason = report.scale, report.scale_reason
    else:
        clip = clips[0]
        if args.fps is not None:
            clip = clip.to_frames(args.fps)
        if scale == "auto":
            from ..io.gltf import infer_scale

            choice = infer_scale(clip)
            s, reason = choice.scale, choice.reason
        elif scale is None:
            s, reason = _back_to_source_units(clip)
        else:
            s, reason = scale, f"scale {scale:g} given"
        opts = {"scale": s} if s != 1.0 else {}
        with _Spinner(f"writing {dst.name}"):
            io.save(clip, dst, overwrite=True, **opts)
    clip = clips[0]
    names = ", ".join(repr(c.name) for c in clips if c.name) or "unnamed"
    n_ends = int(np.count_nonzero(clip.skeleton.end_sites))
    n = len(clip.skeleton) - n_ends
    ends = f" + {n_ends} End Site{'s' if n_ends != 1 else ''}" if n_ends else ""
    joints = f"{n} joint{'s' if n != 1 else ''}{ends}"
    print(f"wrote {dst}: {joints}, {len(clips)} clip(s) ({names}), {clip.duration:.3f} s")
    gmeta = clip.metadata.get("gltf") if isinstance(clip.metadata, dict) else None
    if gmeta and len(clips) == 1 and len(gmeta.get("animations", [])) > 1:
        k, all_names = gmeta["animation"], gmeta["animations"]
        how = "" if animation is not None else "; --animation NAME|INDEX|all to choose"
        print(f"(animation {all_names[k]!r}, {k + 1} of {len(all_names)}{how})")
    print(f"scale: {s:.6g} — {reason}")
    return 0
