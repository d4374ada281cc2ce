"""The player in a real Chromium (WebGL2 on SwiftShader): served page and standalone HTML.

The figure must be drawn where quatrig's own camera projects ``clip.fk(t)``: the page reports its joints'
pixel positions (three.js's camera, set from the same orbit numbers), we compare them with
:meth:`quatrig.render.Camera.project`, and check that the drawn frame has the figure's colour there.
"""

from __future__ import annotations

import numpy as np
import pytest

from quatrig import FrameClip
from quatrig.render.camera import Camera
from quatrig.web.motion import motion
from quatrig.web.page import player_config, standalone_html
from quatrig.web.server import PlayerServer
from support import CORPUS, FIXTURES
from web.browser import wait_js
from web.clips import travelling_wave, two_animations

W, H = 960, 540
CAMERA = Camera(target=(0.4, 0.9, 0.0), distance=3.2, yaw=0.5, pitch=0.2)


@pytest.fixture(scope="module")
def walk():
    return motion(travelling_wave())


@pytest.fixture(scope="module")
def served(walk):
    srv = PlayerServer([walk], "127.0.0.1", 0, camera=CAMERA, playing=False, time=0.0)
    srv.start()
    yield srv
    srv.shutdown()
    srv.server_close()


def _standalone(tmp_path, motions, **state):
    f = tmp_path / "player.html"
    f.write_text(standalone_html(motions, player_config(motions, **state)), encoding="utf-8")
    return f.as_uri()


def test_served_page_loads_without_errors_and_draws_the_figure_where_quatrig_projects_it(new_page, served, walk):
    p = new_page(width=W, height=H)
    p.open(served.url + "?ui=0")
    st = p.state()
    assert st["ready"] and st["items"][0]["joints"] == len(walk.clips[0].skeleton)
    assert st["canvas"] == [W, H]
    t = 1.0
    p.js(f"window.quatrigPlayer.seek({t})")
    # the player's joints are quatrig's FK of the same clip (read back from the glb it was sent)
    world = np.array(p.js("window.quatrigPlayer.jointWorldPositions(0)"))
    fk = walk.clips[0].fk(t).positions
    assert np.abs(world - fk).max() < 1e-5  # metres (float32 in the glb)
    # … projected by the same camera
    px = np.array(p.js("window.quatrigPlayer.jointScreenPositions(0)"))
    ours = CAMERA.project(fk, W, H)
    assert np.abs(px - ours).max() < 0.5, np.abs(px - ours).max()
    # … and drawn there: the pixels at the joints are not background
    img = p.canvas_pixels()
    assert img.shape[:2] == (H, W)
    cfg = served.config["items"][0]
    drawn = [j for j in range(len(fk)) if not cfg["hidden"][j] and not cfg["endSites"][j]]
    hits = 0
    for j in drawn:
        x, y = np.round(ours[j]).astype(int)
        patch = img[max(y - 1, 0) : y + 2, max(x - 1, 0) : x + 2, :3].reshape(-1, 3).astype(int)
        blue = (patch[:, 2] > patch[:, 0] + 40).any()  # the first palette colour, #4c9be8
        hits += bool(blue)
    assert hits >= 0.9 * len(drawn), f"{hits} of {len(drawn)} joints drawn in the figure's colour"
    # far from the figure, above the ground: nothing drawn (the canvas is clear there, the page's gradient shows)
    assert img[5, 5, 3] == 0 and img[H // 2, 5, 3] == 0
    assert p.errors == []


def test_default_camera_is_quatrigs(new_page, tmp_path, walk):
    """Without a camera the player frames the motion as quatrig's Scene.camera_for does (yaw 28°, pitch 14°)."""
    from quatrig.render.scene import Character, Scene

    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [walk], playing=False))
    got = p.state()["camera"]
    scene = Scene([Character(walk.clips[0])])
    want = scene.camera_for(W / H)
    np.testing.assert_allclose(got["target"], want.target, atol=1e-6)
    assert abs(got["distance"] - want.distance) < 1e-6 * want.distance
    assert abs(got["yaw"] - want.yaw) < 1e-9 and abs(got["pitch"] - want.pitch) < 1e-9
    # a new shape (a narrow notebook column) frames it again, until the user moves the camera
    p.page.set_viewport_size({"width": 360, "height": 720})
    narrow = scene.camera_for(360 / 720)
    wait_js(p.page, f"Math.abs(window.quatrigPlayer.state().camera.distance - {narrow.distance}) < 1e-5", 10)
    assert narrow.distance > 1.2 * want.distance
    assert p.errors == []


