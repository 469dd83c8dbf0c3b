"""Map files: PNG / PGM images, ROS ``map_server`` YAML + image, and folders of images.

An image's top row is the map's largest ``y`` (as image viewers and ``map_server`` show it), so
rows are flipped on load and on save.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from envs.maps import GridMap, check_cells
from ism._checks import check_finite_scalar, check_fraction
from ism.files import write_atomic, write_text_atomic

__all__ = ["yaml_problem", "MapFolder", "load_image_map", "load_ros_map", "save_image_map", "save_ros_map"]

#: The start marker of the DungeonMaps floor plans (a yellow square).
DUNGEON_MARKER_RGB = (255, 216, 0)
IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".bmp", ".tif", ".tiff")
#: Suffixes of ROS ``map_server`` map files (YAML naming an image).
ROS_SUFFIXES = (".yaml", ".yml")


_WIDE_GREY = ("I;16", "I;16B", "I;16L", "I;16N", "I")

#: The most pixels a map image may have (8192 x 8192), checked from its header before it is
#: decoded: a small file can claim billions of pixels (a decompression bomb).
MAX_IMAGE_PIXELS = 1 << 26
#: The most bytes a ROS map YAML may have (a real one has a few hundred).
MAX_YAML_BYTES = 1 << 20
#: The image format each suffix promises; a file whose content is another format is refused.
_SUFFIX_FORMATS = {
    ".png": "PNG", ".pgm": "PPM", ".ppm": "PPM", ".bmp": "BMP", ".tif": "TIFF", ".tiff": "TIFF",
    ".jpg": "JPEG", ".jpeg": "JPEG",
}  # fmt: skip


def check_image_header(path: Path, im: Image.Image) -> None:
    """Refuse an opened image (header only) that claims more than :data:`MAX_IMAGE_PIXELS` pixels, or
    whose content is not the format its suffix names."""
    width, height = im.size
    if width * height > MAX_IMAGE_PIXELS:
        raise ValueError(
            f"map image {str(path)!r} has {width} x {height} = {width * height} pixels, more than the "
            f"{MAX_IMAGE_PIXELS} allowed (envs.loaders.MAX_IMAGE_PIXELS)"
        )
    expected = _SUFFIX_FORMATS.get(path.suffix.lower())
    if expected is not None and im.format != expected:
        raise ValueError(f"map image {str(path)!r} is named {path.suffix} but holds {im.format or 'unknown'} data")


def yaml_problem(err: BaseException) -> str:
    """A YAML reader's error in one line: its problem and where (``line 2, column 12``), without
    the quoted snippet and the caret under it that PyYAML prints on lines of their own."""
    if isinstance(err, yaml.MarkedYAMLError) and err.problem:
        mark = err.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        context = f"{err.context}: " if err.context else ""
        return f"{context}{err.problem}{where}"
    return " ".join(str(err).split())


def open_image(path: Path) -> Image.Image:
    """``Image.open(path)`` (the header alone) with Pillow's decompression-bomb limit lifted for the
    call: the project's limit, :data:`MAX_IMAGE_PIXELS`, is stricter and is checked from the header
    (:func:`check_image_header`), and its message is the one a user should see."""
    limit = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        return Image.open(path)
    finally:
        Image.MAX_IMAGE_PIXELS = limit


def read_pixels(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``(grey, rgb)`` of an image: grey levels as float64 in ``[0, 255]`` (16-bit images scaled
    down, not clipped; colour averaged over R, G, B as map_server does) and the RGB pixels (None
    for a grey image). A truncated, mislabelled or oversized image is a ValueError."""
    path = Path(path)
    try:
        with open_image(path) as im:
            check_image_header(path, im)
            if im.mode in _WIDE_GREY:
                return np.asarray(im, dtype=np.float64) * (255.0 / 65535.0), None
            if im.mode in ("1", "L", "LA"):
                return np.asarray(im.convert("L"), dtype=np.float64), None
            rgb = np.asarray(im.convert("RGB"))
    except (OSError, ValueError, Image.DecompressionBombError) as err:  # truncated: OSError
        raise ValueError(f"cannot read map image {str(path)!r}: {err}") from err
    return rgb.astype(np.float64).mean(axis=-1), rgb


