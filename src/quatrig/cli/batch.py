"""``quatrig batch SOURCES... -o OUT.zarr``: many motion files into one dataset store (see docs/dataset.md).

Examples::

    quatrig batch mocap/ -o mocap.zarr                                  # every core, default features
    quatrig batch "cmu/**/*.bvh" -o cmu.zarr --features all --fps 30 --window 64 --stride 16
    quatrig batch mocap/ -o mocap.zarr --scheduler tcp://head:8786      # on a Dask cluster
    quatrig info mocap.zarr                                             # counts, failures, shapes, stats
"""

from __future__ import annotations

import argparse
import sys

from . import _args


def _features(text: str) -> str:
    from ..dataset._features import FEATURES

    names = [t.strip() for t in text.split(",") if t.strip()]
    if text.strip() == "all":
        return "all"
    bad = [n for n in names if n not in FEATURES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown feature {', '.join(bad) or text!r}; known: {', '.join(FEATURES)} "
                                         "(comma-separated) or 'all'")  # fmt: skip
    return ",".join(names)


def register(sub) -> None:
    from ..dataset._features import DEFAULT_FEATURES, FEATURES

    p = sub.add_parser(
        "batch",
        help="turn many motion files into one Zarr dataset (features, manifest, mean/std) on all cores or Dask",
        description="Read motion files (files, folders, glob patterns) and write one Zarr store of features per "
        "clip, with a manifest (one row per file: status, error with file:line, frames, fps, content hash) and "
        "per-feature mean/std. An existing OUT is continued: unchanged files are skipped, changed ones redone. "
        "Bad files are recorded and the batch goes on (--strict stops). Ctrl-C stops cleanly; run again to "
        f"finish. Features: {', '.join(FEATURES)}.",
    )
    p.add_argument("sources", nargs="+", metavar="SOURCE", help="files, folders (.bvh/.glb/.gltf inside) or globs")
    p.add_argument("-o", "--output", required=True, metavar="OUT.zarr", help="the dataset store to write")
    p.add_argument("--features", type=_features, default=",".join(DEFAULT_FEATURES), metavar="LIST",
                   help=f"comma-separated feature names or 'all' (default {','.join(DEFAULT_FEATURES)})")  # fmt: skip
    p.add_argument("--fps", type=_args.positive_float, default=None, help="resample every clip to this rate")
    p.add_argument("--window", type=_args.positive_int, default=None, metavar="N",
                   help="default window length (frames) when the dataset is opened")  # fmt: skip
    p.add_argument("--stride", type=_args.positive_int, default=None, metavar="N",
                   help="frames between window starts (default: the window)")  # fmt: skip
    p.add_argument("--skeleton", default=None, metavar="FILE",
                   help="retarget every clip onto the skeleton of FILE (needs quatrig.retarget)")  # fmt: skip
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32", help="stored float type")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_args.positive_int, default=None, metavar="N",
                       help="processes on this machine (default: every core; 1: this process)")  # fmt: skip
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a Dask scheduler (tcp://host:8786), or 'local' for a LocalCluster")  # fmt: skip
    p.add_argument("--dask-workers", type=_args.positive_int, default=None, metavar="N",
                   help="with --scheduler local: its number of worker processes (default: every core)")  # fmt: skip
    p.add_argument("--strict", action="store_true", help="stop at the first bad file")
    p.add_argument("-f", "--force", action="store_true", help="delete an existing OUT store and start afresh")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run, parser=p)


def run(args) -> int:
    from .. import dataset

    if args.stride is not None and args.window is None:
        args.parser.error("--stride needs --window")
    workers = args.dask_workers if args.scheduler else args.workers
    try:
        report = dataset.build(args.sources, args.output, args.features, fps=args.fps, window=args.window,
                               stride=args.stride, skeleton=args.skeleton, scheduler=args.scheduler,
                               workers=workers, strict=args.strict, dtype=args.dtype, overwrite=args.force,
                               progress=False if args.quiet else None)  # fmt: skip
    except KeyboardInterrupt as exc:
        print(f"quatrig batch: interrupted; {exc}" if str(exc) else "quatrig batch: interrupted", file=sys.stderr)
        return 1
    print(report)
    return 0
