"""Generated motion datasets for tests and benchmarks: many distinct BVH files from a few real ones.

Each file is a base clip with its bone offsets scaled (per bone, ±``offset_jitter``), its local rotations
turned by a small random rotation per joint, resampled to one of several frame rates and cropped to a
random length; a few files can be deliberately broken (a bad number, a truncated motion block, a
misspelled keyword), each giving a :class:`~quatrig.errors.FormatError` with a line number.
Deterministic for a seed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["base_clips", "make_dataset", "BREAKAGES"]

BREAKAGES = ("bad-number", "truncated", "bad-keyword")


def base_clips(files=(), max_frames: int | None = None) -> list:
    """Frame clips to vary: the given BVH files (those that read), else a walk-like humanoid clip."""
    import warnings

    from .. import load
    from ..anim import FrameClip

    clips = []
    for f in files:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                c = load(f)
        except Exception:
            continue
        if isinstance(c, FrameClip) and len(c) >= 8:
            clips.append(c if max_frames is None else c.frames(slice(0, max_frames)))
    if not clips:
        clips.append(_humanoid_clip())
    return clips


def _humanoid_clip(frames: int = 120, fps: float = 30.0):
    """The built-in humanoid swinging its limbs and walking forward (no file needed)."""
    from ..anim import FrameClip
    from ..figures import humanoid
    from ..quat import from_euler, mul

    sk = humanoid()
    t = np.arange(frames) / fps
    ph = 2 * np.pi * t
    angles = np.zeros((frames, len(sk), 3))
    for j, name in enumerate(sk.names):
        side = 1.0 if name.startswith("Left") else -1.0 if name.startswith("Right") else 0.0
        if "UpLeg" in name or "Arm" in name and "Fore" not in name:
            angles[:, j, 0] = side * 30 * np.sin(ph)
        elif "Leg" in name or "ForeArm" in name:
            angles[:, j, 0] = 20 + 20 * np.sin(ph + side)
        elif name in ("Spine", "Chest", "Neck"):
            angles[:, j, 1] = 5 * np.sin(ph)
    rot = mul(np.broadcast_to(sk.rest_rotations, (frames, len(sk), 4)), from_euler(angles, "XYZ", degrees=True))
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    trans[:, 0, 2] += 1.2 * t
    trans[:, 0, 1] += 0.02 * np.sin(2 * ph)
    return FrameClip(sk, rot, trans, fps=fps, name="humanoid_walk")


def _vary(clip, rng, fps_choices, offset_jitter: float, angle_deg: float, frames: tuple[int, int] | None):
    from ..anim import FrameClip
    from ..quat import from_rotvec, mul

    sk = clip.skeleton
    scale = 1.0 + rng.uniform(-offset_jitter, offset_jitter, (len(sk), 1))
    offsets = sk.offsets * scale
    new_sk = sk.replace(offsets=offsets)
    noise = from_rotvec(rng.normal(0.0, np.radians(angle_deg) / np.sqrt(3), (len(sk), 3)))
    rot = mul(clip.rotations, noise)
    trans = clip.translations - sk.offsets + offsets  # position channels keep their motion, bones their new length
    fps = float(rng.choice(fps_choices))
    n = None
    if frames is not None:
        n = int(rng.integers(frames[0], frames[1] + 1))
        keep = min(len(rot), int(np.ceil(n * clip.fps / fps)) + 2)  # crop first: resampling a long take is slow
        s = int(rng.integers(0, len(rot) - keep + 1))
        rot, trans = rot[s : s + keep], trans[s : s + keep]
    c = FrameClip(new_sk, rot, trans, fps=clip.fps, name=clip.name)
    if abs(fps - c.fps) > 1e-9:
        c = c.resample(fps)
    if n is not None:
        if len(c) > n:
            s = int(rng.integers(0, len(c) - n + 1))
            c = c.frames(slice(s, s + n))
        elif len(c) < n:  # loop the clip to reach the length
            reps = -(-n // len(c))
            idx = np.tile(np.arange(len(c)), reps)[:n]
            c = FrameClip(c.skeleton, c.rotations[idx], c.translations[idx], fps=c.fps, name=c.name)
    return c


def _break(path: Path, how: str, rng) -> None:
    lines = path.read_text().splitlines(keepends=True)
    motion = next(i for i, ln in enumerate(lines) if ln.startswith("MOTION"))
    if how == "bad-number":
        k = int(rng.integers(motion + 3, len(lines)))
        vals = lines[k].split()
        vals[int(rng.integers(0, len(vals)))] = "1.2.3"
        lines[k] = " ".join(vals) + "\n"
    elif how == "truncated":
        k = int(rng.integers(motion + 3, len(lines) - 1))
        lines = lines[:k] + [lines[k][: len(lines[k]) // 2]]
    else:  # bad-keyword
        k = next(i for i, ln in enumerate(lines) if "OFFSET" in ln and i > 2)
        lines[k] = lines[k].replace("OFFSET", "OFSET")
    path.write_text("".join(lines))


def make_dataset(
    out,
    n_files: int,
    *,
    sources=(),
    seed: int = 0,
    fps_choices=(24.0, 30.0, 60.0, 120.0),
    frames: tuple[int, int] | None = None,
    broken: int = 0,
    offset_jitter: float = 0.1,
    angle_deg: float = 5.0,
    precision: int = 6,
    folders: int = 4,
) -> dict:
    """Write ``n_files`` varied BVH files under ``out`` (in ``folders`` sub-folders); some broken.

    Parameters
    ----------
    out : folder (created)
    n_files : int
    sources : BVH files to vary (default: the built-in humanoid clip)
    seed : int
    fps_choices : frame rates the files get (each resampled to one)
    frames : (min, max) frames per file (cropped, or looped up to it); default: the base clip's length
    broken : how many files to break (cycling through :data:`BREAKAGES`)
    offset_jitter, angle_deg : size of the perturbations (fraction of each bone; degrees)

    Returns
    -------
    dict
        ``files`` (all paths, sorted), ``broken`` ({path: how}), ``bytes``.
    """
    from ..io import bvh

    out = Path(out)
    rng = np.random.default_rng(seed)
    bases = base_clips(sources)
    paths, bad = [], {}
    width = len(str(max(1, n_files - 1)))
    broken_idx = set(rng.choice(n_files, size=min(broken, n_files), replace=False).tolist()) if broken else set()
    total = 0
    for i in range(n_files):
        base = bases[i % len(bases)]
        clip = _vary(base, rng, fps_choices, offset_jitter, angle_deg, frames)
        d = out / f"part{i % max(1, folders)}"
        d.mkdir(parents=True, exist_ok=True)
        p = d / f"{base.name or 'clip'}_{i:0{width}d}.bvh"
        bvh.write(clip, p, precision=precision)
        if i in broken_idx:
            how = BREAKAGES[len(bad) % len(BREAKAGES)]
            _break(p, how, rng)
            bad[str(p)] = how
        total += p.stat().st_size
        paths.append(str(p))
    return {"files": sorted(paths), "broken": bad, "bytes": total}
