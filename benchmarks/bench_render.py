"""Offscreen rendering speed at 1280x720 on this machine's OpenGL (llvmpipe here): 1 and 20 characters.

Targets (issue 5): >= 60 fps for one character, >= 30 fps for 20.  "draw" is the GPU work finished
(ctx.finish); "draw+read" also reads the image back to numpy, as writing a video does.
Run alone: ``python benchmarks/bench_render.py``.
"""

from __future__ import annotations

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


def measure(n_chars: int, samples: int, seconds: float = 2.0, size=(1280, 720)) -> tuple[float, float]:
    from quatrig.render.offscreen import OffscreenRenderer

    scene, clip = _scene(n_chars)
    r = OffscreenRenderer(size, samples=samples)
    cam = scene.default_camera(size[0] / size[1])
    times = clip.start + np.arange(240) / 60.0
    r.render(scene, 0.0, cam)  # warm up: shaders, buffers
    out = []
    for read in (False, True):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            t = float(times[n % len(times)])
            if read:
                r.render(scene, t, cam)
            else:
                r.draw(scene, t, cam)
                r.ctx.finish()
            n += 1
        out.append(n / (time.perf_counter() - t0))
    r.release()
    return out[0], out[1]


def main() -> None:
    from quatrig.render.context import create_offscreen_context

    ctx = create_offscreen_context()
    renderer = ctx.info.get("GL_RENDERER", "?")
    ctx.release()
    print(f"offscreen rendering, 1280x720, {renderer} (FK + instancing + draw per frame)")
    print(f"{'characters':>10} {'MSAA':>5} {'draw fps':>9} {'draw+read':>10} {'target':>7} {'ratio':>6}")
    for n_chars, target in ((1, 60.0), (20, 30.0)):
        for samples in (0, 4):
            draw, full = measure(n_chars, samples)
            print(f"{n_chars:>10} {samples:>5} {draw:>9.1f} {full:>10.1f} {target:>7.0f} {draw / target:>5.2f}x")


if __name__ == "__main__":
    main()
