"""``quatrig info FILE``: what a motion file holds — joints as a tree, channels, frames, rate, duration, extent.

Works for every file :func:`quatrig.load` reads, from the generic clip
attributes; BVH files add their channel layout from ``metadata['bvh']``.
"""

from __future__ import annotations

import json
import os
import sys
from collections import Counter

import numpy as np

from . import _args
from .render import add_input_options

__all__ = ["register", "run", "describe", "joint_tree"]


def register(sub) -> None:
    p = sub.add_parser(
        "info",
        help="describe a motion file (joints, channels, frames, fps, duration, extent; glTF animations)",
        description="Describe a motion file: joints as a tree, channels, frames, fps, duration and extent. "
        "For a glTF file, first the list of its animations (index, name, duration, channels), then the first "
        "one (or the one --animation chooses; 'all' describes every one). --json adds an \"animations\" list "
        "for glTF files.",
    )
    p.add_argument("file", metavar="FILE",
                   help="a file quatrig loads (.bvh, .glb, .gltf, .toml, .json) or a dataset (OUT.zarr)")  # fmt: skip
    p.add_argument("--no-tree", action="store_true", help="leave out the joint tree")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_input_options(p)
    p.set_defaults(func=run, parser=p)


def _channel_text(chans: tuple[str, ...]) -> str:
    """'pos XYZ rot ZXY' for ('Xposition', 'Yposition', 'Zposition', 'Zrotation', …), in listed order."""
    parts: list[str] = []
    for c in chans:
        kind = "pos" if c.endswith("position") else "rot"
        if parts and parts[-1].startswith(kind + " "):
            parts[-1] += c[0]
        else:
            parts.append(f"{kind} {c[0]}")
    return " ".join(parts) if parts else "no channels"


def joint_tree(skeleton, notes: list[str] | None = None) -> str:
    """The skeleton as an indented tree (iterative), with a note per joint in an aligned column."""
    n = len(skeleton)
    kids: list[list[int]] = [[] for _ in range(n)]
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            kids[p].append(j)
    rows: list[tuple[str, int]] = []
    stack = [(r, "", True, True) for r in reversed(skeleton.roots)]
    while stack:
        j, prefix, last, root = stack.pop()
        mark = "" if root else ("└─ " if last else "├─ ")
        rows.append((f"{prefix}{mark}{skeleton.names[j]}", j))
        child_prefix = prefix if root else prefix + ("   " if last else "│  ")
        for k, c in enumerate(reversed(kids[j])):
            stack.append((c, child_prefix, k == 0, False))
    width = min(60, max((len(r) for r, _ in rows), default=0))
    out = []
    for text, j in rows:
        note = notes[j] if notes else ""
        out.append(f"{text:<{width}}  {note}".rstrip())
    return "\n".join(out)


def describe(obj, path: str | None = None) -> dict:
    """A JSON-ready summary of a loaded clip (or list of clips, or skeleton)."""
    from ..anim import Clip, FrameClip, KeyframeClip
    from ..skeleton import Skeleton

    info: dict = {}
    if path is not None:
        info["file"] = os.fspath(path)
        try:
            info["bytes"] = os.path.getsize(path)
        except OSError:
            pass
    if isinstance(obj, (list, tuple)) and obj and all(isinstance(c, Clip) for c in obj):
        info["clips"] = [describe(c) for c in obj]
        return info
    if isinstance(obj, Skeleton):
        info["type"] = "Skeleton"
        info.update(_skeleton_info(obj))
        return info
    if not isinstance(obj, Clip):
        info["type"] = type(obj).__name__
        info["repr"] = repr(obj)
        return info
    sk = obj.skeleton
    info["type"] = type(obj).__name__
    info["name"] = obj.name
    info.update(_skeleton_info(sk))
    meta = obj.metadata.get("bvh") if isinstance(obj.metadata, dict) else None
    if isinstance(obj, FrameClip):
        info["frames"] = len(obj)
        info["fps"] = obj.fps
        times = None
    else:
        times = obj.frame_times
        info["frames"] = len(times)
        info["fps"] = getattr(obj, "fps", None)
    if isinstance(obj, KeyframeClip):
        info["keys"] = obj.n_keys
        info["tracks"] = {"rotation": len(obj.rotation_tracks), "translation": len(obj.translation_tracks)}
    info["duration"] = obj.duration
    if isinstance(meta, dict) and "channels" in meta:
        chans = meta["channels"]
        info["channels"] = int(sum(len(c) for c in chans))
        info["frame_time"] = meta.get("frame_time_text") or meta.get("frame_time")
        if meta.get("frames_declared") not in (None, info["frames"]):
            info["frames_declared"] = meta["frames_declared"]
        orders = Counter(o for o, e in zip(meta.get("rotation_orders", []), sk.end_sites, strict=False) if not e)
        info["rotation_orders"] = dict(orders.most_common())
        info["joint_channels"] = [list(c) for c in chans]
    pos = obj.world_positions(times) if times is not None else obj.world_positions()
    lo, hi = pos.reshape(-1, 3).min(axis=0), pos.reshape(-1, 3).max(axis=0)
    info["extent"] = {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()}
    return info


