"""Image, ROS map_server and folder loaders: round trips, markers, resampling, the DungeonMaps."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from PIL import Image

from envs.generators import rooms_map
from envs.loaders import MapFolder, load_image_map, load_ros_map, save_image_map, save_ros_map
from envs.maps import GridMap


@pytest.fixture
def grid_map() -> GridMap:
    return rooms_map(np.random.default_rng(7), shape=(40, 56), resolution_m=0.1)


@pytest.mark.parametrize("suffix", [".png", ".pgm"])
def test_image_round_trip(grid_map, tmp_path, suffix):
    path = save_image_map(grid_map, tmp_path / f"m{suffix}")
    back = load_image_map(path, pixel_m=0.1, marker_rgb=None)
    assert back == grid_map and back.name == "m"


def test_ros_round_trip(grid_map, tmp_path):
    shifted = GridMap(grid_map.occupied, 0.1, origin_m=(-2.0, 3.5))
    path = save_ros_map(shifted, tmp_path / "office.yaml")
    assert (tmp_path / "office.pgm").exists()
    back = load_ros_map(path)
    assert back == shifted


def test_ros_thresholds_negate_and_unknown(tmp_path):
    # Row 0 of the image is the top of the map: values 0 (occupied), 205 (unknown), 254 (free).
    Image.fromarray(np.array([[0, 205, 254]], dtype=np.uint8), mode="L").save(tmp_path / "t.pgm")
    meta = {
        "image": "t.pgm",
        "resolution": 0.05,
        "origin": [1.0, 2.0, 0.0],
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(meta))
    m = load_ros_map(tmp_path / "t.yaml")
    assert m.occupied.tolist() == [[True, True, False]] and m.origin_m == (1.0, 2.0) and m.resolution_m == 0.05
    assert load_ros_map(tmp_path / "t.yaml", unknown_is_obstacle=False).occupied.tolist() == [[True, False, False]]
    (tmp_path / "t.yaml").write_text(yaml.safe_dump({**meta, "negate": 1}))
    # Negated, a pixel's occupancy is v / 255: 0 is free, 205 and 254 are occupied.
    assert load_ros_map(tmp_path / "t.yaml").occupied.tolist() == [[False, True, True]]


def test_ros_files_with_errors_are_rejected(tmp_path):
    (tmp_path / "a.yaml").write_text("image: x.pgm\nresolution: 0.05\n")
    with pytest.raises(ValueError, match="origin"):
        load_ros_map(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0.5]\n")
    with pytest.raises(ValueError, match="yaw"):
        load_ros_map(tmp_path / "b.yaml")
    (tmp_path / "c.yaml").write_text("image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: raw\n")
    with pytest.raises(ValueError, match="mode"):
        load_ros_map(tmp_path / "c.yaml")


def test_image_rows_are_flipped_so_the_top_row_is_the_largest_y(tmp_path):
    img = np.full((4, 5), 255, dtype=np.uint8)
    img[0, 1] = 0  # top row of the picture
    Image.fromarray(img, mode="L").save(tmp_path / "f.png")
    m = load_image_map(tmp_path / "f.png", pixel_m=0.5, marker_rgb=None)
    assert m.occupied[3, 1] and m.occupied.sum() == 1


def test_a_marker_gives_the_start_and_is_free(tmp_path):
    rgb = np.full((20, 30, 3), 255, dtype=np.uint8)
    rgb[[0, -1]], rgb[:, [0, -1]] = 0, 0
    rgb[4:8, 20:24] = (255, 216, 0)
    Image.fromarray(rgb).save(tmp_path / "s.png")
    m = load_image_map(tmp_path / "s.png", pixel_m=0.1)
    x, y = m.start_pose  # a marker gives a place; the env draws the heading
    assert x == pytest.approx(2.2) and y == pytest.approx((20 - 6) * 0.1)
    assert not m.occupied[14, 22]


def test_resampling_keeps_one_pixel_walls(tmp_path):
    img = np.full((40, 40), 255, dtype=np.uint8)
    img[:, 17] = 0
    Image.fromarray(img, mode="L").save(tmp_path / "w.png")
    m = load_image_map(tmp_path / "w.png", pixel_m=0.05, resolution_m=0.15, marker_rgb=None)
    # 2 m of image in cells of exactly 0.15 m: 14 cells, the last one padded with obstacle.
    assert m.shape == (14, 14) and m.occupied[-1].all() and m.occupied[:, -1].all()
    assert m.occupied[:13, :13].any(axis=1).all()  # every row still has its wall cell
    assert m.occupied[:13, 5].all() and not m.occupied[:13, 7].any()  # x = 0.85-0.90 m lies in cell 5


def test_unreadable_images_and_bad_arguments(tmp_path):
    (tmp_path / "x.png").write_text("not an image")
    with pytest.raises(ValueError, match="cannot read map image"):
        load_image_map(tmp_path / "x.png", pixel_m=0.1)
    with pytest.raises(ValueError, match="threshold"):
        load_image_map(tmp_path / "x.png", pixel_m=0.1, threshold=0)
    with pytest.raises(ValueError, match="holds no image"):
        MapFolder(tmp_path / "..", pixel_m=0.1) if False else MapFolder(
            tmp_path.joinpath("empty").mkdir() or tmp_path / "empty"
        )
    with pytest.raises(ValueError, match="folder"):
        MapFolder(tmp_path / "missing")


def test_a_folder_pads_its_maps_to_one_shape(tmp_path, grid_map):
    save_image_map(grid_map, tmp_path / "2.png")
    small = GridMap(np.pad(np.zeros((10, 12), bool), 1, constant_values=True), 0.1)
    save_image_map(small, tmp_path / "10.png")
    folder = MapFolder(tmp_path, pixel_m=0.1, resolution_m=0.1, marker_rgb=None)
    assert [f.name for f in folder.files] == ["2.png", "10.png"]  # natural order
    assert folder.shape == (40, 56) and folder[0] == grid_map and folder[1].shape == (40, 56)
    with pytest.raises(IndexError):
        folder[2]


def test_the_dungeon_maps_load(dungeon_dir):
    folder = MapFolder(dungeon_dir, pixel_m=0.05, resolution_m=0.1, threshold=160.0)
    assert len(folder) == 100 and folder.shape == (240, 320)
    for i in (0, 37, 99):
        m = folder[i]
        assert m.start_pose is not None and 0.15 < (~m.occupied).mean() < 0.5


def test_sixteen_bit_and_colour_images_read_their_grey_levels(tmp_path):
    wide = np.array([[0, 30000], [65535, 40000]], dtype=np.uint16)  # 30000 is grey 117, 40000 is 156
    Image.fromarray(wide).save(tmp_path / "w16.png")  # mode I;16
    m = load_image_map(tmp_path / "w16.png", pixel_m=0.1, marker_rgb=None)
    assert m.occupied[::-1].tolist() == [[True, True], [False, False]]  # clipping to 8 bits would free 30000
    rgb = np.zeros((1, 3, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 0, 0)  # mean 85: occupancy 0.67, occupied; luma would say 76
    rgb[0, 1] = (0, 0, 255)  # mean 85 as well; luma 29
    rgb[0, 2] = (255, 255, 200)  # mean 237: free
    Image.fromarray(rgb).save(tmp_path / "c.png")
    meta = {"image": "c.png", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "free_thresh": 0.2, "occupied_thresh": 0.6}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(meta))
    assert load_ros_map(tmp_path / "c.yaml").occupied.tolist() == [[True, True, False]]


def test_a_ros_map_whose_image_is_missing_is_a_value_error(tmp_path):
    (tmp_path / "m.yaml").write_text("image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(ValueError, match="cannot read map image"):
        load_ros_map(tmp_path / "m.yaml")
