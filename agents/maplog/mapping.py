"""Occupancy maps of a CARMEN laser log or a ROS bag with one or more scan-update methods
(what ``scripts/map_log.py`` runs): :func:`map_log_files` with a :class:`agents.maplog.config.MapLogConfig`.

For each method it writes ``<out>/<log>_<method>.npz`` (an ``ism.OccupancyGrid``) and a PNG (8-bit
grey, white free, black occupied), with several methods also ``<out>/<log>_side_by_side.png`` (the
maps in the env's colours, with a key), and prints the map's entropy and the time the updates
took. With ``heldout_every=K`` every K-th scan is kept out of the maps, and each map is scored by
the mean log-likelihood per ray of those readings; with ``calibrate`` the beam model and the prior
are also fitted to the mapping scans, for each method on its own maps
(:func:`ism.logs.calibrate.calibrate_log`), and each method maps the log again with its fitted model.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from agents.common.files import write_atomic, write_text_atomic
from agents.common.interrupt import deferred
from agents.common.progress import progress_bar
from agents.maplog.config import MapLogConfig
from envs.render import FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB, belief_rgb
from ism import METHODS, update_scan
from ism.logs.calibrate import (
    apply_no_return,
    calibrate_log,
    calibration_record,
    describe_calibration,
    find_no_return_code,
)
from ism.logs.logmap import (
    grid_for_log,
    heldout_log_likelihood,
    map_log,
    read_log,
    sensor_for_log,
    split_scans,
    z_max_for_log,
)

__all__ = ["map_and_score", "map_log_files", "save_png", "save_side_by_side"]


def save_png(prob: Any, path: Path) -> None:
    """The map as 8-bit grey (white free, black occupied), top row = largest y; written atomically."""
    img = np.round(255.0 * (1.0 - prob[::-1])).astype(np.uint8)
    write_atomic(path, lambda tmp: Image.fromarray(img, mode="L").save(tmp, format="PNG"))


def save_side_by_side(probs: dict[str, Any], prior: float, path: Path, scale: float = 0.5) -> None:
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


def map_and_score(log: Any, method: str, blank: Any, sensor: Any, prior: float, mapped: Any, held: Any,
                  label: str) -> tuple[Any, dict[str, Any]]:  # fmt: skip
    """One method's map of the mapping scans at ``prior`` with ``sensor``, and its figures."""
    grid = blank.copy()
    grid.prob[:] = prior
    if mapped.size:
        # The first update compiles (or loads from numba's cache) the method's kernels. A signal
        # inside numba's compiler can crash the interpreter (a SIGTERM there once ended a run with
        # SIGSEGV), so the signals wait until the kernels are ready, on a copy of the map.
        with deferred():
            first = int(mapped[0])
            update_scan(grid.copy(), log.poses[first], log.bearings_rad, log.ranges_m[first], sensor, method)
    with progress_bar(mapped.size, label, "scan") as bar:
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


def map_log_files(config: MapLogConfig) -> dict[str, Any]:
    """Map ``config.log`` with each method into ``config.out`` (module docstring); return the figures
    (what ``json_path`` receives).

    :raises ValueError: for a log that cannot be read or mapped with these settings, or (``"--calibrate: ..."``)
        a calibration that fails; nothing is written before the log is read.
    """
    bad = [m for m in config.methods if m not in METHODS]
    if bad:
        raise ValueError(f"methods must be names from {sorted(METHODS)}, got {list(config.methods)}")
    log = read_log(
        config.log,
        no_return_m=None,  # the code is applied below, found from the readings unless given
        scan_topic=config.scan_topic,
        odom_topic=config.odom_topic,
        base_frame=config.base_frame,
        laser_frame=config.laser_frame,
        fixed_frame=config.fixed_frame,
    )
    code: float | None
    if config.no_return != "auto":
        code, code_note = float(config.no_return), ""
    elif log.range_max_m is not None:  # a bag: its out-of-range readings are max readings already
        code, code_note = None, ", the bag states range_max"
    else:
        code, code_note = find_no_return_code(log.ranges_m), ", found"
    log = apply_no_return(log, code)
    sensor = sensor_for_log(log, max_range_m=config.max_range_m)
    _, z_max_note = z_max_for_log(log, config.max_range_m)
    mapped, held = split_scans(len(log), config.heldout_every)
    blank = grid_for_log(log, config.resolution_m, sensor, prior=config.prior)
    out = config.out
    out.mkdir(parents=True, exist_ok=True)
    stem = log.name.split(".")[0]
    print(
        f"{log.name}: {len(log)} scans of {log.ranges_m.shape[1]} beams, "
        f"{100 * log.no_return_fraction:.1f}% no return (code {'none' if code is None else f'{code:g} m'}"
        f"{code_note}); mapping {mapped.size} scans, holding out {held.size}"
    )
    print(
        f"sensor: z_min {sensor.z_min_m:g} m, z_max {sensor.z_max_m:g} m ({z_max_note}), {sensor.n_rays} beams; "
        f"grid {blank.shape[0]} x {blank.shape[1]} cells of {config.resolution_m} m"
    )
    results: dict = {
        "log": log.name,
        "resolution_m": config.resolution_m,
        "sensor": {k: getattr(sensor, k) for k in ("z_min_m", "z_max_m", "w_hit", "sigma_a_m", "w_short", "w_max")},
        "z_max_from": z_max_note,
        "heldout_every": config.heldout_every,
        "no_return_m": code,
        "no_return_found": code_note == ", found",
        "models": {},
    }
    if held.size:
        ll, n_rays = heldout_log_likelihood(blank, log, held, sensor)
        results["prior_heldout_loglik_per_ray"] = ll
        print(f"  {'prior':<10} held-out log-likelihood {ll:+.4f} nats/ray over {n_rays} rays")
    probs: dict[str, np.ndarray] = {}
    for method in config.methods:
        grid, entry = map_and_score(log, method, blank, sensor, config.prior, mapped, held, method)
        grid.save(out / f"{stem}_{method}.npz")
        save_png(grid.prob, out / f"{stem}_{method}.png")
        probs[method] = grid.prob
        if config.calibrate:
            try:
                with progress_bar(None, f"{method} calibration", "scan") as bar:
                    cal = calibrate_log(log, mapped, blank, sensor, progress=bar.update, method=method)
            except ValueError as err:
                raise ValueError(f"--calibrate: {err}") from None
            print(f"  {method} calibrated on the mapping scans:\n{describe_calibration(cal)}")
            grid, entry["calibrated"] = map_and_score(
                log, method, blank, cal.sensor, cal.prior, mapped, held, f"{method} (calibrated)"
            )
            grid.save(out / f"{stem}_{method}_calibrated.npz")
            save_png(grid.prob, out / f"{stem}_{method}_calibrated.png")
            entry["calibrated"]["calibration"] = calibration_record(cal)
        results["models"][method] = entry
    if len(probs) > 1:
        save_side_by_side(probs, config.prior, out / f"{stem}_side_by_side.png")
    if config.json_path is not None:
        config.json_path.parent.mkdir(parents=True, exist_ok=True)
        # JSON has no NaN: a figure that could not be computed (no usable held-out ray) is null.
        clean = json.loads(json.dumps(results), parse_constant=lambda _: None)
        write_text_atomic(config.json_path, json.dumps(clean, indent=2, allow_nan=False))
    print(f"maps written to {out}")
    return results
