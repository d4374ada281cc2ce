"""Headless rendering of clips and scenes to PNG, GIF and MP4 files, with a progress bar."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._progress import Progress
from ..anim import Clip
from ..errors import QuatrigError
from .camera import Camera
from .scene import Scene

__all__ = [
    "auto_samples",
    "FollowCamera",
    "as_scene",
    "frame_times",
    "camera_from_spec",
    "render_image",
    "render_file",
    "CAMERAS",
]

#: Multisampling of the figures when none is asked for, on a GPU.  On a software renderer (Mesa's llvmpipe,
#: no GPU) the default is 0: there 2x or 4x costs ~10 ms a frame for one figure (≈ 3.5 ms → 14 ms at 1280x720),
#: which would take one character below 60 fps; ask for ``--samples 4`` for smooth edges.
DEFAULT_SAMPLES = 4
_SOFTWARE = ("llvmpipe", "softpipe", "swrast", "software")


def auto_samples(ctx, samples: int | None = None) -> int:
    """``samples`` if given, else :data:`DEFAULT_SAMPLES` on a GPU and 0 on a software renderer (``ctx``'s).

    Examples
    --------
    >>> auto_samples(None), auto_samples(None, 2)
    (4, 2)
    """
    if samples is not None:
        return max(int(samples), 0)
    name = str(ctx.info.get("GL_RENDERER", "")).lower() if ctx is not None else ""
    return 0 if any(k in name for k in _SOFTWARE) else DEFAULT_SAMPLES


#: Named camera directions: (yaw, pitch) in degrees; the figure faces +Z, its left is +X.
CAMERAS = {"front": (0.0, 8.0), "back": (180.0, 8.0), "left": (90.0, 8.0), "right": (-90.0, 8.0),
           "side": (90.0, 8.0), "top": (0.0, 89.0), "three-quarter": (28.0, 14.0)}  # fmt: skip


def as_scene(content, **options) -> Scene:
    """A :class:`Scene` from a Scene, a Clip or a list of clips (laid out side by side)."""
    if isinstance(content, Scene):
        for k, v in options.items():
            setattr(content, k, v)
        return content
    clips = [content] if isinstance(content, Clip) else list(content)
    scene = Scene(clips, **options)
    if len(clips) > 1:
        scene.arrange()
    return scene


def frame_times(scene: Scene, fps: float | None = None, frames: slice | None = None) -> np.ndarray:
    """(N,) times of the frames to render: from the scene start at ``fps`` (default: the clips' rate), the last
    one at the end (clamped, as :meth:`~quatrig.anim.Clip.to_frames` frames a clip: a 2-frame clip at 30 fps
    drawn at 25 fps is 2 frames, not 1, and ends on its last pose).

    >>> from quatrig import FrameClip, figures
    >>> sk = figures.humanoid()
    >>> clip = FrameClip(sk, np.tile(sk.rest_rotations, (2, 1, 1)), fps=30)
    >>> frame_times(Scene([clip]), 25).round(4).tolist(), len(frame_times(Scene([clip]), 30))
    ([0.0, 0.0333], 2)
    """
    fps = float(fps or scene.fps)
    if not np.isfinite(fps) or fps <= 0:
        raise QuatrigError(f"fps must be a positive number, got {fps}")
    n = int(np.ceil(scene.duration * fps - 1e-6)) + 1 if scene.duration > 0 else 1
    idx = np.arange(n)
    if frames is not None:
        idx = idx[frames]
        if len(idx) == 0:
            raise QuatrigError(f"the frame selection is empty (the clip has {n} frames at {fps:g} fps)")
    return np.minimum(scene.start + idx / fps, scene.start + scene.duration)


class FollowCamera:
    """A camera that tracks the figures: its target follows their centre, smoothed over time.

    The direction (yaw, pitch) and distance stay fixed; the distance frames the largest pose seen around
    its own centre, so the figure keeps its size on screen while it travels.  Smoothing is a Gaussian of
    ``smoothing`` seconds over the centres at ``times`` (zero phase: the camera neither lags nor leads).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> from quatrig.anim import FrameClip
    >>> sk = humanoid()
    >>> tr = np.broadcast_to(sk.offsets, (31, len(sk), 3)).copy()
    >>> tr[:, 0, 0] = np.linspace(0.0, 6.0, 31)                       # walks 6 m along X in 1 s
    >>> scene = Scene([FrameClip(sk, sk.rest_pose((31,)).rotations, tr, fps=30)])
    >>> cam = FollowCamera(scene, 16 / 9, np.linspace(0, 1, 31), 0.0, 0.1)
    >>> bool(cam.at(1.0).target[0] - cam.at(0.0).target[0] > 3.0), bool(cam.at(0.5).distance < 6.0)
    (True, True)
    """

    def __init__(self, scene: Scene, aspect: float, times, yaw: float, pitch: float, smoothing: float = 0.5) -> None:
        self.times = np.asarray(times, dtype=np.float64).reshape(-1)
        pts = [ch.all_positions(max_samples=len(self.times), times=self.times) for ch in scene.characters]
        if not pts:
            pts = [np.zeros((len(self.times), 1, 3))]
        allp = np.concatenate(pts, axis=1)  # (T, J, 3)
        centre = (np.nanmin(allp, axis=1) + np.nanmax(allp, axis=1)) / 2.0  # (T, 3)
        if len(self.times) > 1 and smoothing > 0:
            dt = max(float(np.median(np.diff(self.times))), 1e-6)
            sigma = smoothing / dt
            k = np.arange(-int(3 * sigma) - 1, int(3 * sigma) + 2)
            w = np.exp(-0.5 * (k / max(sigma, 1e-9)) ** 2)
            w /= w.sum()
            # odd reflection at the ends keeps a steady walk steady up to the first and last frame
            pad = np.pad(centre, ((len(k) // 2, len(k) // 2), (0, 0)), mode="reflect", reflect_type="odd")
            centre = np.stack([np.convolve(pad[:, c], w, mode="valid") for c in range(3)], axis=1)
        self.centres = centre
        rel = allp - centre[:, None, :]
        lo, hi = np.nanmin(rel.reshape(-1, 3), axis=0), np.nanmax(rel.reshape(-1, 3), axis=0)
        self.base = Camera(yaw=yaw, pitch=pitch).frame(np.stack([lo, hi]), aspect, margin=scene.margin)
        self.offset = self.base.target.copy()  # the framed box's centre relative to the tracked centre

    def target_at(self, time: float) -> np.ndarray:
        """(3,) point looked at, at ``time``."""
        return np.array([np.interp(time, self.times, self.centres[:, c]) for c in range(3)]) + self.offset

    def at(self, time: float) -> Camera:
        """The camera at ``time``."""
        cam = self.base.copy()
        cam.target = self.target_at(time)
        return cam


def camera_from_spec(spec: str | None, scene: Scene, aspect: float, times=None):
    """A camera framing the motion at ``times`` (default: the whole clip).

    ``spec``: a named view (:data:`CAMERAS`), 'yaw,pitch[,distance]' in degrees (aimed at the framed
    content, the distance replacing the framed one), or 'follow' (a :class:`FollowCamera` from the default
    direction, tracking the figures; 'follow,yaw,pitch' sets its direction).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> from quatrig.anim import FrameClip
    >>> sk = humanoid()
    >>> scene = Scene([FrameClip(sk, sk.rest_pose((2,)).rotations)])
    >>> cam = camera_from_spec('front', scene, 16 / 9)
    >>> round(float(np.degrees(cam.yaw)), 1), bool(cam.eye[2] > 1)
    (0.0, True)
    """
    yaw, pitch = scene.view_angles
    if spec is None or spec == "":
        return scene.camera_for(aspect, times=times)
    distance = None
    key = str(spec).lower().replace(" ", "")
    follow = key == "follow" or key.startswith("follow,")
    if follow:
        key = key[len("follow,") :] if key.startswith("follow,") else ""
    if key in CAMERAS:
        yaw, pitch = np.radians(CAMERAS[key])
    elif key:
        try:
            vals = [float(x) for x in key.split(",")]
        except ValueError:
            vals = []
        if len(vals) not in (2, 3) or (follow and len(vals) != 2):
            views = ", ".join(CAMERAS)
            raise QuatrigError(f"--camera must be one of {views}, yaw,pitch[,distance] or follow[,VIEW]; got {spec!r}")
        yaw, pitch = np.radians(vals[:2])
        distance = vals[2] if len(vals) == 3 else None
    pitch = float(np.clip(pitch, -np.radians(89.0), np.radians(89.0)))
    if follow:
        t = frame_times(scene) if times is None else np.asarray(times, dtype=np.float64).reshape(-1)
        return FollowCamera(scene, aspect, t, float(yaw), pitch)
    if distance is not None and distance <= 0:
        raise QuatrigError(f"camera distance must be positive, got {distance}")
    cam = scene.camera_for(aspect, times=times, yaw=float(yaw), pitch=pitch)
    if distance is not None:
        cam.distance = distance
    return cam


def render_image(content, time: float | None = None, size: tuple[int, int] = (1280, 720), camera=None,
                 samples: int | None = None, **scene_options) -> np.ndarray:  # fmt: skip
    """(H, W, 3) uint8 image of a clip (or clips, or a scene) at ``time`` (default: its start).

    ``camera`` is a :class:`Camera`, a spec for :func:`camera_from_spec`, or None (frame this pose).
    """
    from .offscreen import OffscreenRenderer

    scene = as_scene(content, **scene_options)
    r = OffscreenRenderer(size, samples=samples)
    t = scene.start if time is None else float(time)
    try:
        cam = camera if isinstance(camera, Camera) else camera_from_spec(camera, scene, r.aspect, times=[t])
        return r.render(scene, t, cam.at(t) if hasattr(cam, "at") else cam)
    finally:
        r.release()


def render_file(content, path, *, size: tuple[int, int] = (1280, 720), fps: float | None = None,
                frames: slice | None = None, camera=None, overwrite: bool = False, samples: int | None = None,
                progress: bool | None = None, **scene_options) -> tuple[Path, int]:  # fmt: skip
    """Render a clip (or clips, or a scene) to a .png, .gif or .mp4 file.

    Parameters
    ----------
    content : Clip, sequence of Clip, or Scene
    path : output file; its extension chooses the format.  A PNG gets the first selected frame.
    size : (width, height) in pixels.
    fps : output frame rate (default: the clips' rate; GIFs are capped at 50).
    frames : slice of frame indices at ``fps``.
    camera : Camera, spec string or None (frame the rendered frames from the scene's default direction).
    overwrite : replace an existing file.

    Returns
    -------
    (Path, int)
        The written file and the number of frames in it.
    """
    from .offscreen import OffscreenRenderer
    from .video import FrameWriter, check_output, output_kind

    kind = output_kind(path)
    check_output(path, overwrite)
    scene = as_scene(content, **scene_options)
    if kind == "gif" and fps is None:
        fps = min(scene.fps, 25.0)
    times = frame_times(scene, fps, frames)
    if kind == "png":
        times = times[:1]
    r = OffscreenRenderer(size, samples=samples)
    scene.precompute(times)  # one FK of every rendered frame, shared by the camera and the frames
    # frame what is rendered: one frame for a PNG, the selected frames of a video
    cam = camera if isinstance(camera, Camera) else camera_from_spec(camera, scene, r.aspect, times=times)
    rate = float(fps or scene.fps)
    name = os.fspath(path)
    try:
        with FrameWriter(path, fps=rate, overwrite=overwrite) as writer:
            with Progress(len(times), f"rendering {Path(name).name}", enabled=progress, unit="frame") as bar:
                for img in r.frames(scene, times, cam):
                    writer.write(img)
                    bar.update(1)
    finally:
        r.release()
    return Path(name), writer.count
