"""Voxel maps of recorded depth images with one or more update methods (what
``scripts/map_depth.py`` runs): :func:`map_depth_files` with a :class:`DepthMapConfig`.

Every ``every``-th image of the sequence (:mod:`agents.maplog.depthlog`), every
``pixel_stride``-th pixel of it in both directions (the camera's intrinsics scaled to match), is
one scan of the voxel update (:func:`ism.update_scan3d`) from the camera's pose, read by the
Kinect's beam model (:func:`ism.kinect_depth`: its depth noise, a pixel without depth a max
reading) with ``max_range_m``. The grid spans the camera's positions and ``max_range_m`` around
them at ``resolution_m``; the prior is the first author's obstacle density at that voxel side
unless given. For each method it writes, into ``out``:

- ``<name>_<method>.npz``: the voxel map (``prob`` (layers, rows, cols), ``resolution_m``, ``origin_m``);
- ``<name>_<method>.png``: its top-down projection (from 1 m below the camera to 0.8 m above it)
  and a slice at the camera's mean height, the camera's path on both
  (:func:`envs.render3d.voxel_views_rgb`);
- ``<name>_<method>.html``: an interactive view (Plotly, the ``html`` extra), and ``.ply``, the
  occupied voxels as points;
- ``summary.json``: the settings and each map's figures, which it also prints.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from agents.common.files import write_atomic, write_text_atomic
from agents.common.progress import progress_bar
from agents.maplog.config import DepthMapConfig
from agents.maplog.depthlog import DepthSequence, read_depth_sequence
from envs.render3d import voxel_views_rgb, write_voxel_html, write_voxel_ply
from ism import DepthCamera, OccupancyGrid3D, kinect_depth, update_scan3d
from ism.camera import body_rotation

__all__ = ["DepthMapConfig", "depth_camera", "map_depth_files", "map_sequence"]


def depth_camera(seq: DepthSequence, pixel_stride: int, max_range_m: float) -> DepthCamera:
    """The Kinect of the sequence's intrinsics, over every ``pixel_stride``-th pixel (pixel ``(u,
    v)`` of the strided image is ``(stride u, stride v)`` of the recorded one)."""
    fx, fy, cx, cy = seq.intrinsics
    s = pixel_stride
    width, height = -(-seq.width // s), -(-seq.height // s)
    beam = kinect_depth(width, height, max_range_m=max_range_m).beam
    return DepthCamera(width, height, fx / s, fy / s, cx / s, cy / s, beam=beam, name="kinect")


def _grid_bounds(
    positions: np.ndarray, reach_m: float, resolution_m: float, max_voxels: int
) -> tuple[tuple[int, int, int], tuple[float, float, float]]:
    """The grid over the camera's positions and ``reach_m`` around them: ``(shape, origin)``."""
    lo = np.floor((positions.min(axis=0) - reach_m) / resolution_m) * resolution_m
    hi = np.ceil((positions.max(axis=0) + reach_m) / resolution_m) * resolution_m
    cols, rows, layers = (int(round(v)) for v in (hi - lo) / resolution_m)
    voxels = layers * rows * cols
    if voxels > max_voxels:
        raise ValueError(
            f"the map would hold {layers} x {rows} x {cols} = {voxels:,} voxels, more than max_voxels "
            f"{max_voxels:,}: raise --resolution-m or lower --max-range-m (or raise --max-voxels)"
        )
    return (layers, rows, cols), (float(lo[0]), float(lo[1]), float(lo[2]))


def map_sequence(
    seq: DepthSequence, config: DepthMapConfig, method: str, frames: range, camera: DepthCamera, bar: Any = None
) -> tuple[OccupancyGrid3D, float]:
    """One method's voxel map of ``frames`` of ``seq``; returns it and the seconds its updates took."""
    positions = seq.poses[list(frames), :3, 3]
    shape, origin = _grid_bounds(positions, config.max_range_m, config.resolution_m, config.max_voxels)
    grid = OccupancyGrid3D(shape, config.resolution_m, origin, prior=config.map_prior)
    s = config.pixel_stride
    directions = np.empty((camera.n_rays, 3))
    seconds = 0.0
    for i in frames:
        depth = seq.depth_m(i)[::s, ::s]
        ranges = camera.depth_to_ranges(depth)
        camera.world_rays(body_rotation(seq.poses[i, :3, :3]), out=directions)
        t0 = time.perf_counter()
        update_scan3d(grid, seq.poses[i, :3, 3], directions, ranges, camera.beam, method)
        seconds += time.perf_counter() - t0
        if bar is not None:
            bar.update(1)
    return grid, seconds


