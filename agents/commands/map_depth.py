"""Build voxel maps from recorded depth images (a TUM RGB-D sequence, or an .npz file) with one or
more update methods.

Usage::

    python scripts/map_depth.py SEQUENCE [--ism exact,approx,logodds] [--resolution-m 0.05] [--out DIR]
                                [--every K] [--pixel-stride S] [--max-range-m 4.5] [--prior P]
                                [--intrinsics FX,FY,CX,CY] [--depth-scale 5000] [--max-voxels N]

A SEQUENCE is a TUM RGB-D folder (``depth.txt``, ``groundtruth.txt`` and the 16-bit depth PNGs)
or an ``.npz`` with ``depth_m``, ``poses`` and ``intrinsics`` (``agents.maplog.depthlog``). Every
K-th image, every S-th pixel of it, is one scan of the voxel update from the camera's pose, read
by the Kinect's beam model. For each method it writes ``DIR/<name>_<method>.npz`` (the voxel map),
``.png`` (top-down projection and a slice, with the path), ``.html`` (an interactive view, with the
``html`` extra) and ``.ply`` (the occupied voxels), and ``DIR/summary.json``; it prints the sensor
and the grid it used and each map's figures (``agents.maplog.depthmap``; docs: voxels.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli.arguments import ArgumentParser, HelpFormatter, input_file, input_folder, output_folder, positive_int

__all__ = ["build_parser", "main"]


def parse_methods(text: str) -> list[str]:
    from ism.scan3d import METHODS3D  # deferred: ism loads numba; a type runs when parsed, never for --help

    methods = [m.strip() for m in text.split(",") if m.strip()]
    if not methods or any(m not in METHODS3D for m in methods):
        raise argparse.ArgumentTypeError(f"--ism takes a comma-separated list of {sorted(METHODS3D)}, got {text!r}")
    return methods


def parse_intrinsics(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4:
        raise argparse.ArgumentTypeError(f"--intrinsics takes four numbers FX,FY,CX,CY in pixels, got {text!r}")
    return values


def sequence_path(text: str) -> Path:
    """A TUM RGB-D folder or an .npz file."""
    return input_folder(text) if Path(text).expanduser().is_dir() else input_file(text)


def build_parser() -> ArgumentParser:
    """The parser of ``scripts/map_depth.py``; its defaults are :class:`DepthMapConfig`'s."""
    from agents.maplog.config import DepthMapConfig  # light: no numba

    d = {f: getattr(DepthMapConfig, f, None) for f in ("resolution_m", "every", "pixel_stride", "max_range_m")}
    parser = ArgumentParser(description=(__doc__ or "").split("\n\n")[0], formatter_class=HelpFormatter)
    parser.add_argument("sequence", type=sequence_path, help="a TUM RGB-D sequence folder or a depth .npz file")
    parser.add_argument("--ism", type=parse_methods, default="exact", help="methods, comma-separated")
    parser.add_argument("--resolution-m", type=float, default=d["resolution_m"], help="voxel side in metres")
    parser.add_argument("--out", type=output_folder, default=Path("results/depth"), help="output folder")
    parser.add_argument("--every", type=positive_int, default=d["every"], help="map every K-th image")
    parser.add_argument("--pixel-stride", type=positive_int, default=d["pixel_stride"],
                        help="every S-th pixel of every S-th row")  # fmt: skip
    parser.add_argument("--max-range-m", type=float, default=d["max_range_m"], help="the beam model's z_max")
    parser.add_argument(
        "--prior", type=float, default=None, help="prior occupancy; None: the first author's at the voxel side"
    )
    parser.add_argument(
        "--intrinsics",
        type=parse_intrinsics,
        default=None,
        help="FX,FY,CX,CY in pixels; None: the .npz file's, or the TUM default 525,525,319.5,239.5",
    )
    parser.add_argument("--depth-scale", type=float, default=5000.0, help="a TUM sequence's PNG units per metre")
    parser.add_argument("--max-voxels", type=positive_int, default=2**27, help="refuse a larger grid")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``scripts/map_depth.py``: parse ``argv`` into a :class:`DepthMapConfig` and map the sequence."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from agents.maplog.config import DepthMapConfig
    from agents.maplog.depthmap import map_depth_files  # deferred: it loads numba and the envs

    try:
        config = DepthMapConfig(
            path=args.sequence,
            methods=tuple(args.ism) if isinstance(args.ism, list) else tuple(parse_methods(args.ism)),
            resolution_m=args.resolution_m,
            out=args.out,
            every=args.every,
            pixel_stride=args.pixel_stride,
            max_range_m=args.max_range_m,
            prior=args.prior,
            intrinsics=args.intrinsics,
            depth_scale=args.depth_scale,
            max_voxels=args.max_voxels,
            progress=not args.no_progress,
        )
        map_depth_files(config)
    except ValueError as err:
        parser.error(str(err))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
