"""Offscreen rendering speed at 1280x720 on this machine's OpenGL (llvmpipe here): 1 and 20 characters.

Targets (issue 5): >= 60 fps for one character, >= 30 fps for 20.  "draw" is one frame's work finished
on the GPU (ctx.finish): FK look-up, instancing, background copy, shadows, meshes; "draw+read" also
reads the image back to numpy, as writing a video does.  FK of the frames is evaluated once upfront,
as ``render_file`` does.  Each row is timed per frame; the fps shown is 1 / median frame time, and
"best" is 1 / the fastest frame (what an idle machine gives: other jobs share the 2 cores here).
Run alone: ``python benchmarks/bench_render.py``.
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


def measure(n_chars: int, samples: int | None, frames: int = 90, size=(1280, 720)) -> dict:
    """Per-frame times (seconds) of drawing, and of drawing plus reading back, at ``samples``."""
    from quatrig.render.offscreen import OffscreenRenderer

    scene, clip = _scene(n_chars)
    r = OffscreenRenderer(size, samples=samples)
    cam = scene.default_camera(size[0] / size[1])
    times = clip.start + np.arange(frames) / 60.0
    scene.precompute(times)
    r.render(scene, 0.0, cam)  # warm up: shaders, buffers, the cached background
    out = {}
    for read in (False, True):
        dts = []
        for t in times:
            t0 = time.perf_counter()
            if read:
                r.render(scene, float(t), cam)
            else:
                r.draw(scene, float(t), cam)
                r.ctx.finish()
            dts.append(time.perf_counter() - t0)
        out["read" if read else "draw"] = np.array(dts)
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
    print(head + f" {'ratio':>6} {'ms/frame':>9}")
    for n_chars, target in ((1, 60.0), (20, 30.0)):
        for samples in sorted({default, 4}):
            m = measure(n_chars, samples)
            d, r = m["draw"], m["read"]
            fd, fr = 1 / np.median(d), 1 / np.median(r)
            label = f"{samples}{'*' if samples == default else ''}"
            print(f"{n_chars:>10} {label:>5} {fd:>9.1f} {1 / d.min():>7.1f} {fr:>10.1f} {1 / r.min():>7.1f} "
                  f"{target:>7.0f} {fr / target:>5.2f}x {np.median(r) * 1e3:>9.1f}")  # fmt: skip

    print("* = the default")


if __name__ == "__main__":
    main()