def test_standalone_html_opens_from_disk_with_no_errors(new_page, tmp_path, walk):
    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [walk], camera=CAMERA, playing=False))
    assert p.state()["ready"]
    p.js("window.quatrigPlayer.seek(0.5)")
    px = np.array(p.js("window.quatrigPlayer.jointScreenPositions(0)"))
    assert np.abs(px - CAMERA.project(walk.clips[0].fk(0.5).positions, W, H)).max() < 0.5
    p.page.screenshot(path=str(tmp_path / "standalone.png"))
    assert p.errors == []


def test_drag_orbits_space_pauses_and_scrubbing_moves_the_pose(new_page, served):
    p = new_page(width=W, height=H)
    p.open(served.url)
    p.js("window.quatrigPlayer.play()")
    before = p.state()["camera"]
    p.page.mouse.move(W / 2, H / 2)
    p.page.mouse.down()
    p.page.mouse.move(W / 2 + 200, H / 2 + 40, steps=8)
    p.page.mouse.up()
    after = p.state()["camera"]
    assert abs(after["yaw"] - before["yaw"]) > 0.3  # orbit: yaw turned, distance kept
    assert abs(after["distance"] - before["distance"]) < 1e-6 * before["distance"]
    assert p.state()["playing"] is True
    p.page.keyboard.press("Space")
    assert p.state()["playing"] is False
    p.page.keyboard.press("Space")
    assert p.state()["playing"] is True
    p.page.keyboard.press("Space")
    # the scrub bar: input at 25 % and 75 % of the clip, the pose differs
    scrub = p.page.locator(".qt-scrub")
    box = scrub.bounding_box()
    poses = []
    for frac in (0.25, 0.75):
        p.page.mouse.click(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
        st = p.state()
        assert abs(st["time"] - frac * st["duration"]) < 0.05 * st["duration"]
        poses.append(np.array(p.js("window.quatrigPlayer.jointWorldPositions(0)")))
    assert np.abs(poses[0] - poses[1]).max() > 0.1  # the hips travelled 0.4 × 1 s
    assert p.errors == []


def test_clip_list_switches_animations(new_page, tmp_path):
    m = motion(two_animations())
    assert m.animations == ["wave", "bow"]
    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [m], playing=False))
    menu = p.page.locator("select.qt-clip")
    assert menu.locator("option").all_inner_texts() == ["wave", "bow"]
    p.js("window.quatrigPlayer.seek(1.0)")
    a = np.array(p.js("window.quatrigPlayer.jointWorldPositions(0)"))
    menu.select_option("1")
    st = p.state()
    assert st["items"][0]["animation"] == "bow"
    b = np.array(p.js("window.quatrigPlayer.jointWorldPositions(0)"))
    np.testing.assert_allclose(b, m.clips[1].fk(st["time"]).positions, atol=1e-4)
    assert np.abs(a - b).max() > 0.1
    p.page.keyboard.press("1")
    assert p.state()["items"][0]["animation"] == "wave"
    assert p.errors == []


def test_fox_animations_and_dqs(new_page, tmp_path):
    fox = CORPUS / "gltf" / "Fox.glb"
    if not fox.is_file():
        pytest.skip(f"corpus file {fox} not found")
    m = motion(fox)
    srv = PlayerServer([m], "127.0.0.1", 0, playing=False)  # served: textures load under the page's CSP
    srv.start()
    p = new_page(width=W, height=H)
    try:
        _fox_checks(p, srv, m)
    finally:
        srv.shutdown()
        srv.server_close()


def _fox_checks(p, srv, m) -> None:
    p.open(srv.url)
    st = p.state()
    assert st["items"][0]["animations"] == ["Survey", "Walk", "Run"]
    assert st["items"][0]["skinned"] == 1
    for k, name in enumerate(["Survey", "Walk", "Run"]):
        p.page.locator("select.qt-clip").select_option(str(k))
        p.js("window.quatrigPlayer.seek(0.4)")
        got = np.array(p.js("window.quatrigPlayer.jointWorldPositions(0)"))
        want = m.clips[k].fk(0.4).positions
        assert p.state()["items"][0]["animation"] == name
        assert np.abs(got - want).max() < 1e-3 * 100  # Fox is ~100 units long
    lbs = p.canvas_pixels()
    p.page.keyboard.press("d")
    assert p.state()["skinning"] == "dqs"
    dqs = p.canvas_pixels()
    assert p.errors == []  # the patched shader compiled
    # the same figure, a little different where joints bend
    differ = np.abs(lbs.astype(int) - dqs.astype(int)).max(axis=2) > 30
    assert 0 < differ.mean() < 0.05


