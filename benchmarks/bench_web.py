"""Browser player speed: bundle size, start-up (page load to first frame) and frames per second at 1280×720.

Headless Chromium with software WebGL (SwiftShader), so the numbers are a floor: a GPU does far better.
Rows: 1 and 20 skeleton-only characters (quatrig's wave demo), 1 and 20 skinned, textured Foxes (corpus).
The bundle is compared with a plain three.js player (GLTFLoader + AnimationMixer + OrbitControls and a
renderer, nothing of ours) built by the same esbuild from the same node_modules.

    python benchmarks/bench_web.py [--quick]
"""

from __future__ import annotations

import gzip
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--mute-audio"]  # fmt: skip
PLAIN = """
import { WebGLRenderer, Scene, PerspectiveCamera, AnimationMixer, HemisphereLight } from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
const r = new WebGLRenderer(); const s = new Scene(); const c = new PerspectiveCamera();
new OrbitControls(c, r.domElement); s.add(new HemisphereLight());
new GLTFLoader().parse(new ArrayBuffer(0), '', (g) => {
  const m = new AnimationMixer(g.scene); r.render(s, c); m.update(0);
});
"""


def sizes(path: Path) -> tuple[float, float]:
    data = path.read_bytes()
    return len(data) / 1024, len(gzip.compress(data, 9)) / 1024


def plain_three_bundle() -> tuple[float, float] | None:
    web = ROOT / "web"
    if not (web / "node_modules" / "esbuild").is_dir():
        return None
    with tempfile.TemporaryDirectory(dir=web) as d:
        entry, out = Path(d) / "plain.js", Path(d) / "plain.out.js"
        entry.write_text(PLAIN)
        esbuild = web / "node_modules" / ".bin" / "esbuild"
        subprocess.run([str(esbuild), str(entry), "--bundle", "--minify", "--format=esm", f"--outfile={out}",
                        "--log-level=error"], cwd=web, check=True)  # fmt: skip
        return sizes(out)


def measure(browser, url: str, seconds: float) -> tuple[float, float]:
    """(ms from navigation to the first frame with the motion, frames per second while playing, warmed up)."""
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(url)
    while not page.evaluate("window.quatrigPlayer && window.quatrigPlayer.isReady"):  # no wait_for_function:
        page.wait_for_timeout(50)  # its polling uses eval, which the page's CSP forbids
    start = page.evaluate("window.quatrigPlayer.firstFrameAt")
    page.evaluate("window.quatrigPlayer.play()")
    # warm up: the first frames upload textures and bone data (20 Foxes: seconds in software GL)
    f_start, t_start = page.evaluate("[window.quatrigPlayer.frames, performance.now()]")
    while page.evaluate(f"window.quatrigPlayer.frames < {f_start} + 3 && performance.now() < {t_start} + 20000"):
        page.wait_for_timeout(100)
    f0, t0 = page.evaluate("[window.quatrigPlayer.frames, performance.now()]")
    page.wait_for_timeout(seconds * 1000)
    f1, t1 = page.evaluate("[window.quatrigPlayer.frames, performance.now()]")
    page.close()
    return start, (f1 - f0) / ((t1 - t0) / 1000)


def main() -> None:
    from quatrig.anim.demos import wave
    from quatrig.web.bundle import bundle_path, has_bundle
    from quatrig.web.motion import motion
    from quatrig.web.page import player_config, standalone_html

    quick = "--quick" in sys.argv or os.environ.get("QUATRIG_BENCH_QUICK")
    seconds = 2.0 if quick else 5.0
    load = os.getloadavg()
    print(f"## bench_web: the browser player (headless Chromium, SwiftShader WebGL2, 1280×720); "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}\n")  # fmt: skip
    if not has_bundle():
        print("n/a: the player is not built (python -m quatrig.web.build)")
        return
    raw, gz = sizes(bundle_path())
    plain = plain_three_bundle()
    print("| bundle | raw KB | gzip KB |\n|---|---:|---:|")
    print(f"| quatrig player | {raw:.0f} | {gz:.0f} |")
    if plain:
        print(f"| plain three.js player (loader, mixer, controls) | {plain[0]:.0f} | {plain[1]:.0f} |")
        print(f"| ratio | {raw / plain[0]:.2f}× | {gz / plain[1]:.2f}× |")
    exe = shutil.which("chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        exe = None
    if exe is None:
        print("\nn/a: start-up and fps need chromium and playwright")
        return
    walk = motion(wave(30))
    cases = [("wave (skeleton)", walk, 1), ("wave (skeleton)", walk, 20)]
    fox = Path(os.environ.get("QUATRIG_CORPUS", ROOT.parent / "shared" / "corpus")) / "gltf" / "Fox.glb"
    if fox.is_file():
        fm = motion(fox)
        cases += [("Fox (skinned, textured)", fm, 1), ("Fox (skinned, textured)", fm, 20)]
    print("\n| motion | characters | start-up ms | fps | fps without MSAA | glb KB each |")
    print("|---|---:|---:|---:|---:|---:|")
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as d:
        browser = pw.chromium.launch(executable_path=exe, args=ARGS)
        for label, m, n in cases:
            ms = [m] * n
            f = Path(d) / f"{n}.html"
            f.write_text(standalone_html(ms, player_config(ms)), encoding="utf-8")
            start, fps = measure(browser, f.as_uri(), seconds)
            fps_no_aa = measure(browser, f.as_uri() + "?aa=0", seconds)[1]
            print(f"| {label} | {n} | {start:.0f} | {fps:.1f} | {fps_no_aa:.1f} | {len(m.glb) / 1024:.0f} |",
                  flush=True)  # fmt: skip
        browser.close()


if __name__ == "__main__":
    main()