def resampled_shape(rows: int, cols: int, factor: float) -> tuple[int, int]:
    """Cells that cover ``rows x cols`` pixels at ``factor`` pixels per cell (partly covered cells count)."""
    # A hair of tolerance keeps 640 px / 2.0000000000000004 at 320 cells, not 321.
    return max(1, math.ceil(rows / factor - 1e-9)), max(1, math.ceil(cols / factor - 1e-9))


def _resample(occupied: np.ndarray, factor: float) -> np.ndarray:
    """Obstacle mask at ``factor`` pixels per cell, every cell exactly ``factor`` pixels wide; a cell
    is an obstacle if any obstacle pixel covers it. Row 0 is the bottom: cells beyond the image's
    top and right edges are padded with obstacles, so the origin stays where it was."""
    if factor == 1.0:
        return occupied
    rows, cols = resampled_shape(occupied.shape[0], occupied.shape[1], factor)
    need_r, need_c = math.ceil(rows * factor), math.ceil(cols * factor)
    padded = np.ones((need_r, need_c), dtype=np.float32)
    padded[: occupied.shape[0], : occupied.shape[1]] = occupied
    img = Image.fromarray(padded, mode="F")
    covered = img.resize((cols, rows), Image.Resampling.BOX, box=(0.0, 0.0, cols * factor, rows * factor))
    # Any overlap keeps thin walls: a 1-pixel wall must not vanish when the cell is coarser.
    return np.asarray(covered) > 1e-6


def _marker_start(rgb: np.ndarray, marker_rgb: tuple[int, int, int] | None, pixel_m: float, origin_m) -> tuple | None:
    """``(start pose, marker mask)`` from the marker's pixels, or None where there is no marker."""
    if marker_rgb is None:
        return None
    hit = np.all(rgb == np.asarray(marker_rgb, dtype=rgb.dtype), axis=-1)
    if not hit.any():
        return None
    r, c = np.argwhere(hit).mean(axis=0)
    height = rgb.shape[0]
    # Pixel centres; image row r sits at y = (height - r - 0.5) * pixel.
    return (origin_m[0] + (c + 0.5) * pixel_m, origin_m[1] + (height - r - 0.5) * pixel_m), hit


def load_image_map(
    path: str | os.PathLike,
    pixel_m: float,
    resolution_m: float | None = None,
    threshold: float = 128.0,
    origin_m: tuple[float, float] = (0.0, 0.0),
    marker_rgb: tuple[int, int, int] | None = DUNGEON_MARKER_RGB,
) -> GridMap:
    """A map from a PNG / PGM (or any Pillow) image: pixels darker than ``threshold`` are obstacles.

    :param path: the image file.
    :param pixel_m: side of one image pixel in metres.
    :param resolution_m: the cell side of the map (None keeps one cell per pixel); the image is
        resampled and a cell is an obstacle when any obstacle pixel covers it.
    :param threshold: grey level in ``(0, 255]``; pixels darker than it (the mean of R, G, B for
        colour, 16-bit levels scaled to 8 bits) are obstacles.
    :param origin_m: world ``(x, y)`` of the image's bottom-left corner.
    :param marker_rgb: colour of a start marker: its pixels are free and their centroid is the
        start place (the env draws the heading); None, or a colour that is absent, means no start.
    """
    path = Path(path)
    pixel_m = check_finite_scalar(pixel_m, "pixel_m", positive=True)
    res = pixel_m if resolution_m is None else check_finite_scalar(resolution_m, "resolution_m", positive=True)
    threshold = check_finite_scalar(threshold, "threshold")
    if not 0.0 < threshold <= 255.0:
        raise ValueError(f"threshold must lie in (0, 255], got {threshold}")
    grey, rgb = read_pixels(path)
    check_cells(
        resampled_shape(grey.shape[0], grey.shape[1], res / pixel_m), f"map image {str(path)!r} at {res} m per cell"
    )
    occupied = grey < threshold
    found = None if rgb is None else _marker_start(rgb, marker_rgb, pixel_m, origin_m)
    start = None
    if found is not None:
        start, marker = found
        occupied &= ~marker
    occ = _resample(occupied[::-1], res / pixel_m)
    return GridMap(occ, res, origin_m, start, name=path.stem)


