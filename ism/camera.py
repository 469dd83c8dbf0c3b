"""A depth camera: a pinhole's cone of rays in 3-D, each read by the 2-D grid's beam model.

The paper's sensor is a Kinect; it maps a 2-D slice of its depth image. Here every pixel is a
ray of the voxel update (:func:`ism.scan3d.update_scan3d`):

* **Intrinsics** (OpenCV's pinhole): ``width`` x ``height`` pixels, focal lengths ``fx``, ``fy``
  and principal point ``cx``, ``cy`` in pixels, pixel ``(u, v)``'s centre at integer
  coordinates (``u`` to the right, ``v`` down); or a field of view (:meth:`DepthCamera.from_fov`).
* **Frames** (ROS REP 103): the camera looks along its body's ``+x``, ``+y`` to its left, ``+z``
  up. A pose is ``(x, y, z, roll, pitch, yaw)`` in metres and radians, rotated yaw about ``z``,
  then pitch about the new ``y``, then roll about the new ``x``; a positive pitch tilts the
  camera down.
* **Readings** are ranges along each pixel's ray, which :meth:`DepthCamera.depth_to_ranges`
  makes from a depth image (depth along the optical axis, as a Kinect writes it) and
  :meth:`DepthCamera.ranges_to_depth` turns back. The beam model (:class:`ism.BeamModel`) gives
  each ray its range limits, noise, max readings, short readings and ``no_return`` code; its
  noise applies to the range along the ray, which is the depth at the image centre and
  ``1 / cos`` of the ray's angle to the axis times it at the corners (at most 1.25 times with the
  Kinect's field of view), a simplification of the depth noise the device has.

:func:`kinect_depth` is the Kinect v1: 57 x 43 degrees, 0.5-4.5 m, the depth noise of
Khoshelham & Elberink (2012), ``sigma(d) = 1 mm + 1.4e-3 d^2``, and 0 for "no depth".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ism._checks import check_finite_scalar, check_positive_int
from ism.sensor import BeamModel, kinect

__all__ = ["MAX_PIXELS", "OPTICAL_FROM_BODY", "DepthCamera", "body_rotation", "camera_rotation", "kinect_depth"]

#: Pixels per image at most (a 4K image): more is a mistake in the units.
MAX_PIXELS = 3840 * 2160


def camera_rotation(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """The body-to-world rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` (REP 103's fixed-axis roll, pitch, yaw)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class DepthCamera:
    """A pinhole depth camera (the module's docstring).

    :param width: pixels per row, >= 1.
    :param height: pixel rows, >= 1.
    :param fx: horizontal focal length in pixels, > 0.
    :param fy: vertical focal length in pixels, > 0.
    :param cx: principal point's column in pixels (None: the image centre, ``(width - 1) / 2``).
    :param cy: principal point's row in pixels (None: ``(height - 1) / 2``).
    :param beam: the beam model of every ray (range limits, noise, max and short readings).
    :param name: a label for tables and plots.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float | None = None
    cy: float | None = None
    beam: BeamModel = field(default_factory=kinect)
    name: str = "depth camera"

    def __post_init__(self) -> None:
        width = check_positive_int(self.width, "width")
        height = check_positive_int(self.height, "height")
        if width * height > MAX_PIXELS:
            raise ValueError(f"width * height must be at most {MAX_PIXELS:,} pixels, got {width} x {height}")
        set_ = object.__setattr__  # frozen: the checked values are set once, here
        set_(self, "fx", check_finite_scalar(self.fx, "fx", positive=True))
        set_(self, "fy", check_finite_scalar(self.fy, "fy", positive=True))
        cx = (width - 1) / 2.0 if self.cx is None else check_finite_scalar(self.cx, "cx")
        cy = (height - 1) / 2.0 if self.cy is None else check_finite_scalar(self.cy, "cy")
        set_(self, "cx", cx)
        set_(self, "cy", cy)
        if not isinstance(self.beam, BeamModel):
            raise TypeError(f"beam must be an ism.BeamModel, got {type(self.beam).__name__}")
        # The pixel rays in the camera's frame, made once: every pose only rotates them.
        u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
        rays = np.stack([np.ones(u.size), -(u.ravel() - cx) / self.fx, -(v.ravel() - cy) / self.fy], axis=1)
        norm = np.sqrt((rays * rays).sum(axis=1))
        set_(self, "_rays", rays / norm[:, None])
        set_(self, "_cos_axis", 1.0 / norm)  # the cosine of each ray's angle to the optical axis

    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        hfov_rad: float,
        vfov_rad: float | None = None,
        beam: BeamModel | None = None,
        name: str = "depth camera",
    ) -> DepthCamera:
        """The camera of ``width`` x ``height`` pixels whose image spans ``hfov_rad`` across (edge to
        edge) and ``vfov_rad`` down (None: square pixels, ``fy = fx``)."""
        hfov = check_finite_scalar(hfov_rad, "hfov_rad", positive=True)
        if not hfov < math.pi:
            raise ValueError(f"hfov_rad must be in (0, pi) (a pinhole), got {hfov_rad}")
        w = check_positive_int(width, "width")
        h = check_positive_int(height, "height")
        fx = (w / 2.0) / math.tan(hfov / 2.0)
        if vfov_rad is None:
            fy = fx
        else:
            vfov = check_finite_scalar(vfov_rad, "vfov_rad", positive=True)
            if not vfov < math.pi:
                raise ValueError(f"vfov_rad must be in (0, pi) (a pinhole), got {vfov_rad}")
            fy = (h / 2.0) / math.tan(vfov / 2.0)
        return cls(w, h, fx, fy, beam=kinect() if beam is None else beam, name=name)

    @property
    def n_rays(self) -> int:
        """Pixels, one ray each, in row-major order (row ``v``, then column ``u``)."""
        return self.width * self.height

    @property
    def rays(self) -> np.ndarray:
        """Each pixel's unit ray in the camera's frame, ``(n_rays, 3)``, row-major (a copy)."""
        return self._rays.copy()  # type: ignore[attr-defined]

    def directions(self, pose: npt.ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
        """Each pixel's unit ray in the world at ``pose`` ``(x, y, z, roll, pitch, yaw)``, ``(n_rays, 3)``
        (into ``out``, float64 ``(n_rays, 3)``, where given)."""
        p = _check_pose6(pose)
        return self.world_rays(camera_rotation(p[3], p[4], p[5]), out)

    def world_rays(self, rotation: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Each pixel's unit ray in the world under the body-to-world ``rotation`` (3 x 3; a
        camera's optical frame: :func:`body_rotation`), ``(n_rays, 3)``, into ``out`` where given."""
        return np.matmul(self._rays, np.asarray(rotation, dtype=np.float64).T, out=out)  # type: ignore[attr-defined]

    def depth_to_ranges(self, depth_m: npt.ArrayLike) -> np.ndarray:
        """A depth image (``(height, width)``, depth along the optical axis) as ranges along each
        pixel's ray, row-major; a pixel holding no depth (NaN, inf or the beam's ``no_return``
        code) is a max reading (``inf``)."""
        d = np.asarray(depth_m, dtype=np.float64)
        if d.shape != (self.height, self.width):
            raise ValueError(
                f"depth_m must be an image of shape (height, width) = {(self.height, self.width)}, got {d.shape}"
            )
        ranges = self.beam.normalize_readings(d.ravel(), name="depth_m")  # refuses negatives; no depth -> inf
        return ranges / self._cos_axis  # type: ignore[attr-defined]

    def ranges_to_depth(self, ranges_m: npt.ArrayLike) -> np.ndarray:
        """Ranges along each pixel's ray as the depth image ``(height, width)`` a device writes
        (max readings as NaN)."""
        z = self.beam.normalize_readings(ranges_m, self.n_rays)
        depth = np.where(np.isinf(z), np.nan, z * self._cos_axis)  # type: ignore[attr-defined]
        return depth.reshape(self.height, self.width)


#: The optical frame's axes in the body's (x right, y down, z forward, as a depth image and the
#: TUM RGB-D poses are given) to REP 103's (x forward, y left, z up): ``R_body = R_optical @ OPTICAL_FROM_BODY``.
OPTICAL_FROM_BODY = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def body_rotation(optical_rotation: npt.ArrayLike) -> np.ndarray:
    """The body-to-world rotation of a camera whose optical frame's rotation to the world is
    ``optical_rotation`` (3 x 3), for :meth:`DepthCamera.world_rays`."""
    r = np.asarray(optical_rotation, dtype=np.float64)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"optical_rotation must be a finite 3 x 3 rotation, got shape {r.shape}")
    return r @ OPTICAL_FROM_BODY


def _check_pose6(pose: npt.ArrayLike) -> np.ndarray:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise ValueError(
            f"pose must be (x, y, z, roll, pitch, yaw), six finite numbers (metres, radians), got {pose!r}"
        )
    return p


def kinect_depth(width: int = 64, height: int = 48, max_range_m: float = 4.5, **overrides: object) -> DepthCamera:
    """The Kinect v1 as a depth camera of ``width`` x ``height`` pixels: 57 x 43 degrees, the beam
    model of :func:`ism.kinect` (0.5 m to ``max_range_m``, ``sigma(d) = 1 mm + 1.4e-3 d^2`` after
    Khoshelham & Elberink 2012, 0 for "no depth"); ``overrides`` go to the beam model."""
    beam = kinect(n_rays=check_positive_int(width, "width") * check_positive_int(height, "height"),
                  max_range_m=max_range_m, **overrides)  # fmt: skip
    return DepthCamera.from_fov(width, height, math.radians(57.0), math.radians(43.0), beam, name="kinect")