def test_dqs_keeps_the_volume_lbs_loses_at_a_twist(new_page, tmp_path):
    from web.clips import twisted_cylinder

    clip, mesh = twisted_cylinder(150.0, radius=0.15)
    m = motion(clip, body=mesh)
    cam = Camera(target=(0.0, 1.0, 0.0), distance=4.0, yaw=0.0, pitch=0.0)
    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [m], camera=cam, playing=False, skeleton=False))
    assert p.state()["items"][0]["skinned"] == 1
    diameter = np.diff(cam.project([[-0.15, 1.0, 0.0], [0.15, 1.0, 0.0]], W, H)[:, 0])[0]

    def width_at_joint() -> float:
        img = p.canvas_pixels()
        row = img[H // 2 - 1 : H // 2 + 2, :, 3].max(axis=0) > 0
        return float(row.sum())

    lbs = width_at_joint()
    p.js("window.quatrigPlayer.setSkinning('dqs')")
    dqs = width_at_joint()
    p.page.screenshot(path=str(tmp_path / "dqs.png"))
    # LBS: the cross-section at the joint shrinks to cos(75°) ≈ 0.26 of the diameter; DQS keeps it
    assert lbs < 0.5 * diameter, (lbs, dqs, diameter)
    assert abs(dqs - diameter) < 0.08 * diameter + 2, (lbs, dqs, diameter)
    assert p.errors == []


def test_two_files_side_by_side_follow_and_speed(new_page, tmp_path, walk):
    other = motion(FIXTURES / "bvh" / "simple.bvh")
    config = player_config([walk, other], playing=False)
    off = [np.array(it["offset"]) for it in config["items"]]
    assert abs(off[0][0] - off[1][0]) > 0.1  # placed apart along X, as the window places them
    f = tmp_path / "two.html"
    f.write_text(standalone_html([walk, other], config), encoding="utf-8")
    p = new_page(width=W, height=H)
    p.open(f.as_uri())
    assert [it["name"] for it in p.state()["items"]] == ["travel", "simple.bvh"]
    p.js("window.quatrigPlayer.seek(0.8)")  # simple.bvh lasts 0.5 s: it is in its second loop
    for k, m in enumerate([walk, other]):
        got = np.array(p.js(f"window.quatrigPlayer.jointWorldPositions({k})"))
        want = m.clips[0].fk(0.8, loop=True)  # each file loops on its own, as in the window
        np.testing.assert_allclose(got, want.positions + off[k], atol=1e-4)
    # follow: the camera's target moves with the first figure's hips (0.4 units/s along X)
    p.page.keyboard.press("c")
    assert p.state()["follow"] is True
    before = np.array(p.state()["camera"]["target"])
    p.js("window.quatrigPlayer.seek(1.5)")
    after = np.array(p.state()["camera"]["target"])
    np.testing.assert_allclose(after - before, [0.4 * (1.5 - 0.8), 0.0, 0.0], atol=2e-3)
    # speed: ] doubles from 1× to 1.5×, the menu shows it; playing at 2× advances twice the wall time
    p.page.keyboard.press("]")
    assert p.state()["speed"] == 1.5
    p.page.locator("select.qt-speed").select_option("2")
    assert p.state()["speed"] == 2
    assert p.errors == []


def test_silhouette_matches_quatrigs_offscreen_render(new_page, tmp_path, walk):
    """The same clip, time and camera through quatrig's OpenGL renderer and the page: the figures overlap."""
    pytest.importorskip("moderngl")
    from quatrig.errors import RenderError
    from quatrig.render import OffscreenRenderer
    from quatrig.render.scene import Character, Scene

    try:
        ours = OffscreenRenderer((W, H), samples=0)
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")
    t = 1.0
    try:
        scene = Scene([Character(walk.clips[0])], show_grid=False, show_shadows=False)
        theirs_img = ours.render(scene, t, CAMERA)
        empty = Scene([], show_grid=False, show_shadows=False)
        background = ours.render(empty, t, CAMERA)
    finally:
        ours.release()
    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [walk], camera=CAMERA, playing=False, time=t))
    p.page.keyboard.press("g")  # no ground, as in our scene
    page_img = p.canvas_pixels()

    a = np.abs(theirs_img[..., :3].astype(int) - background[..., :3].astype(int)).max(axis=2) > 24
    b = page_img[..., 3] > 96  # the canvas is clear where nothing is drawn (the page's gradient shows)
    iou = (a & b).sum() / (a | b).sum()
    from PIL import Image

    Image.fromarray(np.concatenate([theirs_img[..., :3], page_img[..., :3]], axis=1)).save(tmp_path / "both.png")
    assert a.sum() > 2000 and b.sum() > 2000
    assert iou > 0.85, iou  # (measured 0.90: the same bones and spheres, edges anti-aliased differently)
    assert p.errors == []


