"""scripts/map_depth.py: recorded depth images into voxel maps. A sequence is recorded in a
generated world (the truth's cast, the Kinect's sampled readings, 16-bit PNGs or an .npz) and
mapped back: the map equals the voxel update of the same images bit for bit, the strided
camera's rays are the recorded camera's, the TUM poses are read and interpolated as written,
what the map believes occupied is occupied, and bad input is refused by name."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

import ism
from agents.maplog.config import DepthMapConfig
from agents.maplog.depthlog import read_depth_sequence
from agents.maplog.depthmap import depth_camera, map_depth_files
from envs.worlds3d import generate_world3d
from ism.camera import body_rotation

WIDTH, HEIGHT, F = 40, 30, 36.0  # a small camera of the Kinect's field of view


def optical_rotation(yaw: float) -> np.ndarray:
    """The optical frame looking level along ``yaw``: x right, y down, z along the view."""
    z = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    x = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    return np.stack([x, np.array([0.0, 0.0, -1.0]), z], axis=1)


def quaternion(r: np.ndarray) -> np.ndarray:
    """``qx qy qz qw`` of a rotation matrix."""
    return Rotation.from_matrix(r).as_quat()


@pytest.fixture(scope="module")
def recording():
    """Six depth images from a drive through a generated world: the world, poses and depths in metres."""
    world = generate_world3d(np.random.default_rng(3), shape=(32, 32))
    camera = ism.DepthCamera(WIDTH, HEIGHT, F, F, beam=ism.kinect_depth(WIDTH, HEIGHT).beam)
    grid = world.blank_grid(0.1)
    free = np.argwhere(~world.occupied[12])  # a layer at 1.2 m
    rng = np.random.default_rng(0)
    poses, depths = [], []
    for k in range(6):
        row, col = free[rng.integers(len(free))]
        position = np.array([(col + 0.5) * 0.1, (row + 0.5) * 0.1, 1.25])
        rotation = optical_rotation(k * math.pi / 3)
        directions = camera.world_rays(body_rotation(rotation))
        first = ism.cast_ranges3d(world.occupied, grid, position, directions, camera.beam.z_max_m)
        depth = camera.ranges_to_depth(camera.beam.sample(first, rng))
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotation, position
        poses.append(pose)
        depths.append(np.round(np.nan_to_num(depth, nan=0.0) * 5000.0) / 5000.0)  # what a 16-bit PNG holds
    return world, camera, np.array(poses), np.array(depths)


def write_npz(path, poses, depths):
    np.savez(path, depth_m=depths, poses=poses, intrinsics=np.array([F, F, (WIDTH - 1) / 2, (HEIGHT - 1) / 2]))
    return path


def test_the_map_is_the_voxel_update_of_the_recorded_images_bit_for_bit(recording, tmp_path):
    world, camera, poses, depths = recording
    path = write_npz(tmp_path / "drive.npz", poses, depths)
    config = DepthMapConfig(path, methods=("exact", "logodds"), resolution_m=0.1, out=tmp_path / "out",
                            pixel_stride=1, max_range_m=4.5, prior=0.1, progress=False)  # fmt: skip
    summary = map_depth_files(config)
    saved = np.load(tmp_path / "out" / "drive_exact.npz")
    grid = ism.OccupancyGrid3D(saved["prob"].shape, 0.1, tuple(saved["origin_m"]), prior=0.1)
    for pose, depth in zip(poses, depths, strict=True):
        ranges = camera.depth_to_ranges(np.where(depth > 0, depth, np.nan))
        ism.update_scan3d(grid, pose[:3, 3], camera.world_rays(body_rotation(pose[:3, :3])), ranges, camera.beam)
    assert np.array_equal(grid.prob, saved["prob"])
    for name in ("drive_exact.png", "drive_exact.ply", "drive_logodds.npz", "summary.json"):
        assert (tmp_path / "out" / name).is_file(), name
    written = json.loads((tmp_path / "out" / "summary.json").read_text())["maps"]["exact"]
    assert written == {**summary["maps"]["exact"], "origin_m": list(summary["maps"]["exact"]["origin_m"])}
    # What the map believes occupied is occupied: the conventions (optical frame, rays, poses) hold.
    origin = np.round(np.asarray(saved["origin_m"]) / 0.1).astype(int)
    believed = np.argwhere(saved["prob"] > 0.5) + origin[::-1]
    inside = np.all((believed >= 0) & (believed < world.occupied.shape), axis=1)
    hits = world.occupied[tuple(believed[inside].T)]
    assert hits.size > 100 and hits.mean() > 0.9


def test_a_strided_cameras_rays_are_the_recorded_cameras_pixels(recording, tmp_path):
    _, camera, poses, depths = recording
    seq = read_depth_sequence(write_npz(tmp_path / "d.npz", poses, depths))
    strided = depth_camera(seq, 3, 4.5)
    assert (strided.width, strided.height) == (-(-WIDTH // 3), -(-HEIGHT // 3))
    full = camera.rays.reshape(HEIGHT, WIDTH, 3)[::3, ::3].reshape(-1, 3)
    np.testing.assert_allclose(strided.rays, full, rtol=0, atol=1e-15)


def test_a_tum_sequence_reads_its_pngs_and_its_poses(recording, tmp_path):
    _, _, poses, depths = recording
    folder = tmp_path / "tum"
    (folder / "depth").mkdir(parents=True)
    lines, truth = ["# depth maps", "# timestamp filename"], []
    for k, (pose, depth) in enumerate(zip(poses, depths, strict=True)):
        name = f"depth/{k}.png"
        Image.fromarray(np.round(depth * 5000).astype(np.uint16)).save(folder / name)
        lines.append(f"{10 + k:.6f} {name}")
        truth.append([10 + k, *pose[:3, 3], *quaternion(pose[:3, :3])])
    lines.append(f"{20:.6f} depth/0.png")  # past the ground truth: skipped
    (folder / "depth.txt").write_text("\n".join(lines) + "\n")
    (folder / "groundtruth.txt").write_text("\n".join(" ".join(f"{v:.9f}" for v in row) for row in truth) + "\n")
    seq = read_depth_sequence(folder, intrinsics=(F, F, (WIDTH - 1) / 2, (HEIGHT - 1) / 2))
    assert (len(seq), seq.skipped, seq.width, seq.height) == (6, 1, WIDTH, HEIGHT)
    np.testing.assert_allclose(seq.poses, poses, atol=1e-8)
    np.testing.assert_allclose(np.nan_to_num(seq.depth_m(2)), depths[2], atol=1e-12)
    # A stamp between two poses: the position halfway, the rotation halfway round.
    (folder / "depth.txt").write_text("10.5 depth/0.png\n")
    mid = read_depth_sequence(folder).poses[0]
    np.testing.assert_allclose(mid[:3, 3], (poses[0, :3, 3] + poses[1, :3, 3]) / 2, atol=1e-8)
    np.testing.assert_allclose(mid[:3, :3], optical_rotation(math.pi / 6), atol=1e-8)


def test_bad_sequences_and_settings_are_refused_by_name(recording, tmp_path, command_of, capsys):
    _, _, poses, depths = recording
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="depth.txt"):
        read_depth_sequence(tmp_path / "empty")
    np.savez(tmp_path / "nokeys.npz", depth_m=depths)
    with pytest.raises(ValueError, match="missing"):
        read_depth_sequence(tmp_path / "nokeys.npz")
    np.savez(tmp_path / "badpose.npz", depth_m=depths, poses=poses[:2], intrinsics=[F, F, 1, 1])
    with pytest.raises(ValueError, match="poses must be"):
        read_depth_sequence(tmp_path / "badpose.npz")
    path = write_npz(tmp_path / "ok.npz", poses, depths)
    with pytest.raises(ValueError, match="intrinsics"):
        read_depth_sequence(path, intrinsics=(0.0, F, 1.0, 1.0))
    with pytest.raises(ValueError, match="max_voxels"):
        map_depth_files(DepthMapConfig(path, resolution_m=0.01, out=tmp_path / "o", progress=False, max_voxels=1000))
    with pytest.raises(ValueError, match="methods"):
        DepthMapConfig(path, methods=("magic",))
    with pytest.raises(SystemExit):
        command_of("map_depth").main([str(path), "--intrinsics", "1,2,3"])
    err = capsys.readouterr().err.strip().splitlines()
    assert "--intrinsics takes four numbers" in err[-1]
