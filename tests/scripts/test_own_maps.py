"""A user's own maps through scripts/evaluate.py and scripts/train.py: every format the loaders read,
a folder of ROS YAML files read through its YAML, and a GridMap setting recorded and resumed."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from agents.evaluation.runner import evaluate, read_episodes
from envs import GridMap, save_image_map, save_ros_map

QUIET = ["--no-progress", "--env-kwargs", '{"max_steps": 8}']


def room(name: str = "room", door_row: int = 20) -> GridMap:
    """A 2.4 m square room of 5 cm cells with an inner wall and a door, its corner at (-1, -2)."""
    occupied = np.zeros((48, 48), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    occupied[door_row, :30] = True
    return GridMap(occupied, 0.05, (-1.0, -2.0), name=name)


@pytest.fixture
def maps(tmp_path) -> dict[str, Path]:
    """One of each: a ROS YAML file, an image, a folder of images, a folder of ROS YAML files."""
    ros_dir, img_dir = tmp_path / "ros_maps", tmp_path / "images"
    ros_dir.mkdir()
    img_dir.mkdir()
    save_ros_map(room(), tmp_path / "room.yaml")
    save_image_map(room(), tmp_path / "plan.png")
    for k in (1, 2):
        save_ros_map(room(f"floor{k}", 16 + 8 * k), ros_dir / f"floor{k}.yaml")
        save_image_map(room(f"plan{k}", 16 + 8 * k), img_dir / f"plan{k}.png")
    return {"ros": tmp_path / "room.yaml", "image": tmp_path / "plan.png", "image_dir": img_dir, "ros_dir": ros_dir}


#: Format -> the flags that point a script at it, and the loader the run must name.
FORMATS = {
    "ros": (lambda m: ["--map", str(m["ros"])], "ROS map_server file"),
    "image": (lambda m: ["--map", str(m["image"]), "--pixel-m", "0.05"], "map image (pixel_m=0.05)"),
    "image_dir": (lambda m: ["--map-dir", str(m["image_dir"]), "--pixel-m", "0.05"], "2 map image(s)"),
    "ros_dir": (lambda m: ["--map-dir", str(m["ros_dir"])], "2 ROS map_server file(s)"),
}


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_each_map_format_through_evaluate(fmt, maps, command_of, tmp_path, capsys):
    flags, loader = FORMATS[fmt]
    out = tmp_path / "eval"
    args = [*flags(maps), "--agents", "random", "--episodes", "2", "--out", str(out), *QUIET]
    assert command_of("evaluate").main(args) == 0
    assert loader in capsys.readouterr().err  # the run says which loader read the maps
    record = json.loads((out / "run.json").read_text())
    key = "map_path" if fmt in ("ros", "image") else "map_dir"
    assert record["settings"]["env_kwargs"][key]["sha256"].startswith("sha256:") and loader in record["maps"]
    names = sorted(r["map_name"] for r in read_episodes(out / "episodes.csv"))
    expected = {"ros": ["room"] * 2, "image": ["plan"] * 2, "image_dir": ["plan1", "plan2"]}
    expected["ros_dir"] = ["floor1", "floor2"]
    assert names == expected[fmt]  # a folder: episode i takes map i


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_each_map_format_through_train(fmt, maps, command_of, tmp_path, capsys):
    flags, loader = FORMATS[fmt]
    out = tmp_path / "run"
    tiny = ["--steps", "16", "--n-envs", "2", "--eval-every", "100000", "--checkpoint-every", "100000"]
    assert command_of("train").main([*flags(maps), *tiny, "--out", str(out), *QUIET]) == 0
    assert loader in capsys.readouterr().err
    config = json.loads((out / "config.json").read_text())
    key = "map_path" if fmt in ("ros", "image") else "map_dir"
    assert config["env_kwargs"][key]["sha256"].startswith("sha256:")
    assert (out / "model.zip").is_file()


def test_a_folder_of_ros_files_is_read_through_its_yaml(maps):
    # ExploreFolder-v0 carries the DungeonMaps' image options (5 cm pixels resampled to 10 cm cells,
    # origin 0); a folder of YAML files must keep its own 5 cm cells and its origin instead.
    env = gym.make("exactmap/ExploreFolder-v0", map_dir=str(maps["ros_dir"]))
    base = env.unwrapped
    assert base.resolution_m == 0.05 and base.origin_m == (-1.0, -2.0) and base.map_shape == (48, 48)
    assert base.folder.kind == "ros" and "ROS map_server" in base.folder.describe()
    np.testing.assert_array_equal(base.folder[1].occupied, room("floor2", 32).occupied)
    env.reset(seed=0)


def test_a_ros_folder_of_mixed_resolutions_is_refused_naming_the_files(tmp_path):
    save_ros_map(room(), tmp_path / "a.yaml")
    coarse = GridMap(np.pad(np.zeros((20, 20), bool), 1, constant_values=True), 0.1, name="b")
    save_ros_map(coarse, tmp_path / "b.yaml")
    with pytest.raises(ValueError, match=r"one resolution.*a\.yaml: 0\.05 m, b\.yaml: 0\.1 m"):
        envs.MapFolder(tmp_path)


def test_contradicting_map_flags_are_refused_with_the_fix(maps, command_of, tmp_path, capsys):
    evaluate = command_of("evaluate")
    cases = [
        (["--map", str(maps["image"])], "--pixel-m"),  # an image without its scale
        (["--map", str(maps["ros"]), "--pixel-m", "0.05"], "own scale"),
        (["--map-dir", str(maps["ros_dir"]), "--pixel-m", "0.05"], "own scale"),
        (["--map", str(maps["ros"]), "--map-dir", str(maps["ros_dir"])], "not both"),
        (["--pixel-m", "0.05"], "--map FILE or --map-dir DIR"),
        (["--map", str(maps["image_dir"])], "map_dir"),  # a folder given as one file
    ]
    for flags, hint in cases:
        with pytest.raises(SystemExit):
            evaluate.main([*flags, "--out", str(tmp_path / "x"), *QUIET])
        assert hint in capsys.readouterr().err, flags
    assert not (tmp_path / "x").exists()


def test_a_grid_map_setting_is_recorded_by_its_hash_and_resumes(tmp_path):
    out = tmp_path / "eval"
    kwargs = {"map_source": room(), "max_steps": 8}
    quiet = {"agents": ["random"], "progress": False, "log": None}
    evaluate(out, env_kwargs=kwargs, episodes=1, **quiet)  # a TypeError (not JSON serializable) before
    recorded = json.loads((out / "run.json").read_text())["settings"]["env_kwargs"]["map_source"]
    assert recorded["grid_map"] == "room" and recorded["shape"] == [48, 48] and recorded["sha256"].startswith("sha256")
    first = read_episodes(out / "episodes.csv")
    # The same map (a new but equal object) continues the folder: only episode 1 runs.
    rows = evaluate(out, env_kwargs={"map_source": room(), "max_steps": 8}, episodes=2, **quiet)
    assert [r["episode"] for r in rows] == [0, 1] and rows[0] == first[0]
    # Another map is refused: its results must not be mixed in.
    with pytest.raises(ValueError, match="other settings"):
        evaluate(out, env_kwargs={"map_source": room(door_row=30), "max_steps": 8}, episodes=2, **quiet)


def test_a_map_folder_that_moved_with_the_same_files_continues(maps, tmp_path):
    out = tmp_path / "eval"
    quiet = {"agents": ["random"], "progress": False, "log": None, "env_kwargs": {"max_steps": 8}}
    evaluate(out, map_dir=maps["ros_dir"], episodes=1, **quiet)
    moved = maps["ros_dir"].rename(tmp_path / "moved")
    assert len(evaluate(out, map_dir=moved, episodes=2, **quiet)) == 2
    (moved / "floor1.pgm").write_bytes((moved / "floor2.pgm").read_bytes())  # another map under the same name
    with pytest.raises(ValueError, match="other settings"):
        evaluate(out, map_dir=moved, episodes=3, **quiet)
