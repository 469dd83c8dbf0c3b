"""What the command-line scripts share: argument types, the help layout, and the flags that point
an evaluation or a training run at a user's own maps (``--map``, ``--map-dir`` and an image's scale)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym

from envs.loaders import ROS_SUFFIXES
from envs.mapfiles import map_file_kind

__all__ = ["HelpFormatter", "add_map_arguments", "json_object", "map_settings", "positive_float", "positive_int", "say"]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` that shows every option's default and keeps the description's own line breaks."""


def say(message: str) -> None:
    """A line for the user on stderr, apart from the results a script prints on stdout."""
    print(message, file=sys.stderr, flush=True)


def positive_int(text: str) -> int:
    """An integer >= 1; underscores are allowed (``500_000``)."""
    try:
        value = int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not 0.0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def json_object(text: str) -> dict:
    """A JSON object, e.g. the settings ``--env-kwargs '{"max_steps": 200}'`` passes to ``gymnasium.make``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"must be a JSON object: {err}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text}")
    return value


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """``--map``, ``--map-dir`` and the image options (README, Use your own map)."""
    group = parser.add_argument_group("your own maps (README: Use your own map)")
    group.add_argument(
        "--map",
        default=None,
        metavar="FILE",
        help="one map file: a ROS map_server YAML (scale, origin and thresholds read from it) or an image "
        "(give --pixel-m)",
    )
    group.add_argument(
        "--map-dir",
        default=None,
        metavar="DIR",
        help="a folder of map images (scale from --pixel-m, else the env's map_dir_kwargs) or of ROS map_server "
        "YAML files; episode i takes map i mod the folder's size",
    )
    group.add_argument("--pixel-m", type=positive_float, default=None, help="images only: metres per pixel")
    group.add_argument(
        "--resolution-m",
        type=positive_float,
        default=None,
        help="images only: resample to cells of this side in metres (None: one cell per pixel for --map, the "
        "env's map_dir_kwargs for --map-dir)",
    )
    group.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="images only: pixels darker than this grey level (0-255] are obstacles (None: 128, or the env's "
        "map_dir_kwargs)",
    )


def map_settings(args: argparse.Namespace, env_id: str, env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The env settings of ``--env-kwargs`` with those of the map flags added.

    :raises ValueError: for flags that contradict each other or the map file's kind, with the fix.
    """
    given = {k: v for k, v in (("pixel_m", args.pixel_m), ("resolution_m", args.resolution_m),
                               ("threshold", args.threshold)) if v is not None}  # fmt: skip
    flags = ", ".join("--" + k.replace("_", "-") for k in given)
    settings = dict(env_kwargs or {})
    out: dict[str, Any] = {}
    if args.map is not None and args.map_dir is not None:
        raise ValueError("pass --map (one file) or --map-dir (a folder), not both")
    if args.map is not None:
        kind = map_file_kind(args.map)
        if kind == "ros" and given:
            raise ValueError(f"--map {args.map} is a ROS map file, with its own scale and thresholds: drop {flags}")
        if kind == "image" and "pixel_m" not in given:
            raise ValueError(f"--map {args.map} is an image: give its scale with --pixel-m (metres per pixel)")
        out["map_path"] = args.map
        if given:
            out["map_kwargs"] = given
    elif args.map_dir is not None:
        folder = Path(args.map_dir)
        if not folder.is_dir():
            raise ValueError(f"--map-dir {args.map_dir} is not a folder")
        if given and any(p.suffix.lower() in ROS_SUFFIXES for p in folder.iterdir()):
            raise ValueError(
                f"--map-dir {args.map_dir} holds ROS map files, with their own scale and thresholds: drop {flags}"
            )
        out["map_dir"] = args.map_dir
        if given:  # on top of the env's own folder options (ExploreFolder-v0's DungeonMaps scale)
            try:
                registered = dict(gym.spec(env_id).kwargs.get("map_dir_kwargs", {}))
            except gym.error.Error:
                registered = {}
            out["map_dir_kwargs"] = {**registered, **settings.pop("map_dir_kwargs", {}), **given}
    elif given:
        raise ValueError(f"{flags} apply to a map image: pass --map FILE or --map-dir DIR with them")
    clash = sorted(set(out) & set(settings))
    if clash:
        raise ValueError(f"{clash} are set both by the map flags and by --env-kwargs; set them once")
    return {**settings, **out}