def _skeleton_info(sk) -> dict:
    return {
        "joints": int(len(sk) - sk.end_sites.sum()),
        "end_sites": int(sk.end_sites.sum()),
        "roots": [sk.names[r] for r in sk.roots],
        "names": list(sk.names),
    }


def _num(v: float) -> str:
    return f"{float(v) + 0.0:.4g}"  # no "-0"


def _text(info: dict, obj, tree: bool) -> str:
    from ..anim import KeyframeClip

    lines = []
    head = info.get("file", "")
    if "bytes" in info:
        b = info["bytes"]
        head += f"  ({b / 1e6:.2f} MB)" if b >= 1e5 else f"  ({b} bytes)"
    if head:
        lines.append(head)
    if "clips" in info:
        for k, (sub, clip) in enumerate(zip(info["clips"], obj, strict=True)):
            lines.append(f"clip {k}:")
            lines += ["  " + ln for ln in _text(sub, clip, tree).splitlines()]
        return "\n".join(lines)
    if "repr" in info:
        lines.append(f"  {info['type']}: {info['repr']}")
        return "\n".join(lines)

    def row(key: str, value: str) -> None:
        lines.append(f"  {key:<11} {value}")

    if info.get("name"):
        row("clip", f"{info['type']} {info['name']!r}")
    else:
        row("clip", info["type"])
    n_ends = info["end_sites"]
    ends = f" + {n_ends} End Site{'s' if n_ends != 1 else ''}" if n_ends else ""
    roots = info["roots"]
    row("joints", f"{info['joints']}{ends}; root{'s' if len(roots) > 1 else ''} {', '.join(roots)}")
    if "channels" in info:
        orders = ", ".join(f"{o or 'none'} ×{n}" for o, n in info["rotation_orders"].items())
        row("channels", f"{info['channels']} per frame; rotation orders {orders}")
    if "keys" in info:
        t = info["tracks"]
        row("keys", f"{info['keys']} in {t['rotation']} rotation and {t['translation']} translation tracks")
    if "frames" in info:
        decl = f" (the header says {info['frames_declared']})" if "frames_declared" in info else ""
        row("key times" if "keys" in info else "frames", f"{info['frames']}{decl}")
        if info.get("fps"):
            ft = f" (frame time {info['frame_time']})" if info.get("frame_time") else ""
            row("fps", f"{info['fps']:.6g}{ft}")
        how = ""
        if info.get("fps") and "keys" not in info:
            n = info["frames"]
            how = f" (first to last of {n} frame{'s' if n != 1 else ''} at {info['fps']:.6g} fps)"
        row("duration", f"{info['duration']:.4f} s{how}")
        e = info["extent"]
        rng = ", ".join(f"{a} {_num(lo)} … {_num(hi)}" for a, lo, hi in zip("xyz", e["min"], e["max"], strict=True))
        row("extent", f"{rng}  (size {' × '.join(_num(s) for s in e['size'])}; file units)")
    sk = getattr(obj, "skeleton", obj if "names" in info else None)
    if tree and sk is not None:
        notes = _notes(info, obj, sk, KeyframeClip)
        lines.append("  joints:")
        lines += ["    " + ln for ln in joint_tree(sk, notes).splitlines()]
    return "\n".join(lines)


def _notes(info: dict, obj, sk, keyframe_type) -> list[str]:
    notes = []
    chans = info.get("joint_channels")
    for j in range(len(sk)):
        off = "offset " + " ".join(_num(v) for v in sk.offsets[j])
        if sk.end_sites[j]:
            notes.append(f"End Site, {off}")
        elif chans is not None:
            notes.append(f"{_channel_text(tuple(chans[j])):<20} {off}")
        elif isinstance(obj, keyframe_type):
            kinds = ("R" if j in obj.rotation_tracks else "-") + ("T" if j in obj.translation_tracks else "-")
            notes.append(f"tracks {kinds}  {off}")
        else:
            notes.append(off)
    return notes


def _is_bvh(path) -> bool:
    return os.fspath(path).lower().endswith(".bvh")