def _skin_fox(clip, t: float, dqs: bool) -> np.ndarray:
    """World positions of Fox's vertices at ``t``: glTF LBS Σ wᵢ·Jᵢ·IBMᵢ·v, or DQS of the same Jᵢ·IBMᵢ
    (Kavan: unit dual quaternions blended with signs against the largest-weight influence), in numpy."""
    from quatrig.quat import from_matrix, to_matrix

    g = clip.metadata["gltf"]
    skin, prim = g["skins"][0], g["meshes"][0]["primitives"][0]
    wp = clip.fk(t)
    world = np.zeros((len(clip.skeleton), 4, 4))
    world[:, :3, :3], world[:, :3, 3], world[:, 3, 3] = to_matrix(wp.rotations), wp.positions, 1.0
    mats = np.zeros_like(world)
    order = np.asarray(skin["joints"])
    mats[order] = world[order] @ skin["inverse_bind_matrices"]
    v, jnt, w = prim["positions"], prim["joints"], prim["weights"] / prim["weights"].sum(1, keepdims=True)
    if not dqs:
        return np.einsum("vk,vkij,vj->vi", w, mats[jnt], np.c_[v, np.ones(len(v))])[:, :3]
    r = from_matrix(mats[:, :3, :3])  # (J, 4) w, x, y, z
    tq = np.concatenate([np.zeros((len(r), 1)), mats[:, :3, 3]], axis=1)

    def mul(a, b):
        return np.concatenate([a[..., :1] * b[..., :1] - np.sum(a[..., 1:] * b[..., 1:], -1, keepdims=True),
                               a[..., :1] * b[..., 1:] + b[..., :1] * a[..., 1:] + np.cross(a[..., 1:], b[..., 1:])],
                              -1)  # fmt: skip

    d = 0.5 * mul(tq, r)
    rv, dv = r[jnt], d[jnt]  # (V, 4, 4)
    pivot = rv[np.arange(len(v)), np.argmax(w, 1)]
    sw = w * np.sign(np.sum(rv * pivot[:, None], -1) + 1e-300)
    br, bd = np.einsum("vk,vkq->vq", sw, rv), np.einsum("vk,vkq->vq", sw, dv)
    n = np.linalg.norm(br, axis=1, keepdims=True)
    br, bd = br / n, bd / n
    conj = br * [1, -1, -1, -1]
    trans = 2 * mul(bd, conj)[:, 1:]
    u, s = br[:, 1:], br[:, :1]
    return v + 2 * np.cross(u, np.cross(u, v) + s * v) + trans


def test_fox_mesh_is_skinned_where_numpy_skins_it_lbs_and_dqs(new_page, tmp_path):
    """Fox's textured mesh in the page covers what an independent numpy LBS (and DQS) of the glTF covers."""
    from PIL import Image, ImageDraw

    from quatrig.io.gltf import read

    fox = CORPUS / "gltf" / "Fox.glb"
    if not fox.is_file():
        pytest.skip(f"corpus file {fox} not found")
    clip = read(fox, animation="Walk")
    t = 0.4
    cam = Camera(target=(0.0, 40.0, 0.0), distance=260.0, yaw=1.2, pitch=0.25)
    m = motion(fox)
    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [m], camera=cam, playing=False, clip="Walk", skeleton=False))
    p.js(f"window.quatrigPlayer.seek({t})")
    p.page.keyboard.press("g")
    for mode in ("lbs", "dqs"):
        p.js(f"window.quatrigPlayer.setSkinning('{mode}')")
        page_mask = p.canvas_pixels()[..., 3] > 128
        px = cam.project(_skin_fox(clip, t, dqs=mode == "dqs"), W, H).reshape(-1, 3, 2)
        img = Image.new("L", (W, H), 0)
        draw = ImageDraw.Draw(img)
        for tri in px:
            draw.polygon([tuple(q) for q in tri], fill=255)
        ours = np.asarray(img) > 128
        iou = (ours & page_mask).sum() / (ours | page_mask).sum()
        assert ours.sum() > 5000, ours.sum()
        assert iou > 0.96, (mode, iou)  # measured 0.98 for both; the pose 0.2 s later gives 0.66
        own = getattr(clip, "meshes", None)
        if own and hasattr(own[0], "deform"):  # and quatrig's own skinning of the mesh it read agrees
            body = own[0]
            px = cam.project(body.deform(clip.fk(t), method=mode), W, H)[np.asarray(body.indices)]
            img = Image.new("L", (W, H), 0)
            draw = ImageDraw.Draw(img)
            for tri in px:
                draw.polygon([tuple(q) for q in tri], fill=255)
            theirs = np.asarray(img) > 128
            assert (theirs & page_mask).sum() / (theirs | page_mask).sum() > 0.96, mode
    assert p.errors == []


