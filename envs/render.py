"""Pictures of the belief: an RGB array (Pillow) and a live window (matplotlib)."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

__all__ = ["HumanViewer", "render_rgb"]

_RAY_RGB = (70, 150, 255)
_MAX_RAY_RGB = (200, 220, 250)  # no return: drawn to full range, faint, so it is not taken for a hit
_ROBOT_RGB = (220, 40, 40)
_GAP_PX = 4


def default_cell_px(shape: tuple[int, int], target_px: int = 384) -> int:
    """Pixels per cell that make the longer side about ``target_px``."""
    return max(1, target_px // max(shape))


def _panel(grey: np.ndarray, cell_px: int) -> Image.Image:
    # Row 0 is the lowest y; images put it at the bottom.
    img = np.repeat(np.repeat(grey[::-1], cell_px, axis=0), cell_px, axis=1)
    return Image.fromarray(np.stack([img] * 3, axis=-1), mode="RGB")


def render_rgb(
    prob: np.ndarray,
    origin_m: tuple[float, float],
    resolution_m: float,
    pose: tuple[float, float, float],
    radius_m: float,
    ray_ends_m: np.ndarray | None = None,
    ray_returned: np.ndarray | None = None,
    truth: np.ndarray | None = None,
    cell_px: int | None = None,
) -> np.ndarray:
    """The belief in grey (white free, black occupied), the robot, the last scan's rays, and the truth beside it.

    :param prob: belief ``(rows, cols)`` in ``[0, 1]``.
    :param origin_m: world corner of cell ``(0, 0)``.
    :param resolution_m: cell side.
    :param pose: robot ``(x_m, y_m, heading_rad)``.
    :param radius_m: robot radius.
    :param ray_ends_m: ``(n, 2)`` world end points of the last scan's rays, or None.
    :param ray_returned: ``(n,)`` bool, False for a max reading (drawn faint, to full range).
    :param truth: boolean ground truth to draw beside the belief, or None.
    :param cell_px: pixels per cell (None: :func:`default_cell_px`).
    :return: uint8 ``(height, width, 3)``.
    """
    rows, cols = prob.shape
    px = default_cell_px(prob.shape) if cell_px is None else cell_px
    belief = _panel(np.round(255.0 * (1.0 - prob)).astype(np.uint8), px)

    def to_px(x: float, y: float) -> tuple[float, float]:
        return ((x - origin_m[0]) / resolution_m * px, (rows - (y - origin_m[1]) / resolution_m) * px)

    draw = ImageDraw.Draw(belief)
    x, y, heading = pose
    cx, cy = to_px(x, y)
    if ray_ends_m is not None:
        returned = np.ones(len(ray_ends_m), bool) if ray_returned is None else ray_returned
        order = np.argsort(returned, kind="stable")  # faint max readings first, returns on top
        for k in order:
            colour = _RAY_RGB if returned[k] else _MAX_RAY_RGB
            draw.line([(cx, cy), to_px(*ray_ends_m[k])], fill=colour, width=1)
    r_px = max(radius_m / resolution_m * px, 2.0)
    draw.ellipse([cx - r_px, cy - r_px, cx + r_px, cy + r_px], outline=_ROBOT_RGB, width=max(1, px // 2))
    draw.line([(cx, cy), (cx + r_px * math.cos(heading), cy - r_px * math.sin(heading))], fill=_ROBOT_RGB, width=2)
    if truth is None:
        return np.asarray(belief)
    both = Image.new("RGB", (2 * cols * px + _GAP_PX, rows * px), (255, 255, 255))
    both.paste(belief, (0, 0))
    both.paste(_panel(np.where(truth, 0, 255).astype(np.uint8), px), (cols * px + _GAP_PX, 0))
    return np.asarray(both)


class HumanViewer:
    """A matplotlib window that shows successive frames; non-interactive backends just draw."""

    def __init__(self, title: str = "exactmap") -> None:
        import matplotlib.pyplot as plt

        self._plt = plt
        self.fig, self.ax = plt.subplots()  # a new figure per viewer: a shared name would clash
        if self.fig.canvas.manager is not None:
            self.fig.canvas.manager.set_window_title(title)
        self.ax.set_axis_off()
        self.image = None

    def show(self, frame: np.ndarray, fps: float) -> None:
        """Draw ``frame`` and let the window's event loop run for one frame period."""
        if self.image is None or self.image.get_array().shape != frame.shape:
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
