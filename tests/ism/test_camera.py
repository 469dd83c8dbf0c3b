"""The depth camera: its rays span its field of view, poses turn them as REP 103 says, depth images
and ranges convert both ways, and a camera facing a wall sees the wall's depth."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ism
from ism.camera import DepthCamera, camera_rotation, kinect_depth
from ism.grid3d import OccupancyGrid3D
from ism.raycast3d import cast_ranges3d


def test_the_rays_span_the_field_of_view_and_the_centre_looks_ahead():
    cam = DepthCamera.from_fov(5, 3, math.radians(60.0), math.radians(40.0))
    rays = cam.rays.reshape(3, 5, 3)
    np.testing.assert_allclose(rays[1, 2], (1.0, 0.0, 0.0), atol=1e-15)  # the centre pixel
    np.testing.assert_allclose(np.linalg.norm(cam.rays, axis=1), 1.0, atol=1e-15)
    # The image's edges (half a pixel beyond the outer centres) lie at half the field of view.
    edge_u = (-0.5 - cam.cx) / cam.fx
    edge_v = (-0.5 - cam.cy) / cam.fy
    assert math.atan(-edge_u) == pytest.approx(math.radians(30.0), abs=1e-12)
    assert math.atan(-edge_v) == pytest.approx(math.radians(20.0), abs=1e-12)
    assert rays[0, 0, 1] > 0 and rays[0, 0, 2] > 0  # pixel (0, 0): top left, so +y (left) and +z (up)


def test_poses_turn_the_rays_as_rep_103_says():
    for roll, pitch, yaw in np.random.default_rng(0).uniform(-3, 3, (10, 3)):
        r = camera_rotation(roll, pitch, yaw)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0)
    cam = DepthCamera.from_fov(3, 3, math.radians(50.0))
    ahead = lambda pose: cam.directions(pose)[4]  # noqa: E731  (the centre pixel)
    np.testing.assert_allclose(ahead((0, 0, 0, 0, 0, math.pi / 2)), (0, 1, 0), atol=1e-15)  # yaw turns left
    down = ahead((0, 0, 0, 0, 0.3, 0))
    assert down[2] == pytest.approx(-math.sin(0.3))  # a positive pitch tilts the camera down
    rolled = cam.directions((0, 0, 0, math.pi / 2, 0, 0))[1]  # pixel (0, 1): the top row's middle
    assert rolled[1] < 0 and abs(rolled[2]) < 1e-12  # rolled left by 90 deg, "up" in the image points right


def test_depth_images_and_ranges_convert_both_ways():
    cam = kinect_depth(8, 6)
    depth = np.random.default_rng(1).uniform(0.6, 4.0, (6, 8))
    depth[2, 3] = 0.0  # the Kinect's "no depth"
    ranges = cam.depth_to_ranges(depth)
    assert math.isinf(ranges[2 * 8 + 3]) and np.all(ranges[np.isfinite(ranges)] >= depth.ravel()[np.isfinite(ranges)])
    back = cam.ranges_to_depth(ranges)
    assert math.isnan(back[2, 3])
    np.testing.assert_allclose(np.nan_to_num(back), np.where(depth == 0.0, 0.0, depth), rtol=1e-14)


def test_a_camera_facing_a_wall_sees_the_walls_depth_everywhere():
    grid = OccupancyGrid3D((20, 40, 40), 0.1)
    truth = np.zeros(grid.shape, bool)
    truth[:, :, 30] = True  # a wall whose face is the plane x = 3.0
    cam = kinect_depth(16, 12)
    pose = (0.55, 2.0, 1.0, 0.0, 0.0, 0.0)
    ranges = cast_ranges3d(truth, grid, pose[:3], cam.directions(pose), cam.beam.z_max_m)
    np.testing.assert_allclose(cam.ranges_to_depth(ranges), 3.0 - 0.55, atol=1e-9)


def test_the_kinect_preset_and_bad_input():
    cam = ism.kinect_depth()
    assert (cam.width, cam.height, cam.beam.z_min_m, cam.beam.z_max_m, cam.beam.no_return) == (64, 48, 0.5, 4.5, 0.0)
    assert cam.fx == pytest.approx(32.0 / math.tan(math.radians(28.5)))
    with pytest.raises(ValueError, match="fx"):
        DepthCamera(4, 4, 0.0, 1.0)
    with pytest.raises(ValueError, match="width"):
        DepthCamera(0, 4, 1.0, 1.0)
    with pytest.raises(ValueError, match="at most"):
        DepthCamera(100_000, 100_000, 1.0, 1.0)
    with pytest.raises(ValueError, match="hfov_rad"):
        DepthCamera.from_fov(4, 4, math.pi)
    with pytest.raises(ValueError, match="pose"):
        cam.directions((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="depth_m"):
        cam.depth_to_ranges(np.zeros((4, 4)))
    with pytest.raises(TypeError, match="beam"):
        DepthCamera(4, 4, 1.0, 1.0, beam="kinect")
