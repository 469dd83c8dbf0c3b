"""Observation wrappers for learning: an egocentric uint8 crop of the belief for SB3's CnnPolicy.

Which wrapper goes with which SB3 policy:

- no wrapper (``Dict`` of the float map and the pose): ``MultiInputPolicy`` with
  ``policy_kwargs=dict(normalize_images=False)``, so the float map goes through a CNN as it is;
- :class:`EgocentricCrop` (``Box`` uint8, channels first): ``CnnPolicy`` (NatureCNN needs a
  crop of at least 36 x 36);
- :class:`EgocentricCrop` with ``keep_pose=True`` (``Dict`` of the crop and the pose):
  ``MultiInputPolicy`` with the default image normalisation.

:class:`EgocentricCropVector` is the same crop over a ``gymnasium.vector.VectorEnv`` (one trail per
slot, the terminal observations of ``SAME_STEP`` autoresets cropped too). Both call one numba
kernel, :func:`egocentric_crop` (:func:`egocentric_crop_batch` for a batch), and with
``overview=k`` a second, :func:`egocentric_overview` (:func:`egocentric_overview_batch`), for the
coarse layers of ``k`` x ``k`` cells a pixel that follow the crop's.
"""

from __future__ import annotations

import math
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space
from numba import njit, prange

from envs.maps import MapFrame
from ism._checks import check_fraction, check_positive_int

__all__ = [
    "CropSettings",
    "EgocentricCrop",
    "EgocentricCropVector",
    "ObservationCrop",
    "crop_into",
    "egocentric_crop",
    "egocentric_crop_batch",
    "egocentric_overview",
    "egocentric_overview_batch",
]

_MIN_CNN_SIDE = 36


@njit(cache=True, nogil=True)
def _crop_frame(
    pose: np.ndarray, origin_x_m: float, origin_y_m: float, resolution_m: float, rotate: bool
) -> tuple[float, float, float, float]:
    """The robot's position in cell units, ``(base_x, base_y)``, and the cosine and sine of the
    crop's up direction (the heading, or ``pi / 2`` without ``rotate``): the frame both kernels sample in."""
    # np.float64, not float(): numba's float() keeps a float32 as float32, and atan2 would then run in
    # single precision (atan2f), unlike the Python floats of the NumPy crop.
    x, y = np.float64(pose[0]), np.float64(pose[1])
    c, s = np.float64(pose[2]), np.float64(pose[3])
    heading = math.atan2(s, c) if rotate else 0.5 * math.pi
    return (x - origin_x_m) / resolution_m, (y - origin_y_m) / resolution_m, math.cos(heading), math.sin(heading)


