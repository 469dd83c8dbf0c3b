"""Build occupancy maps from a CARMEN laser log or a ROS bag with one or more scan-update methods.

Usage::

    python scripts/map_log.py LOG [--ism exact,logodds] [--resolution-m 0.05] [--out DIR]
                              [--heldout-every K] [--json PATH] [--no-return auto] [--calibrate]
    python scripts/map_log.py BAG --scan-topic /scan --odom-topic /odom [...]
    python scripts/map_log.py BAG --scan-topic /scan --base-frame base_link [--laser-frame laser] [...]

A BAG is a ROS 1 ``.bag`` file, a ROS 2 bag folder, or a ROS 2 ``.db3``/``.mcap`` file
(``ism.logs.bags.read_bag``: the scans' poses from the Odometry topic or from /tf, interpolated at each
scan's stamp, the laser's mount from /tf_static); it is mapped as a log is.

For each method it writes ``DIR/<log>_<method>.npz`` (an ``ism.OccupancyGrid``) and a PNG
(8-bit grey, white free, black occupied), with several methods also ``DIR/<log>_side_by_side.png``
(the maps in the env's colours, white free, slate unknown, black occupied, with a key), and
prints the map's entropy and the time the updates took. With ``--heldout-every K`` every K-th
scan is kept out of the maps, and each map is scored by the mean log-likelihood per ray of those
readings (the evidence ``Z``, with one sensor model for every map); a map at the prior is scored
too, as a reference.

With ``--calibrate`` the beam model and the prior are also fitted to the mapping scans, for each
method on its own maps (``ism.logs.calibrate.calibrate_log``; the held-out scans are never used), and
every method maps the log twice, with the default model and with its fitted one, each map scored
under its own model;
the calibrated maps are ``DIR/<log>_<method>_calibrated.npz`` and ``.png``. The no-return code is
the log's commonest top reading (``ism.logs.calibrate.find_no_return_code``) unless ``--no-return``
gives it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli.arguments import ArgumentParser, HelpFormatter, input_file, input_folder, output_file, output_folder
from agents.common.interrupt import interruptible
from agents.maplog.config import MapLogConfig

__all__ = ["build_parser", "log_path", "main", "no_return_arg", "parse_methods"]


def parse_methods(text: str) -> list[str]:
    # Deferred for start-up time: ism loads numba; a type runs when the argument is parsed, never for --help.
    from ism import METHODS

    methods = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if not methods or bad:
        raise argparse.ArgumentTypeError(f"--ism takes a comma-separated list of {sorted(METHODS)}, got {text!r}")
    return methods


def log_path(text: str) -> Path:
    """A CARMEN log file, or a ROS bag: a file, or a folder (a ROS 2 bag)."""
    return input_folder(text) if Path(text).expanduser().is_dir() else input_file(text)


def no_return_arg(text: str) -> str | float:
    """``auto`` or a positive number of metres."""
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"--no-return takes 'auto' or a positive number of metres, got {text!r}")
    return value


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/map_log.py``; its defaults are :class:`MapLogConfig`'s."""
    default = MapLogConfig.default
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument(
        "log",
        type=log_path,
        help="a CARMEN log (plain or .gz) with FLASER lines, or a ROS bag (a ROS 1 .bag file, a ROS 2 bag folder "
        "or its .db3/.mcap file)",
    )
    parser.add_argument(
        "--ism", type=parse_methods, default=",".join(default("methods")), help="methods, comma-separated"
    )
    parser.add_argument("--resolution-m", type=float, default=default("resolution_m"), help="cell side in metres")
    parser.add_argument("--out", type=output_folder, default=default("out"), help="output folder")
    parser.add_argument(
        "--heldout-every", type=int, default=default("heldout_every"), help="keep every K-th scan out of the maps"
    )
    parser.add_argument(
        "--json", type=output_file, default=default("json_path"), help="also write the figures to this JSON file"
    )
    parser.add_argument(
        "--no-return",
        "--no-return-m",
        dest="no_return",
        type=no_return_arg,
        default=default("no_return"),
        help="a CARMEN log's no-return code in metres (readings >= it are max readings); auto: the commonest top "
        "reading, if nothing lies above it",
    )
    parser.add_argument(
        "--max-range-m",
        type=float,
        default=default("max_range_m"),
        help="the beam model's z_max; None: a bag's range_max, else 30",
    )
    parser.add_argument("--prior", type=float, default=default("prior"), help="prior occupancy of every cell")
    parser.add_argument(
        "--calibrate",
        action="store_true",
        help="fit the beam model and the prior to the mapping scans, and map with both models",
    )
    bag = parser.add_argument_group("ROS bags")
    bag.add_argument("--scan-topic", default=None, help="the sensor_msgs/LaserScan topic; None: /scan")
    bag.add_argument("--odom-topic", default=None, help="poses from this nav_msgs/Odometry topic")
    bag.add_argument("--base-frame", default=None, help="or: poses of this frame from /tf")
    bag.add_argument("--laser-frame", default=None, help="the laser's frame; None: the scans' frame_id")
    bag.add_argument(
        "--fixed-frame", default=None, help="with --base-frame, the poses' frame; None: the root of its tf tree"
    )
    return parser


@interruptible("map_log.py", "the maps are made again from the start")
def main(argv: list[str] | None = None) -> int:
    """``scripts/map_log.py``: parse ``argv`` into a :class:`MapLogConfig` and map the log."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from agents.maplog.mapping import map_log_files  # deferred for start-up time: it loads numba and the envs

    try:
        config = MapLogConfig(
            log=args.log,
            methods=tuple(args.ism),
            resolution_m=args.resolution_m,
            out=args.out,
            heldout_every=args.heldout_every,
            json_path=args.json,
            no_return=args.no_return,
            max_range_m=args.max_range_m,
            prior=args.prior,
            calibrate=args.calibrate,
            scan_topic=args.scan_topic,
            odom_topic=args.odom_topic,
            base_frame=args.base_frame,
            laser_frame=args.laser_frame,
            fixed_frame=args.fixed_frame,
        )
        map_log_files(config)
    except ValueError as err:
        parser.error(str(err))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