def save_image_map(grid_map: GridMap, path: str | os.PathLike) -> Path:
    """Write the map as an 8-bit grey image (obstacles 0, free 255), top row = largest ``y``.

    The format follows the suffix (``.png`` or ``.pgm``). Written atomically (:func:`ism.files.write_atomic`).
    """
    path = Path(path)
    img = np.where(grid_map.occupied[::-1], 0, 255).astype(np.uint8)
    fmt = Image.registered_extensions().get(path.suffix.lower(), "PNG")
    return write_atomic(path, lambda tmp: Image.fromarray(img, mode="L").save(tmp, format=fmt))


def load_ros_map(path: str | os.PathLike, unknown_is_obstacle: bool = True) -> GridMap:
    """A map from a ROS ``map_server`` YAML file and the image it names.

    Reads ``image``, ``resolution``, ``origin`` ([x, y, yaw]; a yaw other than 0 is refused),
    ``negate``, ``occupied_thresh`` and ``free_thresh`` with map_server's rule: a pixel's
    occupancy is ``(255 - v) / 255`` (``v / 255`` when negated); above ``occupied_thresh`` is an
    obstacle, below ``free_thresh`` is free, and between is unknown, taken as an obstacle unless
    ``unknown_is_obstacle`` is False. ``mode`` ``trinary`` and ``scale`` read the same way here;
    ``raw`` is refused.
    """
    path = Path(path)
    try:
        if path.stat().st_size > MAX_YAML_BYTES:
            raise ValueError(f"it has {path.stat().st_size} bytes, more than the {MAX_YAML_BYTES} a map YAML may have")
        # safe_load builds plain data only: a tag that would build a Python object is a YAMLError.
        meta = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as err:
        raise ValueError(f"cannot read ROS map file {str(path)!r}: {yaml_problem(err)}") from err
    if not isinstance(meta, dict):
        raise ValueError(f"ROS map file {str(path)!r} must hold a mapping, got {type(meta).__name__}")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise ValueError(f"ROS map file {str(path)!r} lacks the key {key!r}")
    if meta.get("mode", "trinary") not in ("trinary", "scale"):
        raise ValueError(f"mode must be 'trinary' or 'scale' in {str(path)!r}, got {meta['mode']!r}")
    res = check_finite_scalar(meta["resolution"], "resolution")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3):
        raise ValueError(f"origin must be [x, y, yaw] in {str(path)!r}, got {origin!r}")
    ox, oy, yaw = (check_finite_scalar(v, "origin") for v in origin)
    if abs(yaw) > 1e-12:
        raise ValueError(f"origin yaw must be 0 (rotated maps are not supported), got {yaw} in {str(path)!r}")
    occ_t = check_fraction(meta.get("occupied_thresh", 0.65), "occupied_thresh")
    free_t = check_fraction(meta.get("free_thresh", 0.196), "free_thresh")
    if free_t > occ_t:
        raise ValueError(f"free_thresh must be <= occupied_thresh, got {free_t} > {occ_t} in {str(path)!r}")
    image = Path(meta["image"])
    image = image if image.is_absolute() else path.parent / image
    grey, _ = read_pixels(image)
    occupancy = grey / 255.0 if meta.get("negate", 0) else (255.0 - grey) / 255.0
    occupied = occupancy > occ_t
    if unknown_is_obstacle:
        occupied |= occupancy >= free_t
    return GridMap(occupied[::-1], res, (ox, oy), name=path.stem)


