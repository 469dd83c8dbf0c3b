"""Pictures of a voxel map: the slices and the projection are the belief's colours, the PLY holds
the voxels above the threshold at their centres, the HTML is self-contained and renders."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from envs.render import belief_rgb
from envs.render3d import top_down, voxel_views_rgb, write_voxel_html, write_voxel_ply
from ism import OccupancyGrid3D


def a_map() -> OccupancyGrid3D:
    rng = np.random.default_rng(0)
    grid = OccupancyGrid3D((6, 8, 10), 0.1, (1.0, -0.5, 0.0), prior=0.2)
    grid.prob[2:4] = rng.uniform(0.01, 0.99, (2, 8, 10))
    return grid


def test_the_panels_are_the_beliefs_colours_top_down_then_each_slice():
    grid = a_map()
    img = voxel_views_rgb(grid, 0.2, heights_m=(0.25,), cell_px=3)
    assert img.dtype == np.uint8 and img.shape == (3 * 16 + 8 * 3, 2 * 10 * 3 + 6, 3)
    top = img[16 : 16 + 24 : 3, 0:30:3]  # one pixel per voxel, row 0 of the map at the bottom
    np.testing.assert_array_equal(top[::-1], belief_rgb(top_down(grid.prob[1:5], 0.2), 0.2, 0.05))
    # The projection: the most occupied seen voxel of each column, the prior where none was seen.
    column = np.array([[[0.2]], [[0.01]], [[0.2]]])
    assert top_down(column, 0.2)[0, 0] == 0.01 and top_down(np.full((3, 1, 1), 0.2), 0.2)[0, 0] == 0.2
    cut = img[16 : 16 + 24 : 3, 36:66:3]
    np.testing.assert_array_equal(cut[::-1], belief_rgb(grid.prob[2], 0.2, 0.05))
    with pytest.raises(ValueError, match="heights_m"):
        voxel_views_rgb(grid, 0.2, heights_m=(5.0,))
    with pytest.raises(ValueError, match="band_m"):
        voxel_views_rgb(grid, 0.2, band_m=(0.4, 0.1))
    with pytest.raises(TypeError, match="OccupancyGrid3D"):
        voxel_views_rgb(grid.prob, 0.2)


def test_the_point_cloud_is_every_voxel_above_the_threshold_at_its_centre(tmp_path):
    grid = a_map()
    path = write_voxel_ply(tmp_path / "map.ply", grid, threshold=0.6)
    lines = path.read_text().splitlines()
    count = int(next(line for line in lines if line.startswith("element vertex")).split()[-1])
    body = np.array([[float(v) for v in line.split()] for line in lines[lines.index("end_header") + 1 :]])
    layer, row, col = np.nonzero(grid.prob > 0.6)
    assert count == len(layer) == len(body) > 0
    x, y, z = grid.voxel_to_world(layer, row, col)
    np.testing.assert_allclose(body[:, :3], np.stack([x, y, z], axis=1), atol=1e-6)
    np.testing.assert_allclose(body[:, 3], grid.prob[layer, row, col], atol=1e-6)


def test_the_html_view_is_self_contained_and_keeps_the_most_likely_voxels(tmp_path):
    grid = a_map()
    path = write_voxel_html(tmp_path / "map.html", grid, threshold=0.5, path_xyz=np.zeros((3, 3)), max_voxels=20)
    text = path.read_text()
    assert "<script src=" not in text and len(text) > 1_000_000  # plotly.js inlined: no fetch at view time
    assert "20 voxels of 0.1 m above P = 0.5" in text and '"name":"path"' in text


@pytest.mark.skipif(shutil.which("chromium") is None, reason="headless Chromium is not installed")
def test_the_html_view_renders_a_picture_in_a_browser(tmp_path):
    path = write_voxel_html(tmp_path / "map.html", a_map())
    shot = tmp_path / "shot.png"
    subprocess.run(
        ["chromium", "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--window-size=900,700", "--virtual-time-budget=8000", f"--screenshot={shot}", path.as_uri()],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    rgb = np.asarray(Image.open(shot).convert("RGB"), dtype=int)
    # The 3-D scene's own background (Plotly's #E5ECF6) and the dark voxels drawn on it: a page that
    # could not draw (no WebGL: a grey page with a notice) has neither.
    scene = (np.abs(rgb - np.array([229, 236, 246])).sum(axis=-1) < 6).mean()
    voxels = (rgb.sum(axis=-1) < 150).mean()
    assert scene > 0.05 and voxels > 0.002
