"""Headless rendering of 2D particle frames to PNG images and MP4 videos.

Frames are drawn with Pillow's ``ImageDraw`` at ``SceneView.supersample`` (default
``SUPERSAMPLE`` = 2) times the output resolution and box-filtered down, which anti-aliases disc
edges and walls. Text (time, step, labels, gauge) is drawn afterwards at the output resolution
with a TrueType font, so it stays crisp. No display or GPU is needed.

World coordinates have y pointing up; image rows grow downward, so the mapping flips y.
The world box ``[xmin_m, xmax_m] x [ymin_m, ymax_m]`` is fitted into the image inside a margin of
``SceneView.margin_px`` pixels with one scale for both axes (discs stay round). With an
automatic image height, strips above and below the box hold the text, title, gauge, band labels
and legend, so no overlay covers a particle or a wall, whatever the box's shape.

Typical use::

    view = SceneView(-0.1, 0.1, 0.0, 0.2, walls=[((-0.1, 0.0), (0.1, 0.0))])
    renderer = FrameRenderer(view)
    with VideoWriter("out.mp4", fps=30) as video:
        for frame in frames:
            video.append(renderer.render(frame.x, frame.y, frame.r, frame.kind, [f"t = {t:.3f} s"]))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from PIL import Image, ImageDraw, ImageFont

from .video import VideoWriter, save_png

__all__ = [
    "DEFAULT_PALETTE",
    "SUPERSAMPLE",
    "Band",
    "FrameRenderer",
    "SceneView",
    "VideoWriter",
    "save_png",
]

RGB = tuple[int, int, int]
Point = tuple[float, float]

#: Supersampling factor used for anti-aliasing (drawing at this multiple, then box-filtering down).
SUPERSAMPLE = 2

#: Eight well separated colours (Matplotlib "tab10" without grey and olive).
DEFAULT_PALETTE: tuple[RGB, ...] = (
    (31, 119, 180),  # blue
    (255, 127, 14),  # orange
    (44, 160, 44),  # green
    (214, 39, 40),  # red
    (148, 103, 189),  # purple
    (140, 86, 75),  # brown
    (227, 119, 194),  # pink
    (23, 190, 207),  # cyan
)

_WALL_COLOUR: RGB = (50, 50, 50)
_PERIODIC_COLOUR: RGB = (150, 150, 150)
_BAR_POSITIVE: RGB = (214, 39, 40)
_BAR_NEGATIVE: RGB = (31, 119, 180)
_OUTLINE_MIN_RADIUS_PX = 3.0
_MIN_RADIUS_PX = 1.0
_FONT_CANDIDATES = (
    "DejaVuSans.ttf",
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "LiberationSans-Regular.ttf",
    "Arial.ttf",
)


@dataclass
class Band:
    """A marked x-interval drawn on a horizontal wall, e.g. the image area on the photoconductor.

    Attributes:
        x0_m: Left end of the interval (m).
        x1_m: Right end of the interval (m).
        y_m: Height of the wall the band lies on (m).
        color: RGB colour of the band.
        label: Optional text drawn next to the band (on the outside of the scene where possible).
    """

    x0_m: float
    x1_m: float
    y_m: float
    color: RGB
    label: str = ""


#: default text height as a fraction of the image width (16 px at the default 800 px)
FONT_FRACTION = 1.0 / 50.0
#: smallest default text height (px)
MIN_FONT_PX = 12


@dataclass
class SceneView:
    """What part of the world is shown and how the static scene looks.

    Attributes:
        xmin_m: Left edge of the world box shown (m).
        xmax_m: Right edge of the world box shown (m).
        ymin_m: Bottom edge of the world box shown (m).
        ymax_m: Top edge of the world box shown (m).
        width_px: Image width in pixels (including the margins).
        height_px: Image height in pixels; ``None`` keeps the world box aspect ratio. When given,
            the box is fitted with one scale for both axes and centred (letterboxed).
        walls: Wall segments ``((x0, y0), (x1, y1))`` in world coordinates (m).
        bands: Marked intervals on walls, see :class:`Band`.
        periodic_x: If true, discs crossing ``xmin_m``/``xmax_m`` are also drawn wrapped on the
            other side, discs are clipped to the box in x and the periodic edges are dashed.
        background: Background RGB colour.
        palette: Disc colours, indexed by ``color_index % len(palette)``.
        title: Optional title, drawn centred in its own strip above the world box.
        margin_px: Empty border around the world box, so walls on the box edge stay visible.
        font_px: Font size for text; ``None`` picks one from the image width
            (:data:`FONT_FRACTION` of it, at least :data:`MIN_FONT_PX`).
        supersample: Anti-aliasing factor (draw at this multiple, then box-filter down); 1 turns
            anti-aliasing off, which is roughly twice as fast for large frames.
        strips: With an automatic height, reserve strips above and below the box for the
            overlays (text, title, gauge, band labels, legend), so that none covers the box;
            false draws them inside its corners (an image of the box alone).
    """

    xmin_m: float
    xmax_m: float
    ymin_m: float
    ymax_m: float
    width_px: int = 800
    height_px: int | None = None
    walls: list[tuple[Point, Point]] = field(default_factory=list)
    bands: list[Band] = field(default_factory=list)
    periodic_x: bool = False
    background: RGB = (255, 255, 255)
    palette: list[RGB] = field(default_factory=lambda: list(DEFAULT_PALETTE))
    title: str = ""
    margin_px: int = 16
    font_px: int | None = None
    supersample: int = SUPERSAMPLE
    strips: bool = True


@lru_cache(maxsize=16)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Return a TrueType font of ``size`` pixels, falling back to Pillow's built-in font."""
    for name in _FONT_CANDIDATES:
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            continue
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # very old Pillow without a scalable default font
        return ImageFont.load_default()


