"""Pictures of a voxel map: slices and a top-down projection as one image, an interactive HTML
view, and the occupied voxels as a point cloud.

- :func:`voxel_views_rgb`: horizontal slices at chosen heights and a top-down projection (the
  most occupied seen voxel of each column within a band of heights, :func:`top_down`), in the
  2-D frames' colours
  (:func:`envs.render.belief_rgb`: white free, slate at the prior, black occupied), each panel
  titled with its height, with a 1 m scale bar, and the path if one is given.
- :func:`write_voxel_html`: a self-contained HTML file (Plotly, its JavaScript inlined: it opens
  offline) with the voxels believed occupied as markers coloured by probability, the unknown
  voxels left out, the path as a line.
- :func:`write_voxel_ply`: the voxels believed occupied as an ASCII PLY point cloud with their
  probability, for other tools (CloudCompare, MeshLab, Open3D).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from envs.render import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB, belief_rgb, default_cell_px
from ism import OccupancyGrid3D
from ism._checks import check_finite_scalar, check_fraction
from ism.files import write_atomic, write_text_atomic
from ism.grid3d import check_voxel_grid

__all__ = ["top_down", "voxel_views_rgb", "write_voxel_html", "write_voxel_ply"]

_TEXT_RGB = (20, 20, 20)
_PATH_RGB = (225, 0, 170)
_GAP_PX = 6
_HEADER_PX = 16


def _layer(grid: OccupancyGrid3D, z_m: float, name: str) -> int:
    layer = int(np.floor((check_finite_scalar(z_m, name) - grid.origin_m[2]) / grid.resolution_m))
    if not 0 <= layer < grid.shape[0]:
        raise ValueError(f"{name} must lie within the grid's heights {grid.extent_m[4:]}, got {z_m}")
    return layer


def top_down(prob: np.ndarray, prior: float) -> np.ndarray:
    """Each column's most occupied voxel among those some scan has moved off the prior; the
    prior where none has (a column is unknown only where nothing in it was seen)."""
    seen = np.abs(prob - prior) > 1e-6 * max(prior, 1e-12)
    best = np.where(seen, prob, -1.0).max(axis=0)
    return np.where(best >= 0.0, best, prior)


def voxel_views_rgb(
    grid: OccupancyGrid3D,
    prior: float,
    heights_m: tuple[float, ...] | list[float] = (),
    band_m: tuple[float, float] | None = None,
    path_xyz: np.ndarray | None = None,
    cell_px: int | None = None,
) -> np.ndarray:
    """One uint8 RGB image: the top-down projection, then a slice at each of ``heights_m``.

    :param grid: the voxel map.
    :param prior: the map's prior (drawn slate: never seen).
    :param heights_m: the heights of the slices, in metres.
    :param band_m: the heights the projection takes the most occupied voxel of (None: every layer
        but the lowest and the highest, which hold a floor and a ceiling in the generated worlds).
    :param path_xyz: ``(k, 3)`` world points of a path, drawn on every panel with a ring where it
        ends (the robot), or None.
    :param cell_px: pixels per voxel side (None: about 320 pixels across a panel).
    """
    grid = check_voxel_grid(grid)
    prior = check_fraction(prior, "prior", open_low=True, open_high=True)
    layers, rows, cols = grid.shape
    if band_m is None:
        lo, hi = (1, layers - 1) if layers > 2 else (0, layers)
    else:
        lo, hi = _layer(grid, band_m[0], "band_m[0]"), _layer(grid, band_m[1], "band_m[1]") + 1
        if not lo < hi:
            raise ValueError(f"band_m must be (low, high) with low < high, got {band_m!r}")
    res = grid.resolution_m
    panels = [(f"top-down: the most occupied seen voxel, z {grid.origin_m[2] + lo * res:.2f}-"
               f"{grid.origin_m[2] + hi * res:.2f} m", top_down(grid.prob[lo:hi], prior))]  # fmt: skip
    for z in heights_m:
        panels.append((f"slice z = {float(z):.2f} m", grid.prob[_layer(grid, z, "heights_m")]))
    px = cell_px if cell_px is not None else max(1, default_cell_px((rows, cols), 320))
    width, height = cols * px, rows * px
    canvas = Image.new("RGB", (len(panels) * width + (len(panels) - 1) * _GAP_PX, height + 3 * _HEADER_PX), "white")
    draw = ImageDraw.Draw(canvas)
    free = min(prior / 2.0, 0.05)
    path = None if path_xyz is None else np.asarray(path_xyz, dtype=np.float64).reshape(-1, 3)
    for i, (title, values) in enumerate(panels):
        x0 = i * (width + _GAP_PX)
        rgb = belief_rgb(values, prior, free)[::-1]  # row 0 (low y) at the bottom
        canvas.paste(Image.fromarray(rgb).resize((width, height), Image.Resampling.NEAREST), (x0, _HEADER_PX))
        draw.text((x0 + 2, 2), title, fill=_TEXT_RGB)
        if path is not None and len(path):
            ox, oy = grid.origin_m[:2]
            pts = [(x0 + (x - ox) / res * px, _HEADER_PX + height - (y - oy) / res * px) for x, y, _ in path]
            if len(pts) > 1:
                draw.line(pts, fill=_PATH_RGB, width=2)
            (ex, ey), dot = pts[-1], max(3, px)  # where the path ends: the robot now
            draw.ellipse([ex - dot, ey - dot, ex + dot, ey + dot], outline=_PATH_RGB, width=2)
        bar = round(1.0 / res * px)  # a 1 m scale bar under the panel
        if bar <= width:
            y = _HEADER_PX + height + _HEADER_PX // 2
            draw.line([(x0, y), (x0 + bar, y)], fill=_TEXT_RGB, width=2)
            draw.text((x0 + bar + 4, y - 6), "1 m", fill=_TEXT_RGB)
    key: list[tuple[tuple[int, int, int], str]] = [
        (FREE_RGB, "free"),
        (UNKNOWN_RGB, f"unknown (prior {prior:.3g})"),
        (OCCUPIED_RGB, "occupied"),
    ]
    if path is not None:
        key.append((_PATH_RGB, "path"))
    kx, key_y = 2, 2 * _HEADER_PX + height + 3
    for colour, label in key:  # the key's own row, under the scale bars
        draw.rectangle([kx, key_y, kx + 9, key_y + 9], fill=colour, outline=(128, 128, 128))
        draw.text((kx + 13, key_y - 1), label, fill=_TEXT_RGB)
        kx += 13 + int(draw.textlength(label)) + 14
    return np.asarray(canvas)


def _occupied_points(grid: OccupancyGrid3D, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    layer, row, col = np.nonzero(grid.prob > threshold)
    x, y, z = grid.voxel_to_world(layer, row, col)
    return np.stack([x, y, z], axis=1), grid.prob[layer, row, col]


def write_voxel_html(
    path: str | os.PathLike,
    grid: OccupancyGrid3D,
    threshold: float = 0.5,
    path_xyz: np.ndarray | None = None,
    title: str = "voxel map",
    max_voxels: int = 200_000,
) -> Path:
    """Write an interactive, self-contained HTML view of ``grid`` (the module's docstring),
    atomically: the voxels above ``threshold`` (at most ``max_voxels``, the most likely kept),
    coloured by probability; drag to turn, scroll to zoom. Needs ``plotly``
    (``pip install -e ".[html]"``)."""
    try:
        import plotly.graph_objects as go  # deferred: only this view needs it
    except ImportError as err:  # pragma: no cover - the test extra installs it
        raise ImportError("write_voxel_html needs plotly: pip install -e '.[html]'") from err

    grid = check_voxel_grid(grid)
    threshold = check_fraction(threshold, "threshold", open_low=True, open_high=True)
    points, probs = _occupied_points(grid, threshold)
    if len(probs) > max_voxels:
        keep = np.argsort(probs)[::-1][:max_voxels]
        points, probs = points[keep], probs[keep]
    res = grid.resolution_m
    data = [
        go.Scatter3d(
            x=points[:, 0], y=points[:, 1], z=points[:, 2], mode="markers", name=f"P(occupied) > {threshold:g}",
            marker={"size": 3, "symbol": "square", "color": probs, "colorscale": "Greys", "cmin": threshold,
                    "cmax": 1.0, "colorbar": {"title": "P(occupied)"}},
            hovertemplate="x %{x:.2f} m<br>y %{y:.2f} m<br>z %{z:.2f} m<br>P %{marker.color:.3f}<extra></extra>",
        )
    ]  # fmt: skip
    if path_xyz is not None:
        trail = np.asarray(path_xyz, dtype=np.float64).reshape(-1, 3)
        data.append(go.Scatter3d(x=trail[:, 0], y=trail[:, 1], z=trail[:, 2], mode="lines", name="path",
                                 line={"color": "rgb(225, 0, 170)", "width": 5}))  # fmt: skip
    x0, x1, y0, y1, z0, z1 = grid.extent_m
    fig = go.Figure(data)
    fig.update_layout(
        title=f"{title}: {len(probs):,} voxels of {res} m above P = {threshold:g} (unknown and free left out)",
        scene={"xaxis": {"title": "x (m)", "range": [x0, x1]}, "yaxis": {"title": "y (m)", "range": [y0, y1]},
               "zaxis": {"title": "z (m)", "range": [z0, z1]}, "aspectmode": "data"},
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        legend={"x": 0.01, "y": 0.98, "xanchor": "left", "yanchor": "top"},  # clear of the colour bar
    )  # fmt: skip
    return write_atomic(Path(path), lambda tmp: fig.write_html(tmp, include_plotlyjs=True, full_html=True))


def write_voxel_ply(path: str | os.PathLike, grid: OccupancyGrid3D, threshold: float = 0.5) -> Path:
    """Write the voxel centres above ``threshold`` as an ASCII PLY point cloud with a float
    ``probability`` per point, atomically."""
    grid = check_voxel_grid(grid)
    threshold = check_fraction(threshold, "threshold", open_low=True, open_high=True)
    points, probs = _occupied_points(grid, threshold)
    header = [
        "ply",
        "format ascii 1.0",
        f"comment exactmap voxel map, {grid.resolution_m} m voxels above P = {threshold:g}",
        f"element vertex {len(probs)}",
        "property float x",
        "property float y",
        "property float z",
        "property float probability",
        "end_header",
    ]
    rows = [f"{x:.6f} {y:.6f} {z:.6f} {p:.6f}" for (x, y, z), p in zip(points, probs, strict=True)]
    return write_text_atomic(Path(path), "\n".join(header + rows) + "\n")
