"""Offscreen rendering speed at 1280x720 on this machine's OpenGL (llvmpipe here): 1 and 20 characters.

Targets (issue 5): >= 60 fps for one character, >= 30 fps for 20.  Skinned meshes (issue 10, GPU skinning):
CesiumMan >= 60 fps, 20 skinned characters >= 30 fps — DQS and LBS, the joint palette computed on the CPU
and uploaded every frame, the vertices skinned in the vertex shader (20 in one pose: once, by transform
feedback; on a software renderer: by the CPU kernels, front triangles only, with the GPU paths' rows beside).
"draw" is one frame's work finished on the GPU (ctx.finish): FK look-up, instancing, background copy,
shadows, meshes; "draw+read" is one image of ``OffscreenRenderer.frames`` read back to numpy, as writing a
video does (each frame's CPU half made while the driver still rasterizes the one before).  FK of the frames
is evaluated once upfront, as ``render_file`` does.  Each row is timed per frame; the fps shown is 1 / median
frame time, and "best" is 1 / the fastest frame (what an idle machine gives: other jobs share the 2 cores
here).  Run alone: ``python benchmarks/bench_render.py``.
"""

from __future__ import annotations

import os
import time

import numpy as np


def _scene(n_chars: int):
    from quatrig.anim.demos import DEMOS
    from quatrig.render.scene import Scene

    clip = DEMOS["wave"]()
    scene = Scene()
    for k in range(n_chars):
        scene.add(clip, offset=((k % 5) * 1.6, 0.0, (k // 5) * 1.6))
    return scene, clip


def _skinned_scene(n_chars: int, what: str, skin: str, distinct: bool = False):
    """``n_chars`` CesiumMan (the corpus file) or generated bodies on the wave demo, side by side; all in the
    same pose (skinned once, drawn instanced), or each in its own (``distinct``: skinned in the drawing shader,
    all 20 in one instanced call)."""
    import quatrig
    from quatrig.anim.demos import DEMOS
    from quatrig.render.scene import Character, Scene

    if what == "CesiumMan":
        from pathlib import Path

        corpus = Path(os.environ.get("QUATRIG_CORPUS", Path(__file__).resolve().parents[2] / "shared" / "corpus"))
        path = corpus / "gltf" / "CesiumMan.glb"
        if not path.exists():
            return None, None
        clip = quatrig.load(path)
    else:
        clip = DEMOS["wave"]()
    proto = Character(clip, body=what == "body")
    scene = Scene(skin=skin)
    step = 1.2 * proto.size
    clips = [clip] * n_chars
    if distinct:  # every figure in its own pose: the same motion, each shifted in time by a few frames
        from quatrig.anim import FrameClip

        frames = clip.to_frames(30.0)
        clips = [FrameClip(frames.skeleton, np.roll(frames.rotations, 3 * k, axis=0),
                           np.roll(frames.translations, 3 * k, axis=0), fps=30.0) for k in range(n_chars)]  # fmt: skip
        clip = clips[0]
    for k in range(n_chars):
        scene.add(Character(clips[k], meshes=proto.meshes, offset=((k % 5) * step, 0.0, (k // 5) * step)))
    return scene, clip


def measure(n_chars: int, samples: int | None, frames: int = 90, size=(1280, 720), skinned=None,
            cpu_skinning: bool | None = None) -> dict:  # fmt: skip
    """Per-frame times (seconds) of drawing, and of drawing plus reading back, at ``samples``.

    ``skinned``: (what, skin, distinct) — 'CesiumMan' or 'body' meshes skinned by 'dqs' or 'lbs', each figure in
    its own pose or not; None: bones only.  ``cpu_skinning``: poses drawn once skinned by the CPU kernels (True)
    or in the drawing shader (False); None: the drawer's choice for this renderer.
    """
    from quatrig.render.offscreen import OffscreenRenderer

    scene, clip = _scene(n_chars) if skinned is None else _skinned_scene(n_chars, *skinned)
    if scene is None:
        return {}
    r = OffscreenRenderer(size, samples=samples)
    cam = scene.default_camera(size[0] / size[1])
    times = clip.start + (np.arange(frames) / 60.0) % max(clip.duration, 1e-9)
    scene.precompute(times)
    r.render(scene, 0.0, cam)  # warm up: shaders, buffers, the cached background
    if cpu_skinning is not None:
        r.renderer.skinned.cpu_skinning = cpu_skinning
        r.render(scene, 0.0, cam)
    out = {"cpu_skinning": r.renderer.skinned.uses_cpu(n_chars) if skinned is not None else None}
    cpu0 = time.process_time()
    dts = []
    for t in times:
        t0 = time.perf_counter()
        r.draw(scene, float(t), cam)
        with r.ctx:  # current: a finish with no current context waits for nothing
            r.ctx.finish()
        dts.append(time.perf_counter() - t0)
    out["draw"] = np.array(dts)
    dts = []
    t0 = time.perf_counter()
    for _ in r.frames(scene, times, cam):  # as render_file writes a video: the next frame made during this one
        t1 = time.perf_counter()
        dts.append(t1 - t0)
        t0 = t1
    out["read"] = np.array(dts)
    # CPU time of this process per frame (Python + llvmpipe's threads): what the frames cost, however loaded
    # the machine is (wall-clock fps on 2 busy cores swing 3x between runs; this moves by ~10 %)
    out["cpu"] = (time.process_time() - cpu0) / (2 * len(times))
    r.release()
    return out


def main() -> None:
    from quatrig.render.context import create_offscreen_context
    from quatrig.render.output import auto_samples

    ctx = create_offscreen_context()
    renderer = ctx.info.get("GL_RENDERER", "?")
    default = auto_samples(ctx)
    ctx.release()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"offscreen rendering, 1280x720, {renderer}; load average {load:.1f} on {os.cpu_count()} cores")
    print(f"default --samples here: {default}; fps = 1 / median frame time (best = 1 / fastest frame)")
    head = f"{'characters':>10} {'MSAA':>5} {'draw fps':>9} {'(best)':>7} {'draw+read':>10} {'(best)':>7} {'target':>7}"
    print(head + f" {'ratio':>6} {'ms/frame':>9} {'CPU ms':>7}")
    for n_chars, target in ((1, 60.0), (20, 30.0)):
        for samples in sorted({default, 4}):
            m = measure(n_chars, samples)
            d, r = m["draw"], m["read"]
            fd, fr = 1 / np.median(d), 1 / np.median(r)
            label = f"{samples}{'*' if samples == default else ''}"
            print(f"{n_chars:>10} {label:>5} {fd:>9.1f} {1 / d.min():>7.1f} {fr:>10.1f} {1 / r.min():>7.1f} "
                  f"{target:>7.0f} {fr / target:>5.2f}x {np.median(r) * 1e3:>9.1f} {m['cpu'] * 1e3:>7.1f}")  # fmt: skip

    print("* = the default")
    print()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"GPU-skinned meshes, 1280x720, default samples ({default}); load average {load:.1f}")
    print(f"{'mesh':>10} {'chars':>5} {'skin':>5} {'skinned by':>11} {'draw fps':>9} {'(best)':>7} {'draw+read':>10} "
          f"{'(best)':>7} {'target':>7} {'ratio':>6} {'ms/frame':>9} {'CPU ms':>7}")  # fmt: skip
    # (mesh, characters, target, each in its own pose, skinned by the CPU kernels: None = the renderer's choice)
    rows = [(what, n, 60.0 if n == 1 else 30.0, distinct, cpu) for what in ("CesiumMan", "body")
            for n, distinct, cpu in ((1, False, None), (20, False, None), (20, False, False), (20, True, None),
                                     (20, True, False))]  # fmt: skip
    for what, n_chars, target, distinct, cpu in rows:
        for skin in ("dqs", "lbs"):
            m = measure(n_chars, default, frames=60, skinned=(what, skin, distinct), cpu_skinning=cpu)
            if not m:
                print(f"{what:>10} (not in the corpus: skipped)")
                break
            d, r = m["draw"], m["read"]
            fd, fr = 1 / np.median(d), 1 / np.median(r)
            label = f"{n_chars}{'*' if distinct else ''}"
            if m["cpu_skinning"]:
                by = "CPU kernels"
            else:
                by = "TF, once" if n_chars > 1 and not distinct else "shader"
            print(f"{what:>10} {label:>5} {skin:>5} {by:>11} {fd:>9.1f} {1 / d.min():>7.1f} {fr:>10.1f} "
                  f"{1 / r.min():>7.1f} {target:>7.0f} {fr / target:>5.2f}x {np.median(r) * 1e3:>9.1f} "
                  f"{m['cpu'] * 1e3:>7.1f}")  # fmt: skip
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"load average at the end: {load:.1f}; CPU ms = this process's CPU time per frame (all its threads); "
        "20* = each figure in its own pose, else one pose drawn 20 times; skinned by: the CPU kernels (the "
        "default on a software renderer: every pose, front triangles only), or on the GPU — a pose drawn once "
        "in the drawing shader, a shared pose once by transform feedback (the default on a GPU; forced on the "
        "rows that say so here)"
    )


if __name__ == "__main__":
    main()
