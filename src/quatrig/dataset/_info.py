"""``quatrig info OUT.zarr``: what a dataset store holds — counts, failed files, feature shapes, stats."""

from __future__ import annotations

import os
from pathlib import Path

from ._build import _megabytes
from ._store import MANIFEST, read_manifest

__all__ = ["is_store", "describe_store", "store_text"]


def is_store(path) -> bool:
    """True for a folder holding a dataset manifest (what :func:`quatrig.dataset.build` writes)."""
    p = Path(os.fspath(path))
    return p.is_dir() and (p / MANIFEST).is_file()


def _disk_bytes(path: Path) -> int:
    total = 0
    for dirpath, _, files in os.walk(path):
        for f in files:
            try:
                total += os.path.getsize(os.path.join(dirpath, f))
            except OSError:
                pass
    return total


def describe_store(path) -> dict:
    """A JSON-ready summary of a store (the manifest's counts, every group's arrays, stats ranges)."""
    from ._open import Dataset

    ds = Dataset(path)
    m = read_manifest(path)
    rows = m["rows"]
    ok = [r for r in rows if r["status"] == "ok"]
    root = ds._open_root()
    groups = []
    for key, g in m["groups"].items():
        zg = root[key]
        arrays = {}
        for name in ds.features:
            a = zg[name]
            arrays[name] = {"shape": list(a.shape), "dtype": str(a.dtype), "chunks": list(a.chunks)}
        clips = [r for r in ok if r["skeleton"] == key]
        stats = {}
        for name, s in ds.stats.get(key, {}).items():
            stats[name] = {"count": s["count"], "mean": [float(s["mean"].min()), float(s["mean"].max())],
                           "std": [float(s["std"].min()), float(s["std"].max())]}  # fmt: skip
        groups.append({"name": key, "joints": len(g["names"]), "root": g["names"][g["parents"].index(-1)],
                       "clips": len(clips), "frames": int(sum(r["frames"] for r in clips)),
                       "contact_joints": g.get("contact_joints") or [], "arrays": arrays, "stats": stats})  # fmt: skip
    fps = sorted({r["fps"] for r in ok})
    return {
        "store": os.fspath(path),
        "bytes_on_disk": _disk_bytes(Path(path)),
        "config": m["config"],
        "complete": not any(r["status"] == "pending" for r in rows),
        "files": len({r["path"] for r in rows}),
        "clips_ok": len(ok),
        "failed": [{"path": r["path"], "error": r.get("error")} for r in rows if r["status"] == "error"],
        "pending": [r["path"] for r in rows if r["status"] == "pending"],
        "frames": int(sum(r["frames"] for r in ok)),
        "seconds_of_motion": float(sum(r["frames"] / r["fps"] for r in ok if r["fps"])),
        "fps": fps,
        "source_bytes": int(sum(r.get("size") or 0 for r in rows)),
        "items": len(ds),
        "groups": groups,
        "updated": m.get("updated"),
    }


def _num(v: float) -> str:
    return f"{float(v) + 0.0:.4g}"


def store_text(info: dict, limit: int = 20) -> str:
    """The summary as text lines."""
    c = info["config"]
    lines = [f"{info['store']}  (Zarr dataset, {info['bytes_on_disk'] / 1e6:.1f} MB on disk)"]

    def row(key: str, value: str) -> None:
        lines.append(f"  {key:<11} {value}")

    n_fail, n_pend = len(info["failed"]), len(info["pending"])
    state = "complete" if info["complete"] else f"INCOMPLETE: {n_pend} pending (run the build again to finish)"
    row("files", f"{info['files']} ({_megabytes(info['source_bytes'] / 1e6)} MB): {info['clips_ok']} "
        f"clip{'s' if info['clips_ok'] != 1 else ''} ok, "
        f"{n_fail} failed; {state}")  # fmt: skip
    fps = ", ".join(_num(f) for f in info["fps"][:8]) + (" …" if len(info["fps"]) > 8 else "")
    row("frames", f"{info['frames']} ({info['seconds_of_motion']:.1f} s of motion) at {fps or '-'} fps"
        + (f" (resampled to {_num(c['fps'])})" if c.get("fps") else ""))  # fmt: skip
    row("features", ", ".join(c["features"]) + f"  ({c['dtype']})")
    if c.get("window"):
        row("windows", f"{info['items']} of {c['window']} frames, stride {c.get('stride') or c['window']}")
    if c.get("skeleton"):
        row("retarget", f"onto {c['skeleton']}")
    groups = sorted(info["groups"], key=lambda g: -g["clips"])
    full = len(groups) <= 3
    lines.append(f"  skeletons   {len(groups)}" + ("" if full else " (--json gives every group's arrays and stats)"))
    for k, g in enumerate(groups):
        if k == limit:
            lines.append(f"    … and {len(groups) - limit} more")
            break
        clips = f"{g['clips']} clip{'s' if g['clips'] != 1 else ''}"
        what = f"{g['joints']} joints (root {g['root']}), {clips}, {g['frames']} frames"
        lines.append(f"    {g['name']}: {what}")
        if not full:
            continue
        for name, a in g["arrays"].items():
            s = g["stats"].get(name)
            st = ""
            if s:
                st = (f"  mean {_num(s['mean'][0])} … {_num(s['mean'][1])}, std {_num(s['std'][0])} … "
                      f"{_num(s['std'][1])}")  # fmt: skip
            shape = " × ".join(str(x) for x in a["shape"])
            lines.append(f"      {name:<16} ({shape}) {a['dtype']}{st}")
        if g["contact_joints"]:
            lines.append(f"      contact joints: {', '.join(g['contact_joints'])}")
    if info["failed"]:
        lines.append(f"  failed      {n_fail}")
        for f in info["failed"][:limit]:
            lines.append(f"    {f['error']}")
        if n_fail > limit:
            lines.append(f"    … and {n_fail - limit} more (--json lists them all)")
    if info["pending"]:
        lines.append(f"  pending     {n_pend}")
        for p in info["pending"][:limit]:
            lines.append(f"    {p}")
        if n_pend > limit:
            lines.append(f"    … and {n_pend - limit} more")
    return "\n".join(lines)
