"""What the command-line scripts share: the parser, argument types, the help layout, and the flags
that point an evaluation or a training run at a user's own maps (``--map``, ``--map-dir`` and an
image's scale).

Bad arguments end a script with status 2 and one line on stderr naming the argument, never a
traceback (:class:`ArgumentParser`). Paths are checked by their kind when they are parsed, before
any work: :func:`input_file` and :func:`input_folder` must exist and be of that kind;
:func:`output_folder` and :func:`output_file` may not exist yet (they are made, with their missing
parent folders, when the script writes), but must not be of the other kind, and the nearest folder
that exists must be one the script can write into.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import typing
from pathlib import Path
from typing import Any

__all__ = [
    "ArgumentParser",
    "HelpFormatter",
    "add_map_arguments",
    "input_file",
    "input_folder",
    "json_object",
    "map_settings",
    "output_file",
    "output_folder",
    "positive_float",
    "nonnegative_int",
    "positive_int",
    "say",
]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` that shows every option's default and keeps the description's own line breaks."""


#: What Gymnasium appends to an error raised while ``gymnasium.make`` builds an env: the id and every
#: keyword again, once per level of ids made from ids. The project's own message comes before it.
_CREATOR_TAIL = " was raised from the environment creator for "


def one_line(message: str) -> str:
    """``message`` as a command line shows a refusal: without Gymnasium's creator tail, on one line."""
    return " ".join(message.split(_CREATOR_TAIL)[0].split())


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose refusals are one line, ``<script>: error: <what> (see --help)``, and
    status 2 (argparse prints the whole usage first, which buries the line that names the argument).
    The message is :func:`one_line`'s: a multi-line message (a YAML parser's) is joined, and the
    tail Gymnasium appends to an env's own error is dropped."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see --help)\n")


def _nearest_existing(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _writable_folder(path: Path, text: str) -> None:
    """Refuse ``text`` unless the nearest existing folder at or above ``path`` takes new files."""
    base = _nearest_existing(path)
    if not base.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {str(base)!r} is a file, so no folder can be made in it")
    try:  # a real write: permission bits say nothing of a read-only mount, or to root
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as err:
        raise argparse.ArgumentTypeError(f"{text!r}: cannot write in {str(base)!r} ({err.strerror})") from None


def _path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a path, got an empty string")
    return Path(text).expanduser()


def input_file(text: str) -> Path:
    """A file that exists (not a folder)."""
    path = _path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; a file is expected")
    if not path.is_file():
        where = _nearest_existing(path)
        raise argparse.ArgumentTypeError(f"{text!r} not found (nearest existing folder: {str(where)!r})")
    return path


def input_folder(text: str) -> Path:
    """A folder that exists (not a file)."""
    path = _path(text)
    if path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is a file; a folder is expected")
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"folder {text!r} not found")
    return path


def output_folder(text: str) -> Path:
    """A folder to write into: an existing one, or one that can be made (module docstring)."""
    path = _path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file; a folder is expected")
    _writable_folder(path, text)
    return path


def output_file(text: str) -> Path:
    """A file to write (replaced if it exists): not a folder, in a folder that exists or can be made."""
    path = _path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; a file name is expected")
    _writable_folder(path.parent, text)
    return path


def say(message: str) -> None:
    """A line for the user on stderr, apart from the results a script prints on stdout."""
    print(message, file=sys.stderr, flush=True)


def _int_at_least(text: str, least: int, what: str) -> int:
    try:
        value = int(text.replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a {what} integer, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be a {what} integer, got {text}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1; underscores are allowed (``500_000``)."""
    return _int_at_least(text, 1, "positive")


def nonnegative_int(text: str) -> int:
    """An integer >= 0; underscores are allowed."""
    return _int_at_least(text, 0, "non-negative")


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


def _map_file(text: str) -> Path:
    """``--map``: :func:`input_file`, and a folder is pointed to ``--map-dir``."""
    if Path(text).expanduser().is_dir():
        raise argparse.ArgumentTypeError(
            f"{text!r} is a folder; --map takes one map file, a folder of maps goes to --map-dir (the env's map_dir)"
        )
    return input_file(text)


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """``--map``, ``--map-dir`` and the image options (docs: maps.md)."""
    group = parser.add_argument_group("your own maps (docs: maps.md)")
    group.add_argument(
        "--map",
        type=_map_file,
        default=None,
        metavar="FILE",
        help="one map file: a ROS map_server YAML (scale, origin and thresholds read from it) or an image "
        "(give --pixel-m)",
    )
    group.add_argument(
        "--map-dir",
        type=input_folder,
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
    # Deferred for start-up time: a script's --help builds its parser without the envs' kernels.
    import gymnasium as gym

    from envs.loaders import ROS_SUFFIXES
    from envs.mapfiles import map_file_kind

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
        out["map_path"] = str(args.map)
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
        out["map_dir"] = str(args.map_dir)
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