def _truncated_bvh(path, tree: bool = True) -> str:
    """What the header of a truncated BVH file says, its joint tree, and how many frames are complete."""
    import warnings

    from ..errors import FormatError
    from ..io.bvh import read, read_header
    from ..io.bvh._read import _end_site_names

    h = read_header(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            complete = len(read(path, strict=False))
        except FormatError:
            complete = 0
    names = _end_site_names(h)
    parents = np.array(h.parents, dtype=np.int64)
    n_ends = sum(h.end_sites)
    n_chan = sum(len(c) for c in h.channels)
    fps = 1.0 / h.frame_time if h.frame_time > 0 else 0.0
    lines = [
        f"{os.fspath(path)}  (header only: the motion block is truncated)",
        f"  joints      {len(names) - n_ends}"
        + (f" + {n_ends} End Site{'s' if n_ends != 1 else ''}" if n_ends else ""),
        f"  channels    {n_chan} per frame",
        f"  frames      {h.frames} declared, {complete} complete",
        f"  fps         {fps:.6g} (frame time {h.frame_time_text})",
        f"  truncated: {complete} of {h.frames} frames complete; use --lenient to load them",
    ]
    if not tree:
        return "\n".join(lines)
    lines.append("  joints:")
    notes = [("End Site" if e else _channel_text(tuple(c))) for c, e in zip(h.channels, h.end_sites, strict=True)]
    lines += ["    " + ln for ln in joint_tree(_Tree(names, parents), notes).splitlines()]
    return "\n".join(lines)


class _Tree:
    """The few skeleton attributes :func:`joint_tree` uses (for a header that is not a whole skeleton)."""

    def __init__(self, names, parents) -> None:
        self.names = list(names)
        self.parents = np.asarray(parents)
        self.roots = [int(r) for r in np.flatnonzero(self.parents < 0)]

    def __len__(self) -> int:
        return len(self.names)


def animation_rows(clips) -> list[dict]:
    """One row per glTF animation: index, name, duration (s), channels (animated rotations + translations)."""
    rows = []
    for k, c in enumerate(clips):
        gltf = c.metadata.get("gltf", {}) if isinstance(c.metadata, dict) else {}
        if not gltf.get("animations"):
            return []  # a file with no animation: the reader's rest-pose clip
        rot, trans = getattr(c, "rotation_tracks", {}), getattr(c, "translation_tracks", {})
        rows.append({"index": k, "name": c.name, "duration": float(c.duration), "channels": len(rot) + len(trans)})
    return rows


def _select(clips, sel, path):
    """The clip(s) ``--animation`` names among a glTF file's (an exact name wins, else an index)."""
    from ..errors import QuatrigError

    if sel is None:
        return clips[0]
    if sel == "all":
        return clips
    names = [c.name for c in clips]
    if sel in names:
        return clips[names.index(sel)]
    if str(sel).isdigit() and int(sel) < len(clips):
        return clips[int(sel)]
    raise QuatrigError(f"{path}: no animation {sel!r}; available: "
                       + (", ".join(f"{k} {n}" for k, n in enumerate(names)) or "none"))  # fmt: skip


def _animation_text(rows: list[dict], shown) -> str:
    if not rows:
        return "  animations  none (the rest pose is described)"
    which = "all described below" if isinstance(shown, list) else f"described below: {shown.name!r}"
    lines = [f"  animations  {len(rows)}; {which} (choose with --animation NAME|INDEX|all)"]
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        lines.append(f"    {r['index']:>2}  {r['name']:<{width}}  {r['duration']:8.4f} s  {r['channels']} channels")
    return "\n".join(lines)


def run(args) -> int:
    from .. import load
    from ..errors import QuatrigError
    from .render import is_gltf, load_file

    lenient = getattr(args, "lenient", False)
    if os.path.isdir(args.file):  # a dataset store (quatrig batch)
        from ..dataset._info import describe_store, is_store, store_text

        if is_store(args.file):
            store = describe_store(args.file)
            _print(json.dumps(store, indent=2) if args.json else store_text(store))
            return 0
        if str(args.file).rstrip("/\\").lower().endswith(".zarr"):
            from ..dataset._store import MANIFEST

            raise QuatrigError(f"{args.file}: not a quatrig dataset (no {MANIFEST}); build one with quatrig batch")
    _args.check_input(args.file)
    rows = None
    try:
        if is_gltf(args.file):
            clips = load(args.file, animation="all")
            clips = clips if isinstance(clips, list) else [clips]
            rows = animation_rows(clips)
            obj = _select(clips, args.animation, args.file)
        else:
            obj = load_file(args.file, args.animation, lenient)
            if isinstance(obj, list) and len(obj) == 1:
                obj = obj[0]
    except QuatrigError as exc:
        if _is_bvh(args.file) and "truncated motion" in str(exc) and not (args.json or lenient):
            _print(_truncated_bvh(args.file, not args.no_tree))
        raise
    info = describe(obj, args.file)
    if rows is not None:
        info["animations"] = rows
    if args.json:
        if args.no_tree:
            info.pop("names", None)
            info.pop("joint_channels", None)
        text = json.dumps(info, indent=2, default=_json_default)
    else:
        text = _text(info, obj, not args.no_tree)
        if rows is not None:
            head, _, rest = text.partition("\n")
            text = "\n".join([head, _animation_text(rows, obj)] + ([rest] if rest else []))
    _print(text)
    return 0


def _print(text: str) -> None:
    try:
        print(text, flush=True)
    except BrokenPipeError:  # `quatrig info x.bvh | head`: the reader left, that is fine
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    return str(v)
