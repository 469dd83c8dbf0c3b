"""Build occupancy maps from a CARMEN laser log or a ROS bag with one or more scan-update methods.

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
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from tqdm import tqdm

from agents.cli.arguments import ArgumentParser, HelpFormatter, input_file, input_folder, output_file, output_folder
from agents.common.files import write_atomic, write_text_atomic
from agents.common.interrupt import interruptible
from envs.render import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB, belief_rgb
from ism import METHODS
from ism.logs.calibrate import (
    apply_no_return,
    calibrate_log,
    calibration_record,
    describe_calibration,
    find_no_return_code,
)
from ism.logs.logmap import grid_for_log, heldout_log_likelihood, map_log, read_log, sensor_for_log, split_scans


def parse_methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if not methods or bad:
        raise argparse.ArgumentTypeError(f"--ism takes a comma-separated list of {sorted(METHODS)}, got {text!r}")
    return methods


def save_png(prob: np.ndarray, path: Path) -> None:
    """The map as 8-bit grey (white free, black occupied), top row = largest y; written atomically."""
    img = np.round(255.0 * (1.0 - prob[::-1])).astype(np.uint8)
    write_atomic(path, lambda tmp: Image.fromarray(img, mode="L").save(tmp, format="PNG"))


def save_side_by_side(probs: dict[str, np.ndarray], prior: float, path: Path, scale: float = 0.5) -> None:
    """The maps next to each other in the env's colours (a cell at the prior, never seen, is slate,
    apart from free white), each labelled with its method, scaled by ``scale``, with a colour key."""
    font = ImageFont.load_default(size=16)
    tiles = []
    for method, prob in probs.items():
        im = Image.fromarray(belief_rgb(prob[::-1], prior, prior / 2.0))
        tile = im.resize((max(1, round(im.width * scale)), max(1, round(im.height * scale))), Image.Resampling.BOX)
        ImageDraw.Draw(tile).text((8, 8), method, fill=(0, 0, 0), font=font)
        tiles.append(tile)
    gap, key_h = 8, 26
    key = ((FREE_RGB, "free"), (UNKNOWN_RGB, f"unknown (prior {prior:g})"), (OCCUPIED_RGB, "occupied"))
    key_w = 8 + sum(40 + int(font.getlength(label)) for _, label in key)
    # As wide as the key at least: a narrow map must not cut it.
    width = max(sum(t.width for t in tiles) + gap * (len(tiles) - 1), key_w)
    canvas = Image.new("RGB", (width, max(t.height for t in tiles) + key_h), (255, 255, 255))
    x = 0
    for tile in tiles:
        canvas.paste(tile, (x, 0))
        x += tile.width + gap
    draw = ImageDraw.Draw(canvas)
    x, y = 8, canvas.height - key_h + 5
    for rgb, label in key:
        draw.rectangle([x, y, x + 14, y + 14], fill=rgb, outline=(110, 110, 110))
        draw.text((x + 20, y - 1), label, fill=(0, 0, 0), font=font)
        x += 40 + int(font.getlength(label))
    write_atomic(path, lambda tmp: canvas.save(tmp, format="PNG", optimize=True))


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


def map_and_score(log, method: str, blank, sensor, prior: float, mapped, held, label: str) -> tuple:
    """One method's map of the mapping scans at ``prior`` with ``sensor``, and its figures."""
    grid = blank.copy()
    grid.prob[:] = prior
    with tqdm(total=mapped.size, desc=label, unit="scan", file=sys.stderr, leave=False) as bar:
        res = map_log(log, method, grid, sensor, mapped, progress=bar.update)
    entry = {
        "entropy_bits": grid.entropy(),
        "n_scans_mapped": res.n_scans_mapped,
        "n_scans_heldout": int(held.size),
        "seconds": res.seconds,
    }
    line = f"  {label:<21} entropy {entry['entropy_bits']:>12.0f} bits, {res.seconds:6.2f} s"
    if held.size:
        ll, n_rays = heldout_log_likelihood(grid, log, held, sensor)
        entry["heldout_loglik_per_ray"] = ll
        entry["heldout_rays"] = n_rays
        line += f", held-out log-likelihood {ll:+.4f} nats/ray"
    print(line)
    return grid, entry