@njit(cache=True, nogil=True)
def egocentric_crop(
    belief: np.ndarray,
    pose: np.ndarray,
    origin_x_m: float,
    origin_y_m: float,
    resolution_m: float,
    rotate: bool,
    outside: int,
    visited: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write the egocentric crop of one belief into ``out`` (see :class:`EgocentricCrop`); allocates nothing.

    Channel 0 is ``rint(255 p)`` of the cell each pixel falls in (``outside`` beyond the map). With
    two channels in ``out``, the robot's current cell is first marked in ``visited`` and channel 1
    is 255 on visited cells, 0 elsewhere; with one channel ``visited`` is neither read nor written.

    The arithmetic is that of the former NumPy crop, operation for operation, so the pixels are
    the same bit for bit: the heading is ``atan2(sin, cos)`` of the pose (``pi / 2`` without
    ``rotate``), the sample point of pixel ``(i, j)`` is ``base + ahead * cos + right * sin`` in
    float64 with ``ahead = size // 2 - i`` and ``right = j - size // 2``, and the occupancy product
    ``p * 255`` is taken in the belief's own dtype (float32 for the env's map, as NumPy does for a
    float32 array times a Python float), then rounded half to even.

    :param belief: occupancy probabilities ``(rows, cols)``, row 0 at the map's lower edge (float32).
    :param pose: ``(x_m, y_m, cos heading, sin heading)``.
    :param origin_x_m: world x of the outer corner of cell ``(0, 0)``.
    :param origin_y_m: world y of the outer corner of cell ``(0, 0)``.
    :param resolution_m: cell side in metres.
    :param rotate: turn the crop with the heading (heading up, row 0 ahead); otherwise +y is up.
    :param outside: occupancy pixel value beyond the map, 0-255.
    :param visited: bool ``(rows, cols)``, the cells visited this episode; updated in place.
    :param out: uint8 ``(channels, size, size)`` with 1 (occupancy) or 2 (and trail) channels; overwritten.
    """
    base_x, base_y, ch, sh = _crop_frame(pose, origin_x_m, origin_y_m, resolution_m, rotate)
    rows, cols = belief.shape
    size = out.shape[1]
    half = float(size // 2)
    trail = out.shape[0] == 2
    if trail:
        # The robot's own pixel samples exactly (base_x, base_y), so its cell is in the trail at once.
        cr, cc = math.floor(base_y), math.floor(base_x)
        if 0 <= cr < rows and 0 <= cc < cols:
            visited[cr, cc] = True
    scale = np.float32(255.0)  # exact in float32: the product keeps the belief's dtype, as in NumPy
    for i in range(size):
        ahead = half - float(i)
        for j in range(size):
            right = float(j) - half
            # Ahead is the heading, right is the heading turned by -90 degrees; same order of operations
            # as the NumPy expression, so the same float64 roundings and the same floors.
            gx = base_x + ahead * ch + right * sh
            gy = base_y + ahead * sh - right * ch
            col, row = math.floor(gx), math.floor(gy)
            if 0 <= row < rows and 0 <= col < cols:
                v = np.rint(belief[row, col] * scale)
                # A belief lies in [0, 1]; the clamp only keeps the uint8 conversion defined.
                out[0, i, j] = 0 if v < 0.0 else (255 if v > 255.0 else np.uint8(v))
                if trail:
                    out[1, i, j] = 255 if visited[row, col] else 0
            else:
                out[0, i, j] = outside
                if trail:
                    out[1, i, j] = 0


@njit(cache=True, nogil=True, parallel=True)
def egocentric_crop_batch(
    beliefs: np.ndarray,
    poses: np.ndarray,
    frames: np.ndarray,
    windows: np.ndarray,
    rotate: bool,
    outside: int,
    visited: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`egocentric_crop` of every slot of a batch, slots in parallel; allocates nothing.

    numba's OpenMP threading layer is not fork-safe: call this in the process that owns the batch,
    not in forked workers (SB3's SubprocVecEnv); a single env there uses :func:`egocentric_crop`.

    :param beliefs: ``(N, rows, cols)`` probabilities (a vector env's ``obs["map"][:, 0]``).
    :param poses: ``(N, 4)`` poses ``(x_m, y_m, cos, sin)``.
    :param frames: float64 ``(N, 3)``, each slot's map origin ``(x_m, y_m)`` and cell side.
    :param windows: int64 ``(N, 4)``, each slot's map in the canvas: ``(top, left, rows, cols)``
        (``(0, 0, rows, cols)`` when the map is the whole canvas). The crop reads that map alone.
    :param rotate: turn each crop with its heading.
    :param outside: occupancy pixel value beyond the map, 0-255.
    :param visited: bool ``(N, rows, cols)``, one trail per slot; updated in place.
    :param out: uint8 ``(N, channels, size, size)``; overwritten.
    """
    for n in prange(beliefs.shape[0]):
        top, left, rows, cols = windows[n, 0], windows[n, 1], windows[n, 2], windows[n, 3]
        egocentric_crop(
            beliefs[n, top : top + rows, left : left + cols],
            poses[n],
            frames[n, 0],
            frames[n, 1],
            frames[n, 2],
            rotate,
            outside,
            visited[n, top : top + rows, left : left + cols],
            out[n],
        )


