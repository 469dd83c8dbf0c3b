"""Build occupancy maps from a CARMEN laser log with one or more scan-update methods.

    python scripts/map_log.py LOG [--ism exact,logodds] [--resolution-m 0.05] [--out DIR]
                              [--heldout-every K] [--json PATH] [--no-return-m 50]

For each method it writes ``DIR/<log>_<method>.npz`` (an ``ism.OccupancyGrid``) and a PNG
(white free, black occupied), with several methods also ``DIR/<log>_side_by_side.png``, and
prints the map's entropy and the time the updates took. With ``--heldout-every K`` every K-th
scan is kept out of the maps, and each map is scored by the mean log-likelihood per ray of those
readings (the evidence ``Z``, with one sensor model for every map); a map at the prior is scored
too, as a reference.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from tqdm import tqdm

from ism import METHODS
from ism.io import read_carmen
from ism.logmap import grid_for_log, heldout_log_likelihood, log_sensor, map_log, split_scans


def parse_methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if not methods or bad:
        raise argparse.ArgumentTypeError(f"--ism takes a comma-separated list of {sorted(METHODS)}, got {text!r}")
    return methods


def save_png(prob: np.ndarray, path: Path) -> None:
    """The map as 8-bit grey (white free, black occupied), top row = largest y; written atomically."""
    img = np.round(255.0 * (1.0 - prob[::-1])).astype(np.uint8)
    tmp = path.with_name(path.name + ".tmp")
    Image.fromarray(img, mode="L").save(tmp, format="PNG")
    os.replace(tmp, path)


def save_side_by_side(images: dict[str, Path], path: Path, scale: float = 0.5) -> None:
    """The maps' PNGs next to each other, each labelled with its method, scaled by ``scale``."""
    tiles = []
    for method, png in images.items():
        with Image.open(png) as im:
            tile = im.convert("L").resize((max(1, round(im.width * scale)), max(1, round(im.height * scale))))
        ImageDraw.Draw(tile).text((8, 8), method, fill=0, font_size=max(12, tile.height // 30))
        tiles.append(tile)
    gap = 8
    canvas = Image.new("L", (sum(t.width for t in tiles) + gap * (len(tiles) - 1), max(t.height for t in tiles)), 255)
    x = 0
    for tile in tiles:
        canvas.paste(tile, (x, 0))
        x += tile.width + gap
    tmp = path.with_name(path.name + ".tmp")
    canvas.save(tmp, format="PNG", optimize=True)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("log", type=Path, help="a CARMEN log (plain or .gz) with FLASER lines")
    parser.add_argument("--ism", type=parse_methods, default=["exact", "logodds"], help="methods, comma-separated")
    parser.add_argument("--resolution-m", type=float, default=0.05, help="cell side in metres (default 0.05)")
    parser.add_argument("--out", type=Path, default=Path("results/logs"), help="output folder")
    parser.add_argument("--heldout-every", type=int, default=None, help="keep every K-th scan out of the maps")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    parser.add_argument("--no-return-m", type=float, default=50.0, help="readings >= this are no-return codes")
    parser.add_argument("--max-range-m", type=float, default=30.0, help="the beam model's z_max (default 30)")
    parser.add_argument("--prior", type=float, default=0.1, help="prior occupancy of every cell (default 0.1)")
    args = parser.parse_args(argv)
    try:
        log = read_carmen(args.log, no_return_m=args.no_return_m)
        sensor = log_sensor(log.bearings_rad, max_range_m=args.max_range_m)
        mapped, held = split_scans(len(log), args.heldout_every)
        blank = grid_for_log(log, args.resolution_m, sensor, prior=args.prior)
    except ValueError as err:
        parser.error(str(err))
    args.out.mkdir(parents=True, exist_ok=True)
    stem = log.name.split(".")[0]
    print(
        f"{log.name}: {len(log)} scans of {log.ranges_m.shape[1]} beams, "
        f"{100 * log.no_return_fraction:.1f}% no return; grid {blank.shape} at {args.resolution_m} m; "
        f"mapping {mapped.size} scans, holding out {held.size}"
    )
    results: dict = {
        "log": log.name,
        "resolution_m": args.resolution_m,
        "sensor": {k: getattr(sensor, k) for k in ("z_min_m", "z_max_m", "w_hit", "sigma_a_m", "w_short", "w_max")},
        "heldout_every": args.heldout_every,
        "models": {},
    }
    if held.size:
        ll, n_rays = heldout_log_likelihood(blank, log, held, sensor)
        results["prior_heldout_loglik_per_ray"] = ll
        print(f"  {'prior':<10} held-out log-likelihood {ll:+.4f} nats/ray over {n_rays} rays")
    pngs: dict[str, Path] = {}
    for method in args.ism:
        grid = blank.copy()
        with tqdm(total=mapped.size, desc=method, unit="scan", file=sys.stderr, leave=False) as bar:
            res = map_log(log, method, grid, sensor, mapped, progress=bar.update)
        entry = {
            "entropy_bits": grid.entropy(),
            "n_scans_mapped": res.n_scans_mapped,
            "n_scans_heldout": int(held.size),
            "seconds": res.seconds,
        }
        line = f"  {method:<10} entropy {entry['entropy_bits']:>12.0f} bits, {res.seconds:6.2f} s"
        if held.size:
            ll, n_rays = heldout_log_likelihood(grid, log, held, sensor)
            entry["heldout_loglik_per_ray"] = ll
            entry["heldout_rays"] = n_rays
            line += f", held-out log-likelihood {ll:+.4f} nats/ray"
        grid.save(args.out / f"{stem}_{method}.npz")
        save_png(grid.prob, args.out / f"{stem}_{method}.png")
        pngs[method] = args.out / f"{stem}_{method}.png"
        results["models"][method] = entry
        print(line)
    if len(pngs) > 1:
        save_side_by_side(pngs, args.out / f"{stem}_side_by_side.png")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_name(args.json.name + ".tmp")
        # JSON has no NaN: a figure that could not be computed (no usable held-out ray) is null.
        clean = json.loads(json.dumps(results), parse_constant=lambda _: None)
        tmp.write_text(json.dumps(clean, indent=2, allow_nan=False))
        tmp.replace(args.json)
    print(f"maps written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
