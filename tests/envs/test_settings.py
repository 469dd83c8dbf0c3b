"""Settings at the boundary: a misspelt key in any dict setting refused with the allowed keys and a
"did you mean"; map_path for one map file of any kind; a warning for log-odds settings that fill
the map with phantom obstacles."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from envs import EnvConfig, GridMap, load_map, save_image_map, save_ros_map


@pytest.mark.parametrize(
    "settings, names",
    [
        ({"sensor": {"preset": "lidar", "range_m": 5.0}}, ["'range_m' (did you mean 'max_range_m'?)", "'n_rays'"]),
        ({"sim_sensor": {"preset": "kinect", "nrays": 32}}, ["'nrays' (did you mean 'n_rays'?)", "sim_sensor"]),
        ({"ism": "logodds", "ism_options": {"phit": 0.8}}, ["'phit' (did you mean 'p_hit'?)", "'p_miss'"]),
        ({"ism": "exact", "ism_options": {"p_hit": 0.8}}, ["ism='exact'", "allowed: none"]),
        ({"map_kwargs": {"shap": (64, 64)}}, ["'shap' (did you mean 'shape'?)", "'rooms' generator"]),
        ({"map_source": "maze", "map_kwargs": {"corridor": 0.7}}, ["did you mean 'corridor_m'?"]),
        ({"map_dir_kwargs": {"pixel": 0.1}}, ["'pixel' (did you mean 'pixel_m'?)", "'threshold'"]),
        ({"max_step": 10}, ["'max_step' (did you mean 'max_steps'?)"]),
    ],
)
def test_a_misspelt_key_is_refused_with_the_allowed_keys_and_the_closest(settings, names):
    with pytest.raises(TypeError) as err:
        EnvConfig.from_kwargs(**settings)
    for name in names:
        assert name in str(err.value), str(err.value)


def test_map_kwargs_that_apply_to_nothing_are_refused():
    room = GridMap(np.pad(np.zeros((10, 10), bool), 1, constant_values=True), 0.1)
    with pytest.raises(ValueError, match="fixed GridMap"):
        EnvConfig(map_source=room, map_kwargs={"shape": (8, 8)})


def test_map_path_reads_a_ros_file_or_an_image_with_its_scale(tmp_path):
    occupied = np.pad(np.zeros((30, 40), bool), 1, constant_values=True)
    occupied[15, :20] = True
    m = GridMap(occupied, 0.05, (2.0, -1.5), name="office")
    save_ros_map(m, tmp_path / "office.yaml")
    save_image_map(m, tmp_path / "office.png")
    ros = gym.make("exactmap/Explore-v0", map_path=str(tmp_path / "office.yaml")).unwrapped
    assert (ros.resolution_m, ros.origin_m, ros.map_shape) == (0.05, (2.0, -1.5), (32, 42))
    ros.reset(seed=0)
    assert ros.map == load_map(tmp_path / "office.yaml")
    img = gym.make("exactmap/Explore-v0", map_path=tmp_path / "office.png", map_kwargs={"pixel_m": 0.05}).unwrapped
    img.reset(seed=0)
    np.testing.assert_array_equal(img.map.occupied, occupied)  # an image carries no origin: (0, 0)
    assert img.origin_m == (0.0, 0.0) and img.config.map_path == str(tmp_path / "office.png")
    with pytest.raises(ValueError, match="needs its scale: pass pixel_m"):
        EnvConfig(map_path=str(tmp_path / "office.png"))
    with pytest.raises(TypeError, match="unknown option"):
        EnvConfig(map_path=str(tmp_path / "office.yaml"), map_kwargs={"pixel_m": 0.05})
    with pytest.raises(ValueError, match="pass a folder as map_dir"):
        EnvConfig(map_path=str(tmp_path))
    with pytest.raises(ValueError, match="not both"):
        EnvConfig(map_path=str(tmp_path / "office.yaml"), map_dir=str(tmp_path))
    (tmp_path / "notes.txt").write_text("no map")
    with pytest.raises(ValueError, match="a ROS map_server file"):
        EnvConfig(map_path=str(tmp_path / "notes.txt"))
    with pytest.raises(ValueError, match="does not exist"):
        EnvConfig(map_path=str(tmp_path / "missing.yaml"))


def test_logodds_settings_that_leave_phantom_obstacles_warn():
    with pytest.warns(UserWarning, match=r"p_hit=0.9 >= 1 - prior"):
        EnvConfig(ism="logodds", ism_options={"p_hit": 0.9})
    with pytest.warns(UserWarning, match="phantom obstacles"):
        EnvConfig(ism="logodds", ism_options={"p_hit": 0.8}, prior=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        EnvConfig(ism="logodds")  # the defaults: p_hit 0.7 < 1 - 0.1
        EnvConfig(ism="logodds", ism_options={"p_hit": 0.85})
        EnvConfig(ism="exact")
