"""Pictures of the belief: an RGB array (Pillow) and a live window (matplotlib).

A frame reads on its own: a title over each panel, a caption (step, coverage, entropy) and a key
to every colour under them. The belief is drawn on three stops, so that a cell nobody has seen
(at the prior) is never mistaken for a free one: white free, slate unknown, black occupied.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw, ImageFont

if TYPE_CHECKING:  # matplotlib is imported when a window opens
    from matplotlib.image import AxesImage

__all__ = ["HEADER_PX", "MAX_READING", "RETURN", "SPURIOUS", "HumanViewer", "belief_rgb", "classify_rays", "render_rgb"]

#: Ray classes of :func:`classify_rays`.
RETURN, SPURIOUS, MAX_READING = 0, 1, 2

FREE_RGB = (255, 255, 255)
UNKNOWN_RGB = (150, 160, 178)  # slate: far from both white and black, and not a shade of "occupied"
OCCUPIED_RGB = (0, 0, 0)
_HALF_RGB = (72, 72, 84)  # P = 0.5: as likely occupied as not
_RAY_RGB = {RETURN: (30, 120, 255), SPURIOUS: (255, 140, 0), MAX_READING: (0, 170, 190)}  # max: teal, visible on white
_ROBOT_RGB = (220, 30, 30)
_PATH_RGB = (225, 0, 170)
_TEXT_RGB = (20, 20, 20)
_GAP_PX = 4
_FONT_PX = 11
#: Height of the strip of panel titles above the panels, in pixels.
HEADER_PX = _FONT_PX + 6


def default_cell_px(shape: tuple[int, int], target_px: int = 384) -> int:
    """Pixels per cell that make the longer side about ``target_px``."""
    return max(1, target_px // max(shape))


def _logit(p: np.ndarray | float) -> np.ndarray:
    p = np.clip(np.asarray(p, dtype=np.float64), 1e-12, 1.0 - 1e-12)
    return np.log(p) - np.log1p(-p)


def belief_rgb(prob: np.ndarray, prior: float, free_threshold: float) -> np.ndarray:
    """uint8 ``(rows, cols, 3)`` colours of a belief: white at or below ``free_threshold``, slate at
    the ``prior``, dark grey at 0.5 and black from 0.95, interpolated in log-odds between the stops
    (so the colour moves as evidence does, not as the probability's tiny steps near 0)."""
    stops = [(free_threshold, FREE_RGB), (prior, UNKNOWN_RGB)]
    for p, rgb in ((0.5, _HALF_RGB), (0.95, OCCUPIED_RGB)):
        if p > prior:
            stops.append((p, rgb))
    if len(stops) == 2:  # a prior at or above 0.95: occupied is only what lies above it
        stops.append(((1.0 + prior) / 2.0, OCCUPIED_RGB))
    xs = _logit(np.array([p for p, _ in stops]))
    x = _logit(prob)
    out = np.empty((*prob.shape, 3), dtype=np.uint8)
    for ch in range(3):
        out[..., ch] = np.round(np.interp(x, xs, [float(rgb[ch]) for _, rgb in stops]))
    return out


def classify_rays(
    readings_m: np.ndarray, first_hit_m: np.ndarray, is_max: np.ndarray, sigma_m: np.ndarray
) -> np.ndarray:
    """Each ray's class: :data:`MAX_READING` (no return), :data:`RETURN` (a reading within three
    standard deviations of the true first hit) or :data:`SPURIOUS` (any other reading: the beam
    model's random and short readings, which may lie before a wall or beyond it)."""
    near = np.abs(np.nan_to_num(readings_m, nan=np.inf) - first_hit_m) <= 3.0 * sigma_m + 1e-9
    return np.where(is_max, MAX_READING, np.where(near, RETURN, SPURIOUS)).astype(np.int8)


def _font() -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=_FONT_PX)


def _dotted(draw: ImageDraw.ImageDraw, a: tuple[float, float], b: tuple[float, float], fill, step_px: float = 4.0):
    """A dotted segment: the max readings' style, so that "no return" never looks like a hit."""
    n = max(1, int(math.hypot(b[0] - a[0], b[1] - a[1]) / step_px))
    for k in range(0, n, 2):
        t0, t1 = k / n, min(k + 1, n) / n
        draw.line([(a[0] + t0 * (b[0] - a[0]), a[1] + t0 * (b[1] - a[1])),
                   (a[0] + t1 * (b[0] - a[0]), a[1] + t1 * (b[1] - a[1]))], fill=fill, width=1)  # fmt: skip