@interruptible("map_log.py", "the maps are made again from the start")
def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument(
        "log",
        type=log_path,
        help="a CARMEN log (plain or .gz) with FLASER lines, or a ROS bag (a ROS 1 .bag file, a ROS 2 bag folder "
        "or its .db3/.mcap file)",
    )
    parser.add_argument("--ism", type=parse_methods, default="exact,logodds", help="methods, comma-separated")
    parser.add_argument("--resolution-m", type=float, default=0.05, help="cell side in metres")
    parser.add_argument("--out", type=output_folder, default=Path("results/logs"), help="output folder")
    parser.add_argument("--heldout-every", type=int, default=None, help="keep every K-th scan out of the maps")
    parser.add_argument("--json", type=output_file, default=None, help="also write the figures to this JSON file")
    parser.add_argument(
        "--no-return",
        "--no-return-m",
        dest="no_return",
        type=no_return_arg,
        default="auto",
        help="a CARMEN log's no-return code in metres (readings >= it are max readings); auto: the commonest top "
        "reading, if nothing lies above it",
    )
    parser.add_argument(
        "--max-range-m", type=float, default=None, help="the beam model's z_max; None: a bag's range_max, else 30"
    )
    parser.add_argument("--prior", type=float, default=0.1, help="prior occupancy of every cell")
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
    args = parser.parse_args(argv)
    try:
        log = read_log(
            args.log,
            no_return_m=None,  # the code is applied below, found from the readings unless given
            scan_topic=args.scan_topic,
            odom_topic=args.odom_topic,
            base_frame=args.base_frame,
            laser_frame=args.laser_frame,
            fixed_frame=args.fixed_frame,
        )
        if args.no_return != "auto":
            code, code_note = args.no_return, ""
        elif log.range_max_m is not None:  # a bag: its out-of-range readings are max readings already
            code, code_note = None, ", the bag states range_max"
        else:
            code, code_note = find_no_return_code(log.ranges_m), ", found"
        log = apply_no_return(log, code)
        sensor = sensor_for_log(log, max_range_m=args.max_range_m)
        mapped, held = split_scans(len(log), args.heldout_every)
        blank = grid_for_log(log, args.resolution_m, sensor, prior=args.prior)
    except ValueError as err:
        parser.error(str(err))
    args.out.mkdir(parents=True, exist_ok=True)
    stem = log.name.split(".")[0]
    print(
        f"{log.name}: {len(log)} scans of {log.ranges_m.shape[1]} beams, "
        f"{100 * log.no_return_fraction:.1f}% no return (code {'none' if code is None else f'{code:g} m'}"
        f"{code_note}); grid {blank.shape} at {args.resolution_m} m; "
        f"mapping {mapped.size} scans, holding out {held.size}"
    )
    results: dict = {
        "log": log.name,
        "resolution_m": args.resolution_m,
        "sensor": {k: getattr(sensor, k) for k in ("z_min_m", "z_max_m", "w_hit", "sigma_a_m", "w_short", "w_max")},
        "heldout_every": args.heldout_every,
        "no_return_m": code,
        "no_return_found": code_note == ", found",
        "models": {},
    }
    if held.size:
        ll, n_rays = heldout_log_likelihood(blank, log, held, sensor)
        results["prior_heldout_loglik_per_ray"] = ll
        print(f"  {'prior':<10} held-out log-likelihood {ll:+.4f} nats/ray over {n_rays} rays")
    probs: dict[str, np.ndarray] = {}
    for method in args.ism:
        grid, entry = map_and_score(log, method, blank, sensor, args.prior, mapped, held, method)
        grid.save(args.out / f"{stem}_{method}.npz")
        save_png(grid.prob, args.out / f"{stem}_{method}.png")
        probs[method] = grid.prob
        if args.calibrate:
            try:
                with tqdm(desc=f"{method} calibration", unit="scan", file=sys.stderr, leave=False) as bar:
                    cal = calibrate_log(log, mapped, blank, sensor, progress=bar.update, method=method)
            except ValueError as err:
                parser.error(f"--calibrate: {err}")
            print(f"  {method} calibrated on the mapping scans:\n{describe_calibration(cal)}")
            grid, entry["calibrated"] = map_and_score(
                log, method, blank, cal.sensor, cal.prior, mapped, held, f"{method} (calibrated)"
            )
            grid.save(args.out / f"{stem}_{method}_calibrated.npz")
            save_png(grid.prob, args.out / f"{stem}_{method}_calibrated.png")
            entry["calibrated"]["calibration"] = calibration_record(cal)
        results["models"][method] = entry
    if len(probs) > 1:
        save_side_by_side(probs, args.prior, args.out / f"{stem}_side_by_side.png")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        # JSON has no NaN: a figure that could not be computed (no usable held-out ray) is null.
        clean = json.loads(json.dumps(results), parse_constant=lambda _: None)
        write_text_atomic(args.json, json.dumps(clean, indent=2, allow_nan=False))
    print(f"maps written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