@njit(cache=True, nogil=True)
def egocentric_overview(
    belief: np.ndarray,
    pose: np.ndarray,
    origin_x_m: float,
    origin_y_m: float,
    resolution_m: float,
    rotate: bool,
    outside: int,
    spacing: int,
    visited: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write the coarse egocentric layers (``overview=spacing`` of :class:`EgocentricCrop`) into ``out``.

    The same square as :func:`egocentric_crop`, turned and centred the same way, but each pixel
    covers ``spacing`` x ``spacing`` cells: it is the mean of ``spacing**2`` samples, one at the
    centre of each cell-sized sub-square (the sample points of a crop with pixels one cell apart, so
    ``spacing=1`` gives the crop's pixels, up to the rounding of a tie). Channel 0 is ``rint`` of the
    mean of ``255 p`` (``outside`` for a sample beyond the map), in float64; with two channels in
    ``out``, channel 1 is 255 where any sample falls in a visited cell. ``visited`` is only read:
    :func:`egocentric_crop` marks the robot's cell first. Allocates nothing.

    :param spacing: cells per pixel side, >= 1.
    :param out: uint8 ``(channels, size, size)`` with 1 (occupancy) or 2 (and trail) channels; overwritten.

    The other parameters are those of :func:`egocentric_crop`.
    """
    base_x, base_y, ch, sh = _crop_frame(pose, origin_x_m, origin_y_m, resolution_m, rotate)
    rows, cols = belief.shape
    size = out.shape[1]
    half = float(size // 2)
    trail = out.shape[0] == 2
    step = float(spacing)
    centre = 0.5 * (step - 1.0)
    n = float(spacing * spacing)
    for i in range(size):
        ahead = half - float(i)
        for j in range(size):
            right = float(j) - half
            total = 0.0
            seen = False
            # Sub-row a runs from the square's far edge towards the robot, sub-column b from left to right;
            # the sums run in this order in the oracle too, so the roundings agree.
            for a in range(spacing):
                sub_ahead = ahead * step + (centre - float(a))
                for b in range(spacing):
                    sub_right = right * step + (float(b) - centre)
                    gx = base_x + sub_ahead * ch + sub_right * sh
                    gy = base_y + sub_ahead * sh - sub_right * ch
                    col, row = math.floor(gx), math.floor(gy)
                    if 0 <= row < rows and 0 <= col < cols:
                        total = total + np.float64(belief[row, col]) * 255.0
                        if trail and visited[row, col]:
                            seen = True
                    else:
                        total = total + float(outside)
            v = np.rint(total / n)
            out[0, i, j] = 0 if v < 0.0 else (255 if v > 255.0 else np.uint8(v))
            if trail:
                out[1, i, j] = 255 if seen else 0


@njit(cache=True, nogil=True, parallel=True)
def egocentric_overview_batch(
    beliefs: np.ndarray,
    poses: np.ndarray,
    frames: np.ndarray,
    windows: np.ndarray,
    rotate: bool,
    outside: int,
    spacing: int,
    visited: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`egocentric_overview` of every slot of a batch, slots in parallel (as :func:`egocentric_crop_batch`)."""
    for n in prange(beliefs.shape[0]):
        top, left, rows, cols = windows[n, 0], windows[n, 1], windows[n, 2], windows[n, 3]
        egocentric_overview(
            beliefs[n, top : top + rows, left : left + cols],
            poses[n],
            frames[n, 0],
            frames[n, 1],
            frames[n, 2],
            rotate,
            outside,
            spacing,
            visited[n, top : top + rows, left : left + cols],
            out[n],
        )


def _image_space(size: object, trail: bool, overview: object) -> tuple[int, int, spaces.Box]:
    """The checked crop side and overview spacing, and the uint8 image space of one crop."""
    side = check_positive_int(size, "size")
    if side < _MIN_CNN_SIDE:
        raise ValueError(f"size must be >= {_MIN_CNN_SIDE} cells (SB3's NatureCNN), got {size}")
    if not isinstance(overview, (int, np.integer)) or isinstance(overview, (bool, np.bool_)) or overview < 0:
        raise ValueError(f"overview must be 0 (none) or a positive integer of cells per pixel, got {overview!r}")
    layers = 2 if trail else 1
    return side, int(overview), spaces.Box(0, 255, (2 * layers if overview else layers, side, side), np.uint8)


class CropSettings:
    """The settings every crop wrapper holds (the single env's, the vector env's, a team's), checked
    and set by :meth:`set_crop_settings`."""

    size: int
    overview: int
    rotate: bool
    trail: bool
    keep_pose: bool
    #: The occupancy shown beyond the map, as a uint8 level.
    outside: int

    def set_crop_settings(
        self, size: object, rotate: object, trail: object, outside: object, keep_pose: object, overview: object
    ) -> spaces.Box:
        """Check the settings and set them; the uint8 space of one crop."""
        self.size, self.overview, image = _image_space(size, bool(trail), overview)
        self.rotate, self.trail, self.keep_pose = bool(rotate), bool(trail), bool(keep_pose)
        self.outside = round(255.0 * check_fraction(outside, "outside"))
        return image


def crop_into(
    belief: np.ndarray,
    pose: np.ndarray,
    frame: MapFrame,
    rotate: bool,
    outside: int,
    overview: int,
    visited: np.ndarray,
    image: np.ndarray,
) -> None:
    """One slot's crop, then its overview layers (with ``overview``), into ``image``: of the map
    that ``frame`` places in the canvas ``belief``."""
    layers = image.shape[0] // 2 if overview else image.shape[0]
    window = frame.window
    own, trail = belief[window], visited[window]
    ox, oy, res = frame.origin_m[0], frame.origin_m[1], frame.resolution_m
    egocentric_crop(own, pose, ox, oy, res, rotate, outside, trail, image[:layers])
    if overview:
        egocentric_overview(own, pose, ox, oy, res, rotate, outside, overview, trail, image[layers:])


def _check_dict_space(space: gym.Space, what: str) -> None:
    if not {"map", "pose"} <= set(getattr(space, "spaces", {})):
        raise TypeError(f"{what} must have the Dict observation of envs.ActiveMappingEnv ('map' and 'pose')")


class ObservationCrop(CropSettings):
    """:class:`EgocentricCrop`'s crop of one robot's raw observations, for code that crops for
    itself outside the env's wrappers: an agent on a single env, or on a team's robot
    (:class:`envs.unwrapped.RobotSeat`). The pixels, the trail and the settings are
    :class:`EgocentricCrop`'s (which is this crop as a wrapper).

    :param env: what the observations come from, stating its ``observation_space`` (the ``Dict``
        of ``"map"`` and ``"pose"``) and its map's geometry (:func:`frame_of`): an
        :class:`envs.ActiveMappingEnv` or a :class:`envs.unwrapped.RobotSeat`.
    :param size, rotate, trail, outside, keep_pose, overview: :class:`EgocentricCrop`'s.
    """

    def __init__(
        self,
        env: Any,
        size: int = 48,
        rotate: bool = True,
        trail: bool = True,
        outside: float = 1.0,
        keep_pose: bool = False,
        overview: int = 0,
    ) -> None:
        self._set_crop(env, env.observation_space, size, rotate, trail, outside, keep_pose, overview)

    def _set_crop(
        self,
        base: Any,
        space: gym.Space,
        size: object,
        rotate: object,
        trail: object,
        outside: object,
        keep_pose: object,
        overview: object,
    ) -> None:
        _check_dict_space(space, "env")
        image = self.set_crop_settings(size, rotate, trail, outside, keep_pose, overview)
        self._image_shape = image.shape
        self._base: Any = base  # an ActiveMappingEnv, a RobotSeat, or any env that states its map geometry
        dict_space = cast(spaces.Dict, space)
        self._shape = tuple(cast(spaces.Box, dict_space["map"]).shape[1:])
        self.observation_space: gym.Space = (
            spaces.Dict({"image": image, "pose": dict_space["pose"]}) if self.keep_pose else image
        )
        self._visited = np.zeros(self._shape, dtype=bool)

    def clear_trail(self) -> None:
        """Forget the visited cells (done at every reset of the wrapper; an agent calls it at its own)."""
        self._visited[:] = False

    def observation(self, observation: dict) -> Any:
        """The crop (and the pose, with ``keep_pose``) of one raw observation."""
        # A fresh array on every call: gymnasium's checker demands it and callers may keep the crop.
        image = np.empty(self._image_shape, np.uint8)
        crop_into(
            observation["map"][0],
            observation["pose"],
            frame_of(self._base),
            self.rotate,
            self.outside,
            self.overview,
            self._visited,
            image,
        )
        if self.keep_pose:
            return {"image": image, "pose": observation["pose"].copy()}
        return image


class EgocentricCrop(ObservationCrop, gym.ObservationWrapper):
    """A square crop of the belief centred on the robot, as uint8 channels-first image.

    Channels: ``occupancy`` (``round(255 p)``; beyond the map ``outside``), then, with
    ``trail=True``, the cells the robot's centre has visited this episode (255). With
    ``rotate=True`` the crop turns with the robot so that its heading points up (row 0 is ahead);
    otherwise +y points up. Pixel ``(size // 2, size // 2)`` is the robot's position; pixels are
    one cell apart and take the value of the cell they fall in.

    With ``overview=k`` (k >= 1) the same channels follow again, coarse: the same square turned
    and centred the same way, but with pixels ``k`` cells apart, each the mean of the ``k`` x ``k``
    cells it covers (:func:`egocentric_overview`; its trail channel is 255 where any of them was
    visited). The image then shows ``k`` times as far, so rooms beyond the fine crop stay in view:
    with ``size=48, overview=4`` the fine layers reach 24 cells from the robot, the coarse 96.

    :param env: an :class:`envs.ActiveMappingEnv` (or a wrapper of one).
    :param size: side of the crop in cells, >= 36 so that SB3's NatureCNN fits.
    :param rotate: turn the crop with the robot's heading.
    :param trail: add the trail channel.
    :param outside: occupancy shown beyond the map, in ``[0, 1]`` (1: walls).
    :param keep_pose: return ``{"image": crop, "pose": pose}`` instead of the crop alone.
    :param overview: 0 (none), or the cells per pixel side of the coarse layers that follow the crop's.
    """

    def __init__(
        self,
        env: gym.Env,
        size: int = 48,
        rotate: bool = True,
        trail: bool = True,
        outside: float = 1.0,
        keep_pose: bool = False,
        overview: int = 0,
    ) -> None:
        gym.ObservationWrapper.__init__(self, env)
        self._set_crop(env.unwrapped, env.observation_space, size, rotate, trail, outside, keep_pose, overview)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        self.clear_trail()
        return super().reset(seed=seed, options=options)


def frame_of(env: Any) -> MapFrame:
    """Where the map of ``env``'s episode lies in its observation and in the world: its own
    :attr:`envs.ActiveMappingEnv.frame`, or for any other env that states its map geometry
    (``origin_m``, ``resolution_m``, ``map_shape``), a map that fills the observation."""
    if hasattr(env, "frame"):
        return env.frame
    if not all(hasattr(env, name) for name in ("origin_m", "resolution_m", "map_shape")):
        raise TypeError(f"cannot read the map geometry (origin_m, resolution_m, map_shape) of {env!r}")
    rows, cols = env.map_shape
    ox, oy = (float(v) for v in env.origin_m)
    return MapFrame(0, 0, int(rows), int(cols), (ox, oy), float(env.resolution_m))


def _frame_at(frames: np.ndarray, windows: np.ndarray, i: int) -> MapFrame:
    """Slot ``i``'s :class:`envs.MapFrame` from the arrays of :meth:`_VectorFrames.arrays`."""
    top, left, rows, cols = (int(v) for v in windows[i])
    return MapFrame(top, left, rows, cols, (float(frames[i, 0]), float(frames[i, 1])), float(frames[i, 2]))


class _VectorFrames:
    """Each slot's :class:`envs.core.MapFrame` as the batch kernels take them: ``frames`` float64
    ``(N, 3)`` and ``windows`` int64 ``(N, 4)``, read at every call where episodes may differ.

    A batched env states them in its simulator (:meth:`envs.core.Simulator.frame_arrays`); a vector
    env of single envs (Sync/AsyncVectorEnv) is asked slot by slot (``get_attr("frame")``), once
    when every episode has the one geometry of its settings, else at every call.
    """

    def __init__(self, env: VectorEnv) -> None:
        self.base: Any = env.unwrapped
        self.sim = getattr(self.base, "sim", None)
        self._fixed: tuple[np.ndarray, np.ndarray] | None = None
        self.mixed = True
        if self.sim is None:
            if not hasattr(self.base, "get_attr"):
                raise TypeError(f"cannot read the map geometry of {self.base!r}")
            self.mixed = any(getattr(c, "map_sources", None) is not None for c in self.base.get_attr("config"))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(frames, windows)`` of every slot now (their episodes must have started)."""
        if self.sim is not None:
            return self.sim.frame_arrays()
        if self._fixed is not None:
            return self._fixed
        asked = self._asked(list(self.base.get_attr("frame")))
        if not self.mixed:
            self._fixed = asked
        return asked

    @staticmethod
    def _asked(frames: list[MapFrame]) -> tuple[np.ndarray, np.ndarray]:
        f = np.array([(fr.origin_m[0], fr.origin_m[1], fr.resolution_m) for fr in frames], dtype=np.float64)
        w = np.array([(fr.top, fr.left, fr.rows, fr.cols) for fr in frames], dtype=np.int64)
        return f, w


class EgocentricCropVector(CropSettings, VectorWrapper):
    """:class:`EgocentricCrop` over a vector env: every slot cropped by one numba call, one trail per slot.

    The options, pixels and observation (``Box`` uint8 ``(channels, size, size)``, or
    ``{"image", "pose"}`` with ``keep_pose``) are those of :class:`EgocentricCrop`, batched with
    ``gymnasium.vector.utils.batch_space``. Slot ``i`` shows what a single
    ``EgocentricCrop(env_i)`` would show if it were reset whenever its episode ends.

    Trails follow the wrapped env's ``metadata["autoreset_mode"]`` (Gymnasium's default, NEXT_STEP,
    when absent):

    - ``SAME_STEP``: a step that ends slot ``i``'s episode returns its reset observation, and
      ``info["final_obs"][i]`` holds the last observation of the ended episode. That one is cropped
      first, with the slot's old trail, and replaces the raw one in the info (so SB3's
      ``terminal_observation`` is a crop); the trail is then cleared and the reset observation
      cropped with the new one.
    - ``NEXT_STEP``: a step that ends an episode returns its last observation (cropped with the
      old trail); the next step resets that slot, and its trail is cleared before that crop.
    - ``DISABLED``: episodes are reset only by the caller.

    ``reset()`` clears every trail; ``reset(options={"reset_mask": mask})`` clears the masked
    slots' trails only.

    The batch is cropped by :func:`egocentric_crop_batch` (``parallel=True``): keep this wrapper in
    the main process, not in forked workers.

    :param env: a vector env with the ``Dict`` observation of :class:`envs.ActiveMappingEnv`
        batched (``"map"`` float32 ``(N, 1, rows, cols)``, ``"pose"`` ``(N, 4)``), e.g. a
        ``SyncVectorEnv`` of ``exactmap/`` envs.
    :param size: side of the crop in cells, >= 36 so that SB3's NatureCNN fits.
    :param rotate: turn each crop with its robot's heading.
    :param trail: add the trail channel.
    :param outside: occupancy shown beyond the map, in ``[0, 1]`` (1: walls).
    :param keep_pose: return ``{"image": crops, "pose": poses}`` instead of the crops alone.
    :param overview: 0 (none), or the cells per pixel side of the coarse layers (:class:`EgocentricCrop`).
    """

    def __init__(
        self,
        env: VectorEnv,
        size: int = 48,
        rotate: bool = True,
        trail: bool = True,
        outside: float = 1.0,
        keep_pose: bool = False,
        overview: int = 0,
    ) -> None:
        super().__init__(env)  # refuses anything that is not a VectorEnv
        single = cast(spaces.Dict, env.single_observation_space)
        _check_dict_space(single, "env")
        raw_mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        try:
            self.autoreset_mode = raw_mode if isinstance(raw_mode, AutoresetMode) else AutoresetMode(raw_mode)
        except ValueError:
            raise ValueError(
                f"env.metadata['autoreset_mode'] must be one of {[m.value for m in AutoresetMode]}, got {raw_mode!r}"
            ) from None
        image = self.set_crop_settings(size, rotate, trail, outside, keep_pose, overview)
        self._image_shape = image.shape
        self._frames = _VectorFrames(env)
        self._shape = tuple(cast(spaces.Box, single["map"]).shape[1:])
        self.single_observation_space = (
            spaces.Dict({"image": image, "pose": single["pose"]}) if self.keep_pose else image
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        # One trail per slot (also without the trail channel, so that the kernels see one layout).
        self._visited = np.zeros((self.num_envs, *self._shape), dtype=bool)
        # NEXT_STEP: the slots whose episode ended in the last step, reset by the next one.
        self._pending_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Reset the wrapped env; clear every trail, or only those of ``options["reset_mask"]``."""
        # Read before the wrapped reset: Sync/AsyncVectorEnv pop "reset_mask" out of the options dict.
        mask = None if options is None else options.get("reset_mask")
        obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]  # VectorEnv takes a list too
        # Trails change only after the wrapped reset succeeded, so a rejected reset leaves them as they were.
        if mask is None:
            self._visited[:] = False
            self._pending_reset[:] = False
        else:
            mask = np.asarray(mask, dtype=bool)
            self._visited[mask] = False
            self._pending_reset[mask] = False
        return self.observations(obs), info

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step the wrapped env and crop its observations (and, with SAME_STEP, the final ones)."""
        # The frames of the episodes this step may end (a reset in the step moves them).
        before = self._frames.arrays() if self.autoreset_mode == AutoresetMode.SAME_STEP else None
        obs, rewards, terminations, truncations, info = self.env.step(actions)
        ended = np.logical_or(terminations, truncations)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            # This step reset the slots that ended in the last one: their observation opens an episode.
            self._visited[self._pending_reset] = False
            self._pending_reset = ended
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            if "final_obs" in info:
                assert before is not None
                info = {**info, "final_obs": self._crop_final_obs(info, *before)}
            self._visited[ended] = False
        return self.observations(obs), rewards, terminations, truncations, info

    def observations(self, observations: dict[str, np.ndarray]) -> Any:
        """The crops (and poses, with ``keep_pose``) of a batch of observations; updates the trails."""
        images = np.empty((self.num_envs, *self._image_shape), dtype=np.uint8)
        beliefs, poses = observations["map"][:, 0], observations["pose"]
        frames, windows = self._frames.arrays()
        layers = self._image_shape[0] // 2 if self.overview else self._image_shape[0]
        egocentric_crop_batch(
            beliefs, poses, frames, windows, self.rotate, self.outside, self._visited, images[:, :layers]
        )
        if self.overview:
            egocentric_overview_batch(
                beliefs,
                poses,
                frames,
                windows,
                self.rotate,
                self.outside,
                self.overview,
                self._visited,
                images[:, layers:],
            )
        if self.keep_pose:
            return {"image": images, "pose": np.array(observations["pose"], copy=True)}
        return images

    def _crop_final_obs(self, info: dict[str, Any], frames: np.ndarray, windows: np.ndarray) -> np.ndarray:
        """``info["final_obs"]`` with each present observation cropped with its slot's current (old)
        trail, in the frame its episode had (``frames`` and ``windows`` of :meth:`_VectorFrames.arrays`).

        Gymnasium's convention: an object array of one single observation per slot, ``None`` for
        slots whose episode did not end, and the mask ``info["_final_obs"]``.
        """
        final = info["final_obs"]
        mask = info.get("_final_obs")
        present = [o is not None for o in final] if mask is None else np.asarray(mask, dtype=bool)
        cropped = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(present):
            image = np.empty(self._image_shape, dtype=np.uint8)
            crop_into(
                final[i]["map"][0],
                final[i]["pose"],
                _frame_at(frames, windows, int(i)),
                self.rotate,
                self.outside,
                self.overview,
                self._visited[i],
                image,
            )
            cropped[i] = {"image": image, "pose": np.array(final[i]["pose"], copy=True)} if self.keep_pose else image
        return cropped