def _band(grid: OccupancyGrid3D, path_xyz: np.ndarray) -> tuple[float, float]:
    """The heights the top-down view projects: from 1 m below the camera's lowest to 0.8 m above
    its highest, inside the grid (a floor and a ceiling beyond would hide what stands between)."""
    half = 0.5 * grid.resolution_m
    lo = max(float(path_xyz[:, 2].min()) - 1.0, grid.origin_m[2] + half)
    hi = min(float(path_xyz[:, 2].max()) + 0.8, grid.extent_m[5] - half)
    return lo, hi


def _save_png(path: Path, rgb: np.ndarray) -> None:
    write_atomic(path, lambda tmp: Image.fromarray(rgb).save(tmp, format="PNG"))


def _save_grid(path: Path, grid: OccupancyGrid3D) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, prob=grid.prob, resolution_m=grid.resolution_m, origin_m=np.asarray(grid.origin_m))

    write_atomic(path, write)


def map_depth_files(config: DepthMapConfig) -> dict[str, Any]:
    """Map the sequence of ``config`` with each of its methods, write the files (the module's
    docstring) and print each map's figures; return the summary."""
    seq = read_depth_sequence(config.path, config.intrinsics, config.depth_scale)
    frames = range(0, len(seq), config.every)
    camera = depth_camera(seq, config.pixel_stride, config.max_range_m)
    beam = camera.beam
    print(
        f"{seq.name}: {len(frames)} of {len(seq)} depth images ({seq.skipped} outside the poses' time span), "
        f"{seq.width} x {seq.height} pixels every {config.pixel_stride}: {camera.width} x {camera.height} rays; "
        f"sensor z_min {beam.z_min_m} m, z_max {beam.z_max_m} m, no-return code {beam.no_return}, prior "
        f"{config.map_prior:.4f}"
    )
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    path_xyz = seq.poses[list(frames), :3, 3]
    summary: dict[str, Any] = {
        "sequence": str(config.path),
        "images": len(frames),
        "skipped": seq.skipped,
        "every": config.every,
        "pixel_stride": config.pixel_stride,
        "intrinsics": list(seq.intrinsics),
        "resolution_m": config.resolution_m,
        "max_range_m": config.max_range_m,
        "prior": config.map_prior,
        "maps": {},
    }
    bar = progress_bar(len(frames) * len(config.methods), "mapping", "image", 0, config.progress)
    try:
        for method in config.methods:
            grid, seconds = map_sequence(seq, config, method, frames, camera, bar)
            if method == config.methods[0]:
                print(f"grid: {grid.shape[0]} x {grid.shape[1]} x {grid.shape[2]} voxels of {grid.resolution_m} m")
            blank = OccupancyGrid3D(grid.shape, grid.resolution_m, grid.origin_m, prior=config.map_prior)
            stem = out / f"{seq.name}_{method}"
            _save_grid(stem.with_suffix(".npz"), grid)
            rgb = voxel_views_rgb(grid, config.map_prior, heights_m=(float(path_xyz[:, 2].mean()),),
                                  band_m=_band(grid, path_xyz), path_xyz=path_xyz)  # fmt: skip
            _save_png(stem.with_suffix(".png"), rgb)
            write_voxel_ply(stem.with_suffix(".ply"), grid)
            try:
                write_voxel_html(stem.with_suffix(".html"), grid, path_xyz=path_xyz, title=f"{seq.name}, {method}")
            except ImportError:
                pass  # the HTML view is the html extra's; the PNG and the PLY are written anyway
            figures = {
                "entropy_change_bits": grid.entropy() - blank.entropy(),
                "voxels_occupied": int((grid.prob > 0.5).sum()),
                "voxels_free": int((grid.prob < 0.5 * config.map_prior).sum()),
                "update_s": seconds,
                "shape": list(grid.shape),
                "origin_m": list(grid.origin_m),
            }
            summary["maps"][method] = figures
    finally:
        bar.close()
    for method, f in summary["maps"].items():
        print(
            f"  {method:<10} entropy change {f['entropy_change_bits']:>12.0f} bits, {f['voxels_occupied']:>9,} voxels "
            f"above 0.5, {f['voxels_free']:>9,} below half the prior, updates {f['update_s']:.2f} s"
        )
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(f"maps in {out}/: <name>_<method>.npz, .png, .ply, .html and summary.json")
    return summary
