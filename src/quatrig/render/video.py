"""Writing frames to PNG, GIF (Pillow) and MP4 (imageio-ffmpeg, whose wheel carries ffmpeg).

Nothing existing is overwritten unless asked (``overwrite=True``).  Writers stream: MP4 frames go to
ffmpeg as they come; GIF frames are quantized as they come and saved at the end.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import QuatrigError, RenderError

__all__ = ["OUTPUT_KINDS", "output_kind", "check_output", "FrameWriter", "write_png"]

#: Extension → kind of output.
OUTPUT_KINDS = {".png": "png", ".gif": "gif", ".mp4": "mp4"}


def output_kind(path) -> str:
    """'png', 'gif' or 'mp4' from the file name.

    Examples
    --------
    >>> output_kind('walk.MP4'), output_kind('shot.png')
    ('mp4', 'png')
    """
    ext = Path(os.fspath(path)).suffix.lower()
    if ext not in OUTPUT_KINDS:
        raise QuatrigError(
            f"{os.fspath(path)}: output must end in {', '.join(OUTPUT_KINDS)}; got {ext or 'no extension'!r}"
        )
    return OUTPUT_KINDS[ext]


def check_output(path, overwrite: bool = False) -> Path:
    """The output path, after checking it may be written (exists only with ``overwrite``; folder exists)."""
    p = Path(os.fspath(path))
    if p.exists() and not overwrite:
        raise QuatrigError(f"{p} exists; use --force (overwrite=True) to replace it")
    if p.is_dir():
        raise QuatrigError(f"{p}: is a folder, expected a file name")
    if not p.parent.exists():
        raise QuatrigError(f"{p.parent}: no such folder")
    return p


def write_png(path, image: np.ndarray, overwrite: bool = False) -> Path:
    """Save an (H, W, 3|4) uint8 image as PNG."""
    from PIL import Image

    p = check_output(path, overwrite)
    # no optimize=True: it tries every filter and compression level (~0.5 s for a 1280x720 frame) to save ~10 %
    Image.fromarray(np.ascontiguousarray(image)).save(p, format="PNG", compress_level=6)
    return p


class FrameWriter:
    """Write (H, W, 3) uint8 frames to a PNG (one frame), GIF or MP4 file.

    Parameters
    ----------
    path : str or os.PathLike
    fps : float
        Frames per second of the animation.
    overwrite : bool
        Replace an existing file.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with FrameWriter(os.path.join(d, 'a.gif'), fps=10) as w:
    ...     for k in range(3):
    ...         w.write(np.full((16, 16, 3), 80 * k, np.uint8))
    >>> w.count
    3
    """

    def __init__(self, path, fps: float = 30.0, overwrite: bool = False, quality: float = 8.0) -> None:
        self.kind = output_kind(path)
        self.path = check_output(path, overwrite)
        self.fps = float(fps)
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise QuatrigError(f"fps must be a positive number, got {fps}")
        self.quality = quality
        self.count = 0
        self._gif: list = []
        self._ffmpeg = None
        self._size: tuple[int, int] | None = None

    def _start_mp4(self, w: int, h: int) -> None:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise RenderError('MP4 output needs imageio-ffmpeg: pip install "quatrig[video]"') from None
        self._ffmpeg = imageio_ffmpeg.write_frames(
            os.fspath(self.path), (w, h), fps=self.fps, codec="libx264", pix_fmt_out="yuv420p",
            quality=self.quality, macro_block_size=2, ffmpeg_log_level="error",
        )  # fmt: skip
        self._ffmpeg.send(None)

    def write(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 frame (all frames the same size)."""
        f = np.ascontiguousarray(frame[..., :3], dtype=np.uint8)
        h, w = f.shape[:2]
        if self._size is None:
            self._size = (w, h)
        elif self._size != (w, h):
            raise RenderError(f"frame size changed from {self._size} to {(w, h)}")
        if self.kind == "png":
            if self.count:
                raise RenderError(f"{self.path}: a PNG holds one frame; use .gif or .mp4 for animation")
            write_png(self.path, f, overwrite=True)
        elif self.kind == "gif":
            from PIL import Image

            self._gif.append(Image.fromarray(f).quantize(colors=255, method=Image.Quantize.FASTOCTREE, dither=0))
        else:
            if w % 2 or h % 2:
                f = f[: h - h % 2, : w - w % 2]
            if self._ffmpeg is None:
                self._start_mp4(f.shape[1], f.shape[0])
            self._ffmpeg.send(np.ascontiguousarray(f))
        self.count += 1

    def close(self) -> None:
        """Finish the file."""
        if self.kind == "gif" and self._gif:
            duration = max(20, int(round(1000.0 / self.fps / 10.0)) * 10)  # GIF delays are in 1/100 s
            self._gif[0].save(self.path, format="GIF", save_all=True, append_images=self._gif[1:], duration=duration,
                              loop=0, optimize=False, disposal=1)  # fmt: skip
            self._gif = []
        if self._ffmpeg is not None:
            self._ffmpeg.close()
            self._ffmpeg = None

    def abort(self) -> None:
        """Stop and delete the partial file."""
        self._gif = []
        if self._ffmpeg is not None:
            try:
                self._ffmpeg.close()
            except Exception:  # noqa: BLE001 - ffmpeg already gone
                pass
            self._ffmpeg = None
        if self.path.exists():
            self.path.unlink()

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
