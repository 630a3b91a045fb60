"""Tests for taichi_dem.render (headless PNG/MP4 rendering; no Taichi needed)."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as iio
import numpy as np
import pytest
from PIL import Image

from taichi_dem.render import (
    DEFAULT_PALETTE,
    Band,
    FrameRenderer,
    SceneView,
    VideoWriter,
    save_png,
)

WHITE = (255, 255, 255)

# imageio-ffmpeg's frame reader does not close ffmpeg's pipes when ffmpeg has already exited at
# the end of the file (imageio_ffmpeg/_io.py read_frames, ``finally``), a ResourceWarning that
# surfaces at random as PytestUnraisableExceptionWarning. It comes from reading the video back in
# the test, not from VideoWriter, so it is ignored for the video tests only.
_IGNORE_READER_LEAK = pytest.mark.filterwarnings(
    "ignore::pytest.PytestUnraisableExceptionWarning", "ignore::ResourceWarning"
)


def _unit_view(**kwargs: object) -> SceneView:
    """Unit box, 100 px wide, no margin, no overlay strips: 100 px/m, pixel (col, row) =
    (100 x, 100 (1 - y))."""
    return SceneView(0.0, 1.0, 0.0, 1.0, width_px=100, margin_px=0, strips=False, **kwargs)  # type: ignore[arg-type]


def _count_frames(path: Path) -> tuple[int, tuple[int, ...]]:
    """Read an MP4 back with imageio and return (number of frames, shape of the first frame)."""
    frames = iio.mimread(str(path), format="FFMPEG", memtest=False)  # type: ignore[arg-type]
    return len(frames), frames[0].shape


def test_disc_at_world_position_with_y_up() -> None:
    """A disc at world (0.25, 0.75) lands at column 25, row 25 (y up), in its palette colour.

    Also checks the mirrored position (row 75) and far corners are background, and that a
    second disc with another colour index appears at (0.8, 0.2) -> column 80, row 80.
    """
    fr = FrameRenderer(_unit_view())
    assert fr.width_px == 100 and fr.height_px == 100
    img = fr.render([0.25, 0.8], [0.75, 0.2], [0.05, 0.05], [1, 2])
    assert img.shape == (100, 100, 3) and img.dtype == np.uint8
    assert tuple(img[25, 25]) == DEFAULT_PALETTE[1]
    assert tuple(img[80, 80]) == DEFAULT_PALETTE[2]
    for row, col in [(75, 25), (20, 80), (2, 97), (97, 2), (50, 50)]:
        assert tuple(img[row, col]) == WHITE, (row, col)
    px, py = fr.world_to_px(0.25, 0.75)
    assert float(px) == pytest.approx(25.0) and float(py) == pytest.approx(25.0)


def test_margin_and_letterbox_mapping() -> None:
    """With a margin and a fixed taller height, the box is centred and discs stay round.

    A 200 px wide image with 10 px margin maps the unit box to 180 px; with height 300 the
    box is centred vertically, so world (0.5, 0.5) sits at pixel (100, 150).
    """
    view = SceneView(0.0, 1.0, 0.0, 1.0, width_px=200, height_px=300, margin_px=10)
    fr = FrameRenderer(view)
    assert fr.scale_px_per_m == pytest.approx(180.0)
    px, py = fr.world_to_px(0.5, 0.5)
    assert (float(px), float(py)) == (pytest.approx(100.0), pytest.approx(150.0))
    img = fr.render([0.5], [0.5], [0.1], [3])
    assert img.shape == (300, 200, 3)
    assert tuple(img[150, 100]) == DEFAULT_PALETTE[3]
    # Round: equal extent of the colour along the row and the column through the centre.
    mask = np.all(img == DEFAULT_PALETTE[3], axis=2)
    assert abs(int(mask[150].sum()) - int(mask[:, 100].sum())) <= 1


def test_colour_index_wraps_and_tiny_disc_visible() -> None:
    """Colour index is taken modulo the palette length, and a sub-pixel disc is still drawn."""
    palette = [(200, 0, 0), (0, 0, 200)]
    fr = FrameRenderer(_unit_view(palette=palette))
    img = fr.render([0.305, 0.705], [0.505, 0.505], [0.1, 1e-6], [3, 0])
    assert tuple(img[49, 30]) == palette[1]
    near = img[45:55, 65:76].astype(int)  # around pixel (70.5, 49.5)
    assert (near[..., 0] - near[..., 2]).max() > 100  # some clearly red pixel
    assert tuple(img[49, 60]) == WHITE and tuple(img[49, 80]) == WHITE


def test_periodic_wrap_draws_second_copy() -> None:
    """A disc crossing xmax is drawn again just inside xmin only when periodic_x is on."""
    x, y, r = [0.95], [0.5], [0.1]  # covers x in [0.85, 1.05] -> wrapped part [0, 0.05]
    plain = FrameRenderer(_unit_view()).render(x, y, r, [0])
    wrapped = FrameRenderer(_unit_view(periodic_x=True)).render(x, y, r, [0])
    colour = DEFAULT_PALETTE[0]
    assert tuple(plain[50, 96]) == colour and tuple(wrapped[50, 96]) == colour
    assert tuple(plain[50, 2]) == WHITE
    assert tuple(wrapped[50, 2]) == colour
    assert tuple(wrapped[50, 10]) == WHITE


def test_walls_bands_and_overlays_draw() -> None:
    """Walls, a labelled band, text, legend, title and the gauge draw and change pixels.

    The gauge is coloured differently for positive and negative values.
    """
    view = SceneView(
        -1.0,
        1.0,
        0.0,
        1.0,
        width_px=400,
        walls=[((-1.0, 0.0), (1.0, 0.0)), ((-1.0, 1.0), (1.0, 1.0))],
        bands=[Band(-0.2, 0.2, 0.0, (230, 160, 0), "image area")],
        periodic_x=True,
        title="title",
    )
    fr = FrameRenderer(view)
    empty = fr.render([], [], [], [])
    assert empty.shape == (fr.height_px, 400, 3)
    _, py = fr.world_to_px(0.0, 0.0)
    assert tuple(empty[int(py), 200]) == (230, 160, 0)  # band over the floor wall
    pos = fr.render([0.0], [0.5], [0.05], [0], ["t = 1 s", "step 10"], (300.0, -500.0, 500.0, "U"))
    neg = fr.render(
        [0.0], [0.5], [0.05], [0], ["t = 1 s"], (-300.0, -500.0, 500.0, "U"), [(1, "a")]
    )
    right = slice(300, 400)

    def has(img: np.ndarray, c: tuple[int, int, int]) -> bool:
        return bool(np.any(np.all(img[:, right] == c, axis=2)))

    assert has(pos, (214, 39, 40)) and not has(pos, (31, 119, 180))
    assert has(neg, (31, 119, 180)) and not has(neg, (214, 39, 40))
    assert np.any(pos[:40, :80] != empty[:40, :80])  # text at top left


def test_save_png_roundtrip(tmp_path: Path) -> None:
    """save_png writes a PNG (creating the folder) that reads back identical."""
    img = FrameRenderer(_unit_view()).render([0.5], [0.5], [0.2], [4], ["hello"])
    path = tmp_path / "sub" / "frame.png"
    save_png(img, path)
    back = np.asarray(Image.open(path).convert("RGB"))
    np.testing.assert_array_equal(back, img)


@_IGNORE_READER_LEAK
def test_video_five_frames_even_size(tmp_path: Path) -> None:
    """Five odd-sized frames make an MP4 that imageio reads back as 5 frames of even size."""
    fr = FrameRenderer(SceneView(0.0, 1.0, 0.0, 1.0, width_px=101, height_px=75, margin_px=0))
    path = tmp_path / "v.mp4"
    with VideoWriter(path, fps=10) as video:
        for i in range(5):
            video.append(fr.render([0.1 + 0.15 * i], [0.5], [0.1], [i], [f"frame {i}"]))
    assert video.frames_written == 5
    n, shape = _count_frames(path)
    assert n == 5
    assert shape == (76, 102, 3)


@_IGNORE_READER_LEAK
def test_video_kept_on_exception_and_close_twice(tmp_path: Path) -> None:
    """An exception inside the with-block propagates but the frames so far stay in a valid file.

    close() may be called again afterwards without error; append after close raises.
    """
    fr = FrameRenderer(SceneView(0.0, 1.0, 0.0, 1.0, width_px=64, margin_px=0, strips=False))
    path = tmp_path / "crash.mp4"
    with pytest.raises(ValueError, match="boom"), VideoWriter(path, fps=5) as video:
        for i in range(3):
            video.append(fr.render([0.5], [0.5], [0.1 + 0.1 * i], [0]))
        raise ValueError("boom")
    video.close()
    video.close()
    assert path.exists() and path.stat().st_size > 0
    n, shape = _count_frames(path)
    assert n == 3 and shape == (64, 64, 3)
    with pytest.raises(RuntimeError):
        video.append(np.zeros((64, 64, 3), np.uint8))


@pytest.mark.parametrize(
    "box",
    [
        (0.0, 2.0, 0.0, 0.1),  # 20x wider than tall: a toner layer over several image periods
        (-0.1, 0.1, 0.0, 0.4),  # 2x taller than wide: the packing vessel
        (-0.15, 0.15, 0.0, 0.45),  # the hopper
        (0.0, 1.0, 0.0, 1.0),  # square
    ],
    ids=["wide", "tall", "hopper", "square"],
)
def test_overlays_stay_outside_the_box(box: tuple[float, float, float, float]) -> None:
    """In every box shape: text, title, gauge, band label and legend are drawn in strips above
    and below the box, so the box's pixels (particles, and walls on its edges) are the same with
    and without them, and the overlays do change the image. Reference: the same frame rendered
    without overlays."""
    x0, x1, y0, y1 = box
    band = Band(x0 + 0.4 * (x1 - x0), x0 + 0.6 * (x1 - x0), y0, (230, 190, 40), "image area")
    walls = [((x0, y0), (x1, y0)), ((x0, y0), (x0, y1)), ((x1, y0), (x1, y1))]
    bare = FrameRenderer(SceneView(*box, width_px=800, bands=[band], walls=walls))
    fr = FrameRenderer(SceneView(*box, width_px=800, title="scene", bands=[band], walls=walls))
    assert fr.height_px == bare.height_px
    rng = np.random.default_rng(0)
    r = 0.01 * min(x1 - x0, y1 - y0)
    x, y = rng.uniform(x0 + r, x1 - r, 300), rng.uniform(y0 + r, y1 - r, 300)
    # particles in the corners, where overlays used to sit
    x = np.concatenate([x, [x0 + r, x0 + r, x1 - r, x1 - r]])
    y = np.concatenate([y, [y0 + r, y1 - r, y0 + r, y1 - r]])
    plain = fr.render(x, y, r, 0)
    full = fr.render(
        x, y, r, 0,
        text_lines=["t = 550.000 ms", "step 220000", "N = 149"],
        bar=(1200.0, -300.0, 1200.0, "roll +1200 V"),
        legend=[(0, "r = 5 mm"), (1, "r = 10 mm")],
    )  # fmt: skip
    px, py = fr.world_to_px([x0, x1], [y1, y0])
    inside = (slice(int(py[0]) - 1, int(py[1]) + 2), slice(int(px[0]) - 1, int(px[1]) + 2))
    assert np.array_equal(plain[inside], full[inside])
    assert (plain != full).any(axis=2).sum() > 500  # the overlays are drawn (outside)


def test_default_text_is_legible() -> None:
    """Reference: the default text height, FONT_FRACTION of the width and at least 12 px
    (16 px at the default 800 px); the time line's glyphs are that tall in the image."""
    from taichi_dem.render import FONT_FRACTION, MIN_FONT_PX

    fr = FrameRenderer(SceneView(0.0, 1.0, 0.0, 1.0, width_px=800))
    assert fr._font_px == max(MIN_FONT_PX, round(800 * FONT_FRACTION)) == 16
    assert FrameRenderer(SceneView(0.0, 1.0, 0.0, 1.0, width_px=300))._font_px == MIN_FONT_PX
    img = fr.render([], [], [], [], text_lines=["t = 1 ms"])
    rows = np.nonzero((img[: fr._title_px + 20] < 128).all(axis=2).any(axis=1))[0]
    assert rows.size and rows.max() - rows.min() + 1 >= 11  # 't' and '=' span most of 16 px