def test_without_webgl_the_page_says_so(browser, tmp_path, walk):
    from web.browser import CHROMIUM_ARGS, chromium_path

    no_gl = browser.browser_type.launch(executable_path=chromium_path(), args=[*CHROMIUM_ARGS, "--disable-3d-apis"])
    try:
        page = no_gl.new_page()
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(_standalone(tmp_path, [walk]))
        msg = wait_js(page, "window.quatrigPlayer && window.quatrigPlayer.error", 20)
        assert "WebGL 2" in msg and "WebGL 2" in page.inner_text("#quatrig-player")
        assert errors == []
    finally:
        no_gl.close()


def test_a_clip_read_from_fox_shows_with_its_textured_mesh(new_page, tmp_path):
    """quatrig.load(Fox) → clip.show()/export: quatrig's writer keeps the clip's own mesh and texture."""
    import quatrig

    fox = CORPUS / "gltf" / "Fox.glb"
    if not fox.is_file():
        pytest.skip(f"corpus file {fox} not found")
    clips = quatrig.load(fox, animation="all")
    if not getattr(clips[0], "meshes", None):
        pytest.skip("this quatrig reads no meshes into clips")
    m = motion(clips)
    p = new_page(width=W, height=H)
    p.open(_standalone(tmp_path, [m], playing=False, clip="Run"))
    it = p.state()["items"][0]
    assert (it["skinned"], it["textured"], it["animation"]) == (1, 1, "Run")
    p.js("window.quatrigPlayer.seek(0.3)")
    got = np.array(p.js("window.quatrigPlayer.jointWorldPositions(0)"))
    np.testing.assert_allclose(got, clips[2].fk(0.3).positions, atol=1e-3)
    assert p.errors == []


def test_files_in_different_units_are_shown_at_the_first_ones_size(new_page, tmp_path, walk):
    """A glb authored in centimetres (100× too big) beside a metre figure: the player scales it as the window does."""
    base = travelling_wave()
    big = FrameClip(base.skeleton.replace(offsets=base.skeleton.offsets * 100), base.rotations,
                    base.translations * 100, fps=base.fps, name="centimetres")  # fmt: skip
    from quatrig.io.gltf.writer import write

    write(big, tmp_path / "cm.glb", scale=1.0)  # as a tool that ignores glTF's metres would write it
    other = motion(tmp_path / "cm.glb")
    config = player_config([walk, other], playing=False)
    scale = [it["scale"] for it in config["items"]]
    assert scale[0] == 1.0 and abs(scale[1] - 0.01) < 1e-9, scale
    assert abs(config["items"][1]["size"] - config["items"][0]["size"]) < 1e-9
    off = [np.array(it["offset"]) for it in config["items"]]
    f = tmp_path / "units.html"
    f.write_text(standalone_html([walk, other], config), encoding="utf-8")
    p = new_page(width=W, height=H)
    p.open(f.as_uri())
    p.js("window.quatrigPlayer.seek(0.5)")
    for k, m in enumerate([walk, other]):
        got = np.array(p.js(f"window.quatrigPlayer.jointWorldPositions({k})"))
        want = m.clips[0].fk(0.5).positions * scale[k] + off[k]
        np.testing.assert_allclose(got, want, atol=1e-4 * np.abs(want).max())
    sizes = [np.ptp(np.array(p.js(f"window.quatrigPlayer.jointWorldPositions({k})")), axis=0).max() for k in (0, 1)]
    assert 0.8 < sizes[1] / sizes[0] < 1.25, sizes
    assert p.errors == []