def _robot(draw: ImageDraw.ImageDraw, cx: float, cy: float, heading: float, r_px: float, px: int) -> None:
    """The disk and a heading arrow that reaches beyond it, so the heading reads at any scale."""
    draw.ellipse([cx - r_px, cy - r_px, cx + r_px, cy + r_px], outline=_ROBOT_RGB, width=max(1, px // 2))
    c, s = math.cos(heading), -math.sin(heading)  # image y points down
    tip = (cx + 1.9 * r_px * c, cy + 1.9 * r_px * s)
    back = 0.5 * r_px
    wing = (-s * back, c * back)
    base = (cx + 0.6 * r_px * c, cy + 0.6 * r_px * s)
    draw.polygon([tip, (base[0] + wing[0], base[1] + wing[1]), (base[0] - wing[0], base[1] - wing[1])], fill=_ROBOT_RGB)


def scale_bar_m(px_per_m: float) -> float:
    """The length of a scale bar: the longest of 0.1, 0.2, 0.5, 1, 2, 5, ... metres that is at most
    100 pixels long (the shortest if none is)."""
    lengths = [k * 10.0**e for e in range(-1, 4) for k in (1.0, 2.0, 5.0)]
    fits = [length for length in lengths if length * px_per_m <= 100.0]
    return fits[-1] if fits else lengths[0]


#: Every colour a frame draws in a fixed colour (the belief's ramp apart): a GIF's palette keeps them.
FRAME_COLOURS: tuple[tuple[int, int, int], ...] = (
    FREE_RGB, UNKNOWN_RGB, OCCUPIED_RGB, _HALF_RGB, *_RAY_RGB.values(), _ROBOT_RGB, _PATH_RGB, _TEXT_RGB,
    (110, 110, 110),
)  # fmt: skip

_RAMP_PX = 96
_RAMP_LO, _RAMP_HI = 0.002, 0.998


def _ramp_x(p: float) -> float:
    """Where probability ``p`` lies on the key's colour ramp, in pixels (a log-odds axis)."""
    lo, hi = float(_logit(_RAMP_LO)), float(_logit(_RAMP_HI))
    return (float(_logit(min(max(p, _RAMP_LO), _RAMP_HI))) - lo) / (hi - lo) * (_RAMP_PX - 1)


def _ramp(img: Image.Image, draw: ImageDraw.ImageDraw, x: int, mid: int, prior: float, free_threshold: float) -> None:
    """The key's colour ramp at ``(x, mid)``: the belief's colours along a log-odds axis, ticks at
    the prior and 0.5."""
    lo, hi = float(_logit(_RAMP_LO)), float(_logit(_RAMP_HI))
    probs = 1.0 / (1.0 + np.exp(-np.linspace(lo, hi, _RAMP_PX)))
    strip = belief_rgb(probs[None, :], prior, free_threshold)
    img.paste(Image.fromarray(np.repeat(strip, 10, axis=0)), (x, mid - 5))
    draw.rectangle([x - 1, mid - 6, x + _RAMP_PX, mid + 5], outline=(110, 110, 110))
    for tick in (prior, 0.5):
        tx = x + _ramp_x(tick)
        draw.line([(tx, mid - 8), (tx, mid - 6)], fill=_ROBOT_RGB, width=2)
        draw.line([(tx, mid + 5), (tx, mid + 7)], fill=_ROBOT_RGB, width=2)


def _legend(
    width: int,
    caption: str | None,
    rays: bool,
    path: bool,
    px_per_m: float | None = None,
    prior: float | None = None,
    free_threshold: float = 0.05,
) -> Image.Image:
    """The strip under the panels: the caption, then a key to every colour (with ``prior``, the
    belief's whole colour ramp, the prior and 0.5 marked) and a scale bar (with ``px_per_m``),
    wrapped to ``width``."""
    font = _font()
    items: list[tuple[str, str, tuple]] = [
        ("cell", "free", FREE_RGB),
        ("cell", "unknown (prior)", UNKNOWN_RGB),
        ("cell", "occupied", OCCUPIED_RGB),
    ]
    if prior is not None:
        items.append(
            ("ramp", f"P(occupied) {_RAMP_LO:g} to {_RAMP_HI:g}, ticks: prior {prior:.3g} and 0.5", OCCUPIED_RGB)
        )
    if rays:
        items += [
            ("line", "return", _RAY_RGB[RETURN]),
            ("line", "spurious reading", _RAY_RGB[SPURIOUS]),
            ("dots", "no return (max range)", _RAY_RGB[MAX_READING]),
        ]
    if path:
        items.append(("line", "path", _PATH_RGB))
    items.append(("robot", "robot, heading", _ROBOT_RGB))
    bar_px = 0
    if px_per_m is not None:
        length = scale_bar_m(px_per_m)
        bar_px = max(1, round(length * px_per_m))
        items.append(("scale", f"{length:g} m", _TEXT_RGB))
    line_h, pad = _FONT_PX + 5, 4
    # Flow layout: items left to right, a new line when the next one would not fit.
    rows: list[list[tuple[int, tuple]]] = [[]]
    x = pad
    for item in items:
        lead = bar_px + 4 if item[0] == "scale" else (_RAMP_PX + 4 if item[0] == "ramp" else 16)
        w = lead + int(font.getlength(item[1])) + 12
        if x + w > width and rows[-1]:
            rows.append([])
            x = pad
        rows[-1].append((x, item))
        x += w
    top = line_h if caption else 0
    img = Image.new("RGB", (width, top + len(rows) * line_h + pad), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    if caption:
        draw.text((pad, 2), caption, fill=_TEXT_RGB, font=font)
    for j, row in enumerate(rows):
        y = top + j * line_h + 2
        for x, (kind, label, rgb) in row:
            mid = y + line_h // 2 - 1
            if kind == "cell":
                draw.rectangle([x, mid - 5, x + 11, mid + 5], fill=rgb, outline=(110, 110, 110))
            elif kind == "line":
                draw.line([(x, mid), (x + 12, mid)], fill=rgb, width=2)
            elif kind == "dots":
                _dotted(draw, (x, mid), (x + 13, mid), rgb, step_px=2.0)
            elif kind == "ramp" and prior is not None:  # the belief's colours from near 0 to near 1
                _ramp(img, draw, x, mid, prior, free_threshold)
                draw.text((x + _RAMP_PX + 4, y), label, fill=_TEXT_RGB, font=font)
                continue
            elif kind == "scale":  # a bar of the labelled length at the panels' scale, with end ticks
                draw.line([(x, mid), (x + bar_px, mid)], fill=rgb, width=2)
                draw.line([(x, mid - 3), (x, mid + 3)], fill=rgb, width=1)
                draw.line([(x + bar_px, mid - 3), (x + bar_px, mid + 3)], fill=rgb, width=1)
                draw.text((x + bar_px + 4, y), label, fill=_TEXT_RGB, font=font)
                continue
            else:
                draw.ellipse([x + 1, mid - 5, x + 11, mid + 5], outline=rgb, width=1)
                draw.polygon([(x + 13, mid), (x + 7, mid - 3), (x + 7, mid + 3)], fill=rgb)
            draw.text((x + 16, y), label, fill=_TEXT_RGB, font=font)
    return img


#: A robot of a team as :func:`render_rgb` draws it: ``(pose, ray_ends_m, ray_kinds, trajectory_m)``.
RobotDrawing = tuple[tuple[float, float, float], "np.ndarray | None", "np.ndarray | None", "np.ndarray | None"]


def render_rgb(
    prob: np.ndarray,
    origin_m: tuple[float, float],
    resolution_m: float,
    pose: tuple[float, float, float],
    radius_m: float,
    ray_ends_m: np.ndarray | None = None,
    ray_kinds: np.ndarray | None = None,
    truth: np.ndarray | None = None,
    cell_px: int | None = None,
    *,
    prior: float = 0.5,
    free_threshold: float = 0.05,
    trajectory_m: np.ndarray | None = None,
    caption: str | None = None,
    teammates: Sequence[RobotDrawing] = (),
) -> np.ndarray:
    """The belief (white free, slate unknown, black occupied), the robot and its heading, its path,
    the last scan's rays, the truth beside it, titles, a caption and a colour key.

    :param prob: belief ``(rows, cols)`` in ``[0, 1]``.
    :param origin_m: world corner of cell ``(0, 0)``.
    :param resolution_m: cell side.
    :param pose: robot ``(x_m, y_m, heading_rad)``.
    :param radius_m: robot radius.
    :param ray_ends_m: ``(n, 2)`` world end points of the last scan's rays (at each reading; at
        ``z_max`` for a max reading), or None.
    :param ray_kinds: ``(n,)`` :data:`RETURN`, :data:`SPURIOUS` or :data:`MAX_READING`
        (:func:`classify_rays`); None: every ray a return.
    :param truth: boolean ground truth to draw beside the belief, or None.
    :param cell_px: pixels per cell (None: :func:`default_cell_px`).
    :param prior: the belief's prior, drawn as "unknown".
    :param free_threshold: the probability below which a cell counts as free (drawn white).
    :param trajectory_m: ``(k, 2)`` world points the robot has been at, oldest first, or None.
    :param caption: a line of text under the panels (e.g. step, coverage, entropy), or None.
    :param teammates: more robots of a team (:mod:`envs.multi`), drawn as the first is: each
        ``(pose, ray_ends_m, ray_kinds, trajectory_m)``.
    :return: uint8 ``(height, width, 3)``.
    """
    rows, cols = prob.shape
    px = default_cell_px(prob.shape) if cell_px is None else cell_px

    def panel(rgb: np.ndarray) -> Image.Image:
        # Row 0 is the lowest y; images put it at the bottom.
        return Image.fromarray(np.repeat(np.repeat(rgb[::-1], px, axis=0), px, axis=1), mode="RGB")

    def to_px(x: float, y: float) -> tuple[float, float]:
        return ((x - origin_m[0]) / resolution_m * px, (rows - (y - origin_m[1]) / resolution_m) * px)

    r_px = max(radius_m / resolution_m * px, 2.5)
    robots = [(pose, ray_ends_m, ray_kinds, trajectory_m), *teammates]
    paths = [
        [to_px(float(a), float(b)) for a, b in trail] if trail is not None and len(trail) > 1 else None
        for _, _, _, trail in robots
    ]

    belief = panel(belief_rgb(prob, prior, free_threshold))
    draw = ImageDraw.Draw(belief)
    for (x, y, _), ends_m, kinds_of, _ in robots:
        if ends_m is None:
            continue
        cx, cy = to_px(x, y)
        kinds = np.full(len(ends_m), RETURN) if kinds_of is None else np.asarray(kinds_of)
        for kind in (MAX_READING, RETURN, SPURIOUS):  # the rare spurious readings on top
            for k in np.flatnonzero(kinds == kind):
                end = to_px(*ends_m[k])
                if kind == MAX_READING:
                    _dotted(draw, (cx, cy), end, _RAY_RGB[kind])
                else:
                    draw.line([(cx, cy), end], fill=_RAY_RGB[kind], width=1)
    panels = [(belief, "belief")]
    if truth is not None:
        panels.append((panel(np.where(truth[..., None], 0, 255).astype(np.uint8).repeat(3, axis=-1)), "ground truth"))
    for img, _ in panels:
        d = ImageDraw.Draw(img)
        for path in paths:
            if path is not None:
                d.line(path, fill=_PATH_RGB, width=2 if px >= 3 else 1, joint="curve")
        for j, ((x, y, heading), *_) in enumerate(robots):
            cx, cy = to_px(x, y)
            _robot(d, cx, cy, heading, r_px, px)
            if teammates:  # a team's robots by number, beside each, kept inside the panel
                tx = min(max(cx + r_px + 1, 0.0), img.width - 8.0)
                ty = min(max(cy - r_px - 10, 0.0), img.height - 12.0)
                d.text((tx, ty), str(j), fill=_ROBOT_RGB, font=_font(), stroke_width=2, stroke_fill=(255, 255, 255))

    font = _font()
    header_h = HEADER_PX
    width = len(panels) * cols * px + (len(panels) - 1) * _GAP_PX
    # The key lists the path whenever one is kept (a frame's size must not change once it grows a second point).
    legend = _legend(width, caption, ray_ends_m is not None, trajectory_m is not None, px / resolution_m, prior,
                     free_threshold)  # fmt: skip
    frame = Image.new("RGB", (width, header_h + rows * px + legend.height), (255, 255, 255))
    dframe = ImageDraw.Draw(frame)
    for j, (img, title) in enumerate(panels):
        left = j * (cols * px + _GAP_PX)
        dframe.text((left + 2, 2), title, fill=_TEXT_RGB, font=font)
        frame.paste(img, (left, header_h))
    frame.paste(legend, (0, header_h + rows * px))
    return np.asarray(frame)


class HumanViewer:
    """A matplotlib window that shows successive frames; non-interactive backends just draw."""

    def __init__(self, title: str = "exactmap") -> None:
        import matplotlib.pyplot as plt

        self._plt = plt
        self.fig, self.ax = plt.subplots()  # a new figure per viewer: a shared name would clash
        if self.fig.canvas.manager is not None:
            self.fig.canvas.manager.set_window_title(title)
        self.ax.set_axis_off()
        self.image: AxesImage | None = None

    def show(self, frame: np.ndarray, fps: float) -> None:
        """Draw ``frame`` and let the window's event loop run for one frame period."""
        shown = None if self.image is None else self.image.get_array()
        if self.image is None or shown is None or shown.shape != frame.shape:
            self.ax.clear()
            self.ax.set_axis_off()
            self.image = self.ax.imshow(frame)
        else:
            self.image.set_data(frame)
        self.fig.canvas.draw_idle()
        if self._plt.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo", "template"):
            self._plt.pause(1.0 / fps)

    def close(self) -> None:
        """Close the window."""
        self._plt.close(self.fig)
