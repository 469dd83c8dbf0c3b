"""Hostile map files are refused with a clear ValueError: decompression bombs, truncated and
mislabelled images, maps above the cell limit, ROS YAML with Python tags or of absurd size, and
saved grids holding pickled objects."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import ism
from envs import GridMap
from envs.loaders import MAX_IMAGE_PIXELS, MAX_YAML_BYTES, MapFolder, load_image_map, load_ros_map, save_image_map
from envs.maps import MAX_MAP_CELLS


def png_claiming(path: Path, width: int, height: int) -> Path:
    """A PNG of a few dozen bytes whose header claims ``width x height`` 1-bit pixels."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    body = chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)
    return path


def small_map(path: Path) -> Path:
    occ = np.zeros((20, 30), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    return save_image_map(GridMap(occ, 0.05), path)


@pytest.mark.parametrize("size", [(100_000, 100_000), (9000, 9000)])  # Pillow's own bomb error; just over our limit
def test_a_decompression_bomb_is_refused_from_its_header(tmp_path, size):
    bomb = png_claiming(tmp_path / "bomb.png", *size)
    assert bomb.stat().st_size < 200 and size[0] * size[1] > MAX_IMAGE_PIXELS
    with pytest.raises(ValueError, match="pixels|decompression bomb") as err:
        load_image_map(bomb, pixel_m=0.05)
    assert str(bomb) in str(err.value)
    with pytest.raises(ValueError, match="bomb.png"):
        MapFolder(tmp_path)  # the folder reads headers only, and refuses it there


def test_a_truncated_image_is_refused(tmp_path):
    good = small_map(tmp_path / "good.png")
    data = good.read_bytes()
    cut = tmp_path / "cut.png"
    cut.write_bytes(data[: len(data) // 2])
    load_image_map(good, pixel_m=0.05)
    with pytest.raises(ValueError, match="cannot read map image .*cut.png"):
        load_image_map(cut, pixel_m=0.05)


def test_mislabelled_files_are_refused(tmp_path):
    jpeg = tmp_path / "map.png"
    Image.fromarray(np.full((20, 20), 255, dtype=np.uint8)).save(jpeg, format="JPEG")
    with pytest.raises(ValueError, match=r"named \.png but holds JPEG"):
        load_image_map(jpeg, pixel_m=0.05)
    text = tmp_path / "notes.pgm"
    text.write_text("P2 this is not really an image\n")
    with pytest.raises(ValueError, match="cannot read map image"):
        load_image_map(text, pixel_m=0.05)
    with pytest.raises(ValueError, match="map.png"):
        MapFolder(tmp_path)


def test_maps_above_the_cell_limit_are_refused_before_they_are_allocated(tmp_path):
    with pytest.raises(ValueError, match="MAX_MAP_CELLS"):
        GridMap(np.zeros((4097, 4096), dtype=bool), 0.1)
    GridMap(np.zeros((64, 64), dtype=bool), 0.1)
    # A small image resampled to tiny cells would make 1.2e9 cells: refused before resampling.
    image = small_map(tmp_path / "small.png")
    with pytest.raises(ValueError, match=r"MAX_MAP_CELLS.*") as err:
        load_image_map(image, pixel_m=0.05, resolution_m=0.05 / 1200)
    assert f"{MAX_MAP_CELLS}" in str(err.value)
    with pytest.raises(ValueError, match="map_dir"):
        MapFolder(tmp_path, pixel_m=0.05, resolution_m=0.05 / 1200)


def ros_yaml(tmp_path: Path, extra: str) -> Path:
    small_map(tmp_path / "map.pgm")
    path = tmp_path / "map.yaml"
    path.write_text(f"image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n{extra}")
    return path


@pytest.mark.parametrize(
    "tag",
    [
        "!!python/object/apply:os.system ['touch {marker}']",
        "!!python/object/new:subprocess.Popen [['touch', '{marker}']]",
        "!!python/name:os.system",
    ],
)
def test_ros_yaml_tags_that_build_python_objects_are_refused(tmp_path, tag):
    marker = tmp_path / "pwned"
    path = ros_yaml(tmp_path, f"negate: {tag.format(marker=marker)}\n")
    with pytest.raises(ValueError, match="cannot read ROS map file") as refused:
        load_ros_map(path)
    assert not marker.exists()  # nothing ran
    message = str(refused.value)  # one line, where it is, and no snippet with a caret under it
    assert "\n" not in message and "at line " in message and "^" not in message, message
    assert load_ros_map(ros_yaml(tmp_path, "negate: 0\n")).shape == (20, 30)


def test_an_oversized_ros_yaml_is_refused_unread(tmp_path):
    path = ros_yaml(tmp_path, "# " + "x" * MAX_YAML_BYTES + "\n")
    with pytest.raises(ValueError, match="more than the .* a map YAML may have"):
        load_ros_map(path)


def test_saved_grids_hold_no_pickles(tmp_path):
    grid = ism.OccupancyGrid((4, 5), 0.1, prior=0.2)
    path = grid.save(tmp_path / "g.npz")
    assert ism.OccupancyGrid.load(path) == grid
    evil = tmp_path / "evil.npz"
    np.savez(evil, prob=np.array([object()], dtype=object), format_version=2)
    with pytest.raises(ValueError, match="evil.npz"):
        ism.OccupancyGrid.load(evil)