def _darker(c: RGB, f: float = 0.55) -> RGB:
    """Return colour ``c`` scaled towards black by factor ``f``."""
    return (int(c[0] * f), int(c[1] * f), int(c[2] * f))


def _blend(a: RGB, b: RGB, t: float) -> RGB:
    """Return the colour ``(1 - t) * a + t * b``."""
    return (
        round(a[0] + t * (b[0] - a[0])),
        round(a[1] + t * (b[1] - a[1])),
        round(a[2] + t * (b[2] - a[2])),
    )


def _ink_for(background: RGB) -> RGB:
    """Return black or white, whichever contrasts with ``background``."""
    lum = 0.299 * background[0] + 0.587 * background[1] + 0.114 * background[2]
    return (0, 0, 0) if lum > 128 else (255, 255, 255)


class FrameRenderer:
    """Render particle frames of one :class:`SceneView` to RGB arrays.

    The static part of the scene (background) is prepared once; each :meth:`render` call draws
    discs, walls, bands and overlays on a copy.
    """

    def __init__(self, view: SceneView) -> None:
        """Set up the world-to-pixel mapping for ``view``.

        Args:
            view: Scene description. Its box must have positive width and height.

        Raises:
            ValueError: If the box is empty or the image would be too small.
        """
        wx = view.xmax_m - view.xmin_m
        wy = view.ymax_m - view.ymin_m
        if not (wx > 0 and wy > 0):
            raise ValueError(
                f"empty world box: x [{view.xmin_m}, {view.xmax_m}], "
                f"y [{view.ymin_m}, {view.ymax_m}]"
            )
        if not view.palette:
            raise ValueError("palette must not be empty")
        if int(view.supersample) < 1:
            raise ValueError("supersample must be >= 1")
        self._ss = int(view.supersample)
        self.view = view
        self.width_px = int(view.width_px)
        self._font_px = (
            int(view.font_px)
            if view.font_px
            else max(MIN_FONT_PX, round(self.width_px * FONT_FRACTION))
        )
        self._small_font_px = max(9, round(self._font_px * 0.85))
        self._font = _font(self._font_px)
        self._small_font = _font(self._small_font_px)
        #: With an automatic image height (the frames of a run), every box, tall or wide, gets
        #: its overlays in strips reserved outside it: text, title and gauge above, band
        #: labels and the legend below, so that they never cover particles or walls. A given
        #: height (a fixed window) draws them inside the box's corners.
        self._outside = view.height_px is None and view.strips
        #: Height of the title strip above the world box (0 without a title).
        self._title_px = self._font_px + 6 if (view.title or self._outside) else 0
        #: Height of the strip below the box (flat boxes: band labels, then the legend).
        self._bottom_px = 2 * (self._small_font_px + 6) if self._outside else 0
        m = int(view.margin_px)
        top = m + self._title_px
        inner_w = self.width_px - 2 * m
        if inner_w < 2:
            raise ValueError("width_px too small for margin_px")
        if view.height_px is None:
            scale = inner_w / wx
            self.height_px = round(wy * scale) + m + top + self._bottom_px
            off_x, off_y = float(m), float(top)
        else:
            self.height_px = int(view.height_px)
            inner_h = self.height_px - m - top
            if inner_h < 2:
                raise ValueError("height_px too small for margin_px and title")
            scale = min(inner_w / wx, inner_h / wy)
            off_x = m + 0.5 * (inner_w - wx * scale)
            off_y = top + 0.5 * (inner_h - wy * scale)
        #: Pixels per metre in the output image.
        self.scale_px_per_m = float(scale)
        self._off_x = off_x
        self._off_y = off_y
        self._palette = np.asarray(view.palette, dtype=np.int64).reshape(-1, 3)
        self._palette_t: list[RGB] = [(int(c[0]), int(c[1]), int(c[2])) for c in self._palette]
        self._outline_t = [_darker(c) for c in self._palette_t]
        self._ink = _ink_for(view.background)
        ss = self._ss
        self._canvas_size = (self.width_px * ss, self.height_px * ss)

    # ------------------------------------------------------------------ mapping
    def world_to_px(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Map world coordinates (m) to continuous output-pixel coordinates.

        Pixel ``(i, j)`` (column, row) covers ``[i, i+1) x [j, j+1)``, so its centre is at
        ``(i + 0.5, j + 0.5)``. Rows grow downward, world y grows upward.

        Args:
            x: World x (m), scalar or array.
            y: World y (m), scalar or array.

        Returns:
            ``(px, py)`` as float arrays (column, row).
        """
        v = self.view
        px = self._off_x + (np.asarray(x, dtype=np.float64) - v.xmin_m) * self.scale_px_per_m
        py = self._off_y + (v.ymax_m - np.asarray(y, dtype=np.float64)) * self.scale_px_per_m
        return px, py

    # ------------------------------------------------------------------ render
    def render(
        self,
        x: ArrayLike,
        y: ArrayLike,
        radius: ArrayLike,
        color_index: ArrayLike,
        text_lines: Sequence[str] = (),
        bar: tuple[float, float, float, str] | None = None,
        legend: Sequence[tuple[int, str]] = (),
    ) -> np.ndarray:
        """Draw one frame.

        Args:
            x: Disc centre x (m), shape ``(n,)``.
            y: Disc centre y (m), shape ``(n,)``.
            radius: Disc radii (m), shape ``(n,)`` or scalar. Drawn at least 1 px in radius.
            color_index: Palette index per disc (taken modulo the palette length), shape ``(n,)``
                or scalar.
            text_lines: Lines drawn at the top left (time, step, ...).
            bar: ``(value, vmin, vmax, label)``: a vertical gauge at the right edge, filled from
                zero (or ``vmin`` if zero is out of range) to ``value``; positive values red,
                negative blue. ``label`` is drawn above it, e.g. ``"U_roll = -300 V"``.
            legend: ``(color_index, label)`` entries drawn at the bottom left.

        Returns:
            RGB image as a ``(height_px, width_px, 3)`` uint8 array.
        """
        view = self.view
        ss = self._ss
        xa = np.asarray(x, dtype=np.float64).ravel()
        n = xa.size
        ya = np.asarray(y, dtype=np.float64).ravel()
        if ya.size != n:
            raise ValueError(f"x and y sizes differ: {n} vs {ya.size}")
        ra = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)) if n else np.zeros(0)
        ci = (
            np.broadcast_to(np.asarray(color_index, dtype=np.int64), (n,))
            if n
            else np.zeros(0, int)
        )

        img = Image.new("RGB", self._canvas_size, view.background)
        draw = ImageDraw.Draw(img)
        if n:
            self._draw_discs(draw, xa, ya, ra, ci)
        if view.periodic_x:
            self._clip_periodic(img, draw)
        self._draw_walls(draw)
        self._draw_bands(draw)

        out = img.reduce(ss) if ss > 1 else img
        if (
            text_lines
            or bar is not None
            or legend
            or view.title
            or any(b.label for b in view.bands)
        ):
            self._draw_overlays(out, list(text_lines), bar, list(legend))
        return np.asarray(out).copy()

    # ------------------------------------------------------------------ pieces
    def _draw_discs(
        self, draw: ImageDraw.ImageDraw, x: np.ndarray, y: np.ndarray, r: np.ndarray, ci: np.ndarray
    ) -> None:
        """Draw discs onto the supersampled image, with periodic copies if enabled."""
        view = self.view
        ss = self._ss
        if view.periodic_x:
            period = view.xmax_m - view.xmin_m
            left = x - r < view.xmin_m
            right = x + r > view.xmax_m
            x = np.concatenate([x, x[left] + period, x[right] - period])
            y = np.concatenate([y, y[left], y[right]])
            r = np.concatenate([r, r[left], r[right]])
            ci = np.concatenate([ci, ci[left], ci[right]])
        px, py = self.world_to_px(x, y)
        rp = np.maximum(r * self.scale_px_per_m, _MIN_RADIUS_PX)
        # Cull discs entirely outside the image.
        vis = (px + rp > 0) & (px - rp < self.width_px) & (py + rp > 0) & (py - rp < self.height_px)
        vis &= np.isfinite(px) & np.isfinite(py) & np.isfinite(rp)
        if not np.all(vis):
            px, py, rp, ci = px[vis], py[vis], rp[vis], ci[vis]
        if px.size == 0:
            return
        k = ci % len(self._palette_t)
        pxs, pys, rs = px * ss, py * ss, rp * ss
        # PIL's ellipse covers pixel columns x0..x1 inclusive, so subtract one at the far side.
        boxes = np.stack([pxs - rs, pys - rs, pxs + rs - 1.0, pys + rs - 1.0], axis=1).tolist()
        outlined = (rp >= _OUTLINE_MIN_RADIUS_PX).tolist()
        kl = k.tolist()
        fills, outs = self._palette_t, self._outline_t
        ellipse = draw.ellipse
        for box, kk, ol in zip(boxes, kl, outlined, strict=True):
            if ol:
                ellipse(box, fill=fills[kk], outline=outs[kk], width=ss)
            else:
                ellipse(box, fill=fills[kk])

    def _clip_periodic(self, img: Image.Image, draw: ImageDraw.ImageDraw) -> None:
        """Blank the margins left/right of a periodic box and dash its periodic edges."""
        ss = self._ss
        bg = self.view.background
        x0, y0 = self.world_to_px(self.view.xmin_m, self.view.ymax_m)
        x1, y1 = self.world_to_px(self.view.xmax_m, self.view.ymin_m)
        w, h = img.size
        xl, xr = round(float(x0) * ss), round(float(x1) * ss)
        if xl > 0:
            draw.rectangle((0, 0, xl - 1, h), fill=bg)
        if xr < w:
            draw.rectangle((xr, 0, w, h), fill=bg)
        ya, yb = float(y0) * ss, float(y1) * ss
        dash = 6 * ss
        for xe in (xl, xr - 1):
            yy = ya
            while yy < yb:
                draw.line((xe, yy, xe, min(yy + dash, yb)), fill=_PERIODIC_COLOUR, width=ss)
                yy += 2 * dash

    def _draw_walls(self, draw: ImageDraw.ImageDraw) -> None:
        """Draw wall segments as dark 2 px lines."""
        ss = self._ss
        for (xa, ya), (xb, yb) in self.view.walls:
            p, q = self.world_to_px([xa, xb], [ya, yb])
            draw.line((p[0] * ss, q[0] * ss, p[1] * ss, q[1] * ss), fill=_WALL_COLOUR, width=2 * ss)

    def _draw_bands(self, draw: ImageDraw.ImageDraw) -> None:
        """Draw bands as 5 px thick coloured strips centred on their wall."""
        ss = self._ss
        half = 2.5 * ss
        for b in self.view.bands:
            p, q = self.world_to_px([b.x0_m, b.x1_m], [b.y_m, b.y_m])
            xa, xb = sorted((float(p[0]) * ss, float(p[1]) * ss))
            yc = float(q[0]) * ss
            draw.rectangle((xa, yc - half, xb, yc + half), fill=tuple(b.color))

    def _draw_overlays(
        self,
        img: Image.Image,
        text_lines: list[str],
        bar: tuple[float, float, float, str] | None,
        legend: list[tuple[int, str]],
    ) -> None:
        """Draw text, gauge, legend, title and band labels at output resolution onto ``img``.

        Text gets a halo in the background colour, so it stays legible over discs and walls.
        Text lines go to the top left and the legend to the bottom left of the world box, the
        gauge to its right edge, the title into its own strip above the box.
        """
        view = self.view
        w, h = img.size
        d = ImageDraw.Draw(img)
        font, small = self._font, self._small_font
        fs, sfs = self._font_px, self._small_font_px
        ink, bg = self._ink, view.background
        halo = max(1, round(fs / 7))
        # World box in output pixels (clamped to the image).
        bx0, by0 = (float(v) for v in self.world_to_px(view.xmin_m, view.ymax_m))
        bx1, by1 = (float(v) for v in self.world_to_px(view.xmax_m, view.ymin_m))
        bx0, by0, bx1, by1 = max(bx0, 0.0), max(by0, 0.0), min(bx1, w - 1.0), min(by1, h - 1.0)
        pad = 4.0

        def text(xy: tuple[float, float], s: str, f: Any, colour: RGB = ink) -> None:
            d.text(xy, s, fill=colour, font=f, stroke_width=halo, stroke_fill=bg)

        def width(s: str, f: Any) -> float:
            return float(d.textlength(s, font=f))

        if self._outside:
            self._draw_outside_overlays(
                d, text, width, (bx0, by0, bx1, by1), text_lines, bar, legend
            )
            legend, text_lines, bar = [], [], None
        elif view.title:
            tx = max(0.5 * (w - width(view.title, font)), 0.0)
            text((tx, max(by0 - self._title_px - 2, 0.0)), view.title, font)

        lh = fs + 3
        for i, s in enumerate(text_lines):
            text((bx0 + pad + halo, by0 + pad + i * lh), s, font)

        for b in view.bands:
            if not b.label:
                continue
            p, q = self.world_to_px([b.x0_m, b.x1_m], [b.y_m, b.y_m])
            tw = width(b.label, small)
            tx = float(np.clip(0.5 * (p[0] + p[1]) - 0.5 * tw, 1.0, max(w - tw - 1.0, 1.0)))
            yc = float(q[0])
            below = yc > 0.5 * h  # a band in the lower half gets its label below it
            ty = yc + 4.0 if below else yc - 6.0 - sfs
            ty = float(np.clip(ty, 0.0, max(h - sfs - 3.0, 0.0)))
            text((tx, ty), b.label, small, _darker((b.color[0], b.color[1], b.color[2]), 0.8))

        if bar is not None:
            value, vmin, vmax, label = float(bar[0]), float(bar[1]), float(bar[2]), str(bar[3])
            if not vmax > vmin:
                vmax = vmin + 1.0
            gh = max(30.0, 0.35 * (by1 - by0))
            gw = float(max(8, fs // 2 + 2))
            t_hi, t_lo = f"{vmax:.3g}", f"{vmin:.3g}"
            tick_w = max(width(t_hi, small), width(t_lo, small))
            gx1 = bx1 - pad - halo - tick_w - 4.0
            gx0 = gx1 - gw
            gy0 = 0.5 * (by0 + by1 - gh) + 0.5 * lh
            gy1 = gy0 + gh

            def vy(v: float) -> float:
                t = (min(max(v, vmin), vmax) - vmin) / (vmax - vmin)
                return gy1 - t * gh

            base = 0.0 if vmin <= 0.0 <= vmax else vmin
            ya, yb = sorted((vy(base), vy(value)))
            d.rectangle((gx0, gy0, gx1, gy1), fill=_blend(bg, ink, 0.08))
            if yb - ya >= 0.5:
                col = _BAR_POSITIVE if value >= 0 else _BAR_NEGATIVE
                d.rectangle((gx0, ya, gx1, yb), fill=col)
            d.rectangle((gx0, gy0, gx1, gy1), outline=ink, width=1)
            if vmin < 0.0 < vmax:
                y0 = float(round(vy(0.0)))
                d.line((gx0 - 3, y0, gx1 + 3, y0), fill=ink, width=1)
            text((gx1 + 4.0, gy0 - 0.5 * sfs - 1), t_hi, small)
            text((gx1 + 4.0, gy1 - 0.5 * sfs - 1), t_lo, small)
            lw = width(label, small)
            lx = min(0.5 * (gx0 + gx1) - 0.5 * lw, bx1 - pad - halo - lw)
            text((lx, gy0 - sfs - 10.0), label, small)

        if legend:
            llh = sfs + 4
            x0 = bx0 + pad + halo
            y0 = by1 - pad - halo - llh * len(legend)
            for i, (k, s) in enumerate(legend):
                c = self._palette_t[int(k) % len(self._palette_t)]
                yy = y0 + i * llh
                d.ellipse((x0, yy + 2, x0 + sfs - 2, yy + sfs), fill=c, outline=_darker(c), width=1)
                text((x0 + sfs + 3, yy), s, small)

    def _draw_outside_overlays(
        self,
        d: ImageDraw.ImageDraw,
        text: Any,
        width: Any,
        box: tuple[float, float, float, float],
        text_lines: list[str],
        bar: tuple[float, float, float, str] | None,
        legend: list[tuple[int, str]],
    ) -> None:
        """Overlays outside the box (automatic image height): the text lines joined on one line
        at the top left, the title centred (moved right of the text if they would meet), the
        gauge as a horizontal bar with its label at the top right; the legend in one row below
        the band labels, under the box."""
        bx0, by0, bx1, by1 = box
        font, small = self._font, self._small_font
        fs, sfs = self._font_px, self._small_font_px
        ink, bg = self._ink, self.view.background
        ty = max(by0 - self._title_px - 2, 0.0)
        line = "   ".join(text_lines)
        if line:
            text((bx0, ty), line, font)
        right = bx1
        if bar is not None:
            value, vmin, vmax, label = float(bar[0]), float(bar[1]), float(bar[2]), str(bar[3])
            if not vmax > vmin:
                vmax = vmin + 1.0
            gw, gh = max(60.0, 6.0 * fs), max(6.0, 0.5 * fs)
            gx1 = bx1
            gx0 = gx1 - gw
            gy0 = ty + 0.5 * (fs - gh) + 2
            gy1 = gy0 + gh

            def vx(v: float) -> float:
                return gx0 + (min(max(v, vmin), vmax) - vmin) / (vmax - vmin) * gw

            base = 0.0 if vmin <= 0.0 <= vmax else vmin
            xa, xb = sorted((vx(base), vx(value)))
            d.rectangle((gx0, gy0, gx1, gy1), fill=_blend(bg, ink, 0.08))
            if xb - xa >= 0.5:
                d.rectangle((xa, gy0, xb, gy1), fill=_BAR_POSITIVE if value >= 0 else _BAR_NEGATIVE)
            d.rectangle((gx0, gy0, gx1, gy1), outline=ink, width=1)
            if vmin < 0.0 < vmax:
                x0 = float(round(vx(0.0)))
                d.line((x0, gy0 - 2, x0, gy1 + 2), fill=ink, width=1)
            lw = width(label, small)
            text((gx0 - 8.0 - lw, ty + 0.5 * (fs - sfs)), label, small)
            right = gx0 - 16.0 - lw
        if self.view.title:
            tw = width(self.view.title, font)
            tx = 0.5 * (bx0 + bx1 - tw)
            if line:
                tx = max(tx, bx0 + width(line, font) + 2.0 * fs)
            if tx + tw <= right:
                text((tx, ty), self.view.title, font)
        if legend:
            yy = by1 + 2.0 + (sfs + 6)
            x = bx0
            for k, s in legend:
                c = self._palette_t[int(k) % len(self._palette_t)]
                d.ellipse((x, yy + 2, x + sfs - 2, yy + sfs), fill=c, outline=_darker(c), width=1)
                text((x + sfs + 3, yy), s, small)
                x += sfs + 3 + width(s, small) + 1.5 * sfs