def save_ros_map(grid_map: GridMap, path: str | os.PathLike) -> Path:
    """Write ``path`` (YAML) and a PGM beside it in map_server's format (trinary, not negated)."""
    path = Path(path)
    image = save_image_map(grid_map, path.with_suffix(".pgm"))
    meta = {
        "image": image.name,
        "resolution": float(grid_map.resolution_m),
        "origin": [float(grid_map.origin_m[0]), float(grid_map.origin_m[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }
    return write_text_atomic(path, yaml.safe_dump(meta, sort_keys=False))


def _natural_key(path: Path) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


class MapFolder:
    """The maps of a folder, padded to one common shape: images loaded on demand, or ROS map files.

    A folder that holds ROS ``map_server`` YAML files (:data:`ROS_SUFFIXES`) is read through them
    (:func:`load_ros_map`: resolution, origin and thresholds from each file; the maps must share
    one resolution); the image options below then do not apply. :meth:`describe` says which.

    :param path: a folder of images (suffixes in :data:`IMAGE_SUFFIXES`) or of YAML files, sorted
        in natural order.
    :param pixel_m: side of one image pixel in metres.
    :param resolution_m: cell side of the maps (resampled as in :func:`load_image_map`).
    :param threshold: grey level below which a pixel is an obstacle.
    :param marker_rgb: start-marker colour, or None.
    :param unknown_is_obstacle: for ROS maps, whether unknown pixels are obstacles (:func:`load_ros_map`).
    :param pad: pad every map with obstacles to the common :attr:`shape` (one observation space for
        the env's ``map_dir``); False gives each map as it is, with its own shape, origin and
        resolution (the maps of ``map_sources``, :mod:`envs.sources`), and :attr:`shape` is then the
        most rows and columns of any map.
    :param files: which of the folder's maps to use, as ``[start, stop)`` of their natural order
        (``[0, 80]``: the first 80), e.g. a train or a test split; None for all.
    :raises ValueError: when the folder holds no image.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        pixel_m: float = 0.05,
        resolution_m: float = 0.1,
        threshold: float = 128.0,
        marker_rgb: tuple[int, int, int] | None = DUNGEON_MARKER_RGB,
        unknown_is_obstacle: bool = True,
        pad: bool = True,
        files: Sequence[int] | None = None,
    ) -> None:
        self.path = Path(path)
        if not isinstance(pad, bool):
            raise TypeError(f"pad must be a bool, got {pad!r}")
        self.pad = pad
        if not self.path.is_dir():
            raise ValueError(f"map_dir must be a folder of map images or ROS map files, got {str(self.path)!r}")
        self.unknown_is_obstacle = bool(unknown_is_obstacle)
        ros = self._select(
            sorted((p for p in self.path.iterdir() if p.suffix.lower() in ROS_SUFFIXES), key=_natural_key), files
        )
        #: ``"ros"`` when the folder holds ``map_server`` YAML files (each read with its own
        #: resolution, origin and thresholds; the image options do not apply), else ``"image"``.
        self.kind = "ros" if ros else "image"
        self._cache: dict[int, GridMap] = {}
        if ros:
            self.files = ros
            self._init_ros()
            return
        images = sorted((p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
        self.files = self._select(images, files)
        if not self.files:
            raise ValueError(f"map_dir {str(self.path)!r} holds no image with a suffix in {IMAGE_SUFFIXES}")
        self.pixel_m = check_finite_scalar(pixel_m, "pixel_m", positive=True)
        self.resolution_m = check_finite_scalar(resolution_m, "resolution_m", positive=True)
        self.threshold: float | None = threshold
        self.marker_rgb = marker_rgb
        factor = self.resolution_m / self.pixel_m
        sizes = []
        for f in self.files:
            try:
                with open_image(f) as im:  # reads the header only
                    check_image_header(f, im)
                    sizes.append(im.size)
            except (OSError, Image.DecompressionBombError) as err:
                raise ValueError(f"cannot read map image {str(f)!r}: {err}") from err
        #: ``(rows, cols)`` every map is padded to: the largest resampled image.
        shapes = [resampled_shape(h, w, factor) for w, h in sizes]
        self.shape = (max(r for r, _ in shapes), max(c for _, c in shapes))
        check_cells(self.shape, f"map_dir {str(self.path)!r} at {self.resolution_m} m per cell")
        self.common_origin = True  # every image map starts at (0, 0)
        #: ``(x_min, x_max, y_min, y_max)`` that holds every map of the folder.
        self.extent_m = (0.0, self.shape[1] * self.resolution_m, 0.0, self.shape[0] * self.resolution_m)

    def _select(self, found: list[Path], files: Sequence[int] | None) -> list[Path]:
        """``found[start:stop]`` for ``files = (start, stop)``, checked against what the folder holds."""
        self.selection: tuple[int, int] | None = None
        if files is None or not found:
            return found
        try:
            start, stop = (int(v) for v in files)
            ok = all(float(v) == int(v) for v in files) and 0 <= start < stop <= len(found)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(
                f"files must be [start, stop) with 0 <= start < stop <= {len(found)} (the maps of {str(self.path)!r}), "
                f"got {files!r}"
            )
        self.selection = (start, stop)
        return found[start:stop]

    def _init_ros(self) -> None:
        """Read every YAML map now: resolution and origin come from each file, so the folder's
        common geometry is known only from all of them (a ROS folder holds a handful of maps)."""
        maps = [load_ros_map(f, self.unknown_is_obstacle) for f in self.files]
        if self.pad and len({m.resolution_m for m in maps}) > 1:
            listing = ", ".join(f"{f.name}: {m.resolution_m} m" for f, m in zip(self.files, maps))
            raise ValueError(
                f"the ROS maps of map_dir {str(self.path)!r} must share one resolution (the env has one "
                f"observation space), got {listing}"
            )
        self.resolution_m = self.pixel_m = min(m.resolution_m for m in maps)  # all one, unless unpadded
        self.threshold, self.marker_rgb = None, None  # the files' own thresholds apply
        self.shape = (max(m.shape[0] for m in maps), max(m.shape[1] for m in maps))
        #: True when every map has the same origin: the maps keep their world coordinates.
        self.common_origin = len({m.origin_m for m in maps}) == 1
        self._cache = {i: self._fit(m) for i, m in enumerate(maps)}
        fitted = list(self._cache.values())
        self.extent_m = (
            min(m.extent_m[0] for m in fitted),
            max(m.extent_m[1] for m in fitted),
            min(m.extent_m[2] for m in fitted),
            max(m.extent_m[3] for m in fitted),
        )

    def _fit(self, m: GridMap) -> GridMap:
        """``m`` on the folder's common canvas of :attr:`shape` cells, padded with obstacles (as it
        is without ``pad``)."""
        if not self.pad:
            return m
        if self.kind == "image":
            return m.padded(self.shape)
        if self.common_origin:  # grown beyond the top and right edges: world coordinates stay as in the YAML
            canvas = np.ones(self.shape, dtype=bool)
            canvas[: m.shape[0], : m.shape[1]] = m.occupied
            return GridMap(canvas, m.resolution_m, m.origin_m, m.start_pose, m.name)
        # Origins differ: one frame cannot hold them all, so each map is centred at origin (0, 0), as images are.
        return GridMap(m.occupied, m.resolution_m, (0.0, 0.0), None, m.name).padded(self.shape)

    def describe(self) -> str:
        """What was read and how: the loader, the scale and the common shape (scripts print it)."""
        n, (rows, cols) = len(self), self.shape
        fitted = f"padded to {rows} x {cols} cells" if self.pad else f"each as it is, at most {rows} x {cols} cells"
        if self.selection is not None:
            fitted += f"; maps {self.selection[0]} to {self.selection[1] - 1} of the folder's natural order"
        if self.kind == "ros":
            if not self.pad:
                frame = "resolution and origin from each file"
            elif self.common_origin:
                frame = f"resolution {self.resolution_m} m, origin {self[0].origin_m} from the files"
            else:
                frame = (
                    f"resolution {self.resolution_m} m, origins differ between the files, so each map is centred "
                    "in a frame with origin (0, 0)"
                )
            return (
                f"{n} ROS map_server file(s) (YAML) in {str(self.path)!r}: {frame}; occupied/free thresholds from "
                f"each file; {fitted}"
            )
        return (
            f"{n} map image(s) in {str(self.path)!r}: pixels of {self.pixel_m} m resampled to cells of "
            f"{self.resolution_m} m, pixels darker than {self.threshold} are obstacles, origin (0, 0); {fitted}"
        )

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, index: int) -> GridMap:
        """Map ``index`` (in natural file order), padded with obstacles to :attr:`shape` (with ``pad``)."""
        if not isinstance(index, (int, np.integer)) or not -len(self) <= index < len(self):
            raise IndexError(f"map index must be an integer in [0, {len(self)}), got {index!r}")
        index = int(index) % len(self)
        if index not in self._cache:
            if self.kind == "ros":
                m = load_ros_map(self.files[index], self.unknown_is_obstacle)
            else:
                assert self.threshold is not None  # an image folder has one (a ROS folder its files')
                m = load_image_map(
                    self.files[index], self.pixel_m, self.resolution_m, self.threshold, (0.0, 0.0), self.marker_rgb
                )
            self._cache[index] = self._fit(m)
        return self._cache[index]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_cache"] = {}  # maps reload from their files
        return state

    def __repr__(self) -> str:
        return f"MapFolder({str(self.path)!r}, {len(self)} maps, shape={self.shape}, resolution_m={self.resolution_m})"
