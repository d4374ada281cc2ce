"""Text for joint names and the HUD: printable ASCII glyphs rendered once with Pillow into an atlas.

The atlas has two channels: red is the glyph's fill coverage, green the fill plus a dark outline, so
labels stay readable over any background.  :meth:`GlyphAtlas.layout` turns strings into glyph quads.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["GlyphAtlas", "find_font"]

_FONT_CANDIDATES = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:/Windows/Fonts/arial.ttf",
]


def find_font(size: int):
    """A Pillow font of ``size`` pixels: DejaVu Sans when installed, else Pillow's built-in font."""
    from PIL import ImageFont

    for path in _FONT_CANDIDATES:
        if os.path.exists(path):
            return ImageFont.truetype(path, size)
    return ImageFont.load_default(size=size)


class GlyphAtlas:
    """ASCII 32..126 glyphs of one font size in an (H, W, 2) uint8 image.

    Examples
    --------
    >>> atlas = GlyphAtlas(14)
    >>> atlas.image.ndim, atlas.image.shape[2]
    (3, 2)
    >>> quads = atlas.layout("Hips")
    >>> quads.shape, bool(atlas.text_width("Hips") > 0)
    ((4, 8), True)
    """

    first, last = 32, 126

    def __init__(self, size: int = 14, outline: int = 2) -> None:
        from PIL import Image, ImageDraw

        font = find_font(size)
        self.size = size
        ascent, descent = font.getmetrics()
        self.line_height = ascent + descent + 2 * outline
        chars = [chr(c) for c in range(self.first, self.last + 1)]
        cell_w = int(max(font.getlength(c) for c in chars)) + 2 * outline + 2
        cell_h = self.line_height + 2
        cols = 16
        rows = (len(chars) + cols - 1) // cols
        w, h = cols * cell_w, rows * cell_h
        fill = Image.new("L", (w, h), 0)
        both = Image.new("L", (w, h), 0)
        df, db = ImageDraw.Draw(fill), ImageDraw.Draw(both)
        self.advance = np.zeros(len(chars))
        self.uv = np.zeros((len(chars), 4))
        self.glyph_w = np.zeros(len(chars))
        for k, c in enumerate(chars):
            x0, y0 = (k % cols) * cell_w, (k // cols) * cell_h
            db.text((x0 + outline, y0 + outline), c, font=font, fill=255, stroke_width=outline, stroke_fill=255)
            df.text((x0 + outline, y0 + outline), c, font=font, fill=255)
            adv = font.getlength(c)
            self.advance[k] = adv
            gw = int(np.ceil(adv)) + 2 * outline
            self.glyph_w[k] = gw
            self.uv[k] = [x0 / w, y0 / h, (x0 + gw) / w, (y0 + self.line_height) / h]
        self.image = np.stack([np.asarray(fill), np.asarray(both)], axis=-1)
        self.outline = outline

    def _index(self, text: str) -> np.ndarray:
        codes = np.frombuffer(text.encode("ascii", "replace"), dtype=np.uint8).astype(np.int64)
        return np.clip(codes, self.first, self.last) - self.first

    def text_width(self, text: str) -> float:
        """Pixel width of ``text`` on one line."""
        return float(self.advance[self._index(text)].sum()) + 2 * self.outline

    def layout(self, text: str, align: str = "left") -> np.ndarray:
        """(N, 8) glyph quads: pixel x, y, w, h relative to the anchor, then atlas u0, v0, u1, v1.

        ``align`` 'left' puts the anchor at the text's top-left; 'center' centres it on the anchor.
        """
        idx = self._index(text)
        if len(idx) == 0:
            return np.zeros((0, 8))
        x = np.concatenate([[0.0], np.cumsum(self.advance[idx])[:-1]])
        y = np.zeros_like(x)
        if align == "center":
            x -= self.text_width(text) / 2.0
            y -= self.line_height / 2.0
        q = np.empty((len(idx), 8))
        q[:, 0], q[:, 1] = x, y
        q[:, 2], q[:, 3] = self.glyph_w[idx], self.line_height
        q[:, 4:] = self.uv[idx]
        return q
