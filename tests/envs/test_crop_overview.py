"""The coarse overview layers of the egocentric crop against a NumPy oracle, and their wiring in both wrappers."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import envs  # noqa: F401  (registers the ids)
from envs import ActiveMappingEnv, EgocentricCrop, EgocentricCropVector
from envs.wrappers import egocentric_crop, egocentric_overview, egocentric_overview_batch
from tests.envs.test_crop_vector import GEOMETRIES, random_map, random_pose

ENV_ID = "exactmap/Explore-v0"


def oracle_overview(
    belief: np.ndarray,
    pose: np.ndarray,
    origin_m: tuple[float, float],
    res: float,
    rotate: bool,
    outside: int,
    visited: np.ndarray | None,
    size: int,
    spacing: int,
) -> np.ndarray:
    """The documented overview, written out in NumPy: pixel ``(i, j)`` is the mean of ``spacing**2``
    samples, one per cell-sized sub-square of the ``spacing`` x ``spacing`` square it covers."""
    x, y, c, s = (np.float64(v) for v in pose)
    heading = math.atan2(s, c) if rotate else 0.5 * math.pi
    ch, sh = math.cos(heading), math.sin(heading)
    half = float(size // 2)
    idx = np.arange(size, dtype=np.float64)
    ahead = (half - idx)[:, None] * np.ones(size)
    right = np.ones(size)[:, None] * (idx - half)[None, :]
    base_x, base_y = (x - origin_m[0]) / res, (y - origin_m[1]) / res
    rows, cols = belief.shape
    total = np.zeros((size, size))
    seen = np.zeros((size, size), dtype=bool)
    centre = 0.5 * (spacing - 1)
    for a in range(spacing):
        for b in range(spacing):
            sub_ahead = ahead * spacing + (centre - a)
            sub_right = right * spacing + (b - centre)
            gx = base_x + sub_ahead * ch + sub_right * sh
            gy = base_y + sub_ahead * sh - sub_right * ch
            col, row = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
            inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
            r, k = np.where(inside, row, 0), np.where(inside, col, 0)
            total = total + np.where(inside, belief[r, k].astype(np.float64) * 255.0, float(outside))
            if visited is not None:
                seen |= inside & visited[r, k]
    layers = [np.clip(np.rint(total / spacing**2), 0, 255).astype(np.uint8)]
    if visited is not None:
        layers.append(np.where(seen, 255, 0).astype(np.uint8))
    return np.stack(layers)


@pytest.mark.parametrize("spacing", [1, 2, 3, 4])
@pytest.mark.parametrize("rotate", [True, False])
@pytest.mark.parametrize("trail", [True, False])
def test_the_overview_kernel_gives_the_numpy_overview(spacing, rotate, trail):
    rng = np.random.default_rng([spacing, rotate, trail])
    for origin_m, res, shape in GEOMETRIES:
        for _ in range(8):
            belief = random_map(rng, shape)
            pose = random_pose(rng, origin_m, res, shape)
            visited = rng.random(shape) < 0.2
            expected = oracle_overview(
                belief, pose, origin_m, res, rotate, 200, visited if trail else None, 37, spacing
            )
            out = np.full((2 if trail else 1, 37, 37), 7, dtype=np.uint8)  # stale values must be overwritten
            before = visited.copy()
            egocentric_overview(belief, pose, origin_m[0], origin_m[1], res, rotate, 200, spacing, visited, out)
            np.testing.assert_array_equal(out, expected, err_msg=f"pose {pose}, geometry {origin_m, res, shape}")
            np.testing.assert_array_equal(visited, before)  # the overview reads the trail, never writes it


def test_spacing_one_is_the_crop_itself_up_to_the_rounding_precision():
    # The crop rounds 255 p in float32, the overview its mean in float64: they can differ at a tie only.
    rng = np.random.default_rng(4)
    origin_m, res, shape = GEOMETRIES[0]
    for _ in range(10):
        belief = rng.random(shape).astype(np.float32)
        pose = random_pose(rng, origin_m, res, shape)
        visited = rng.random(shape) < 0.3
        crop = np.empty((2, 40, 40), np.uint8)
        egocentric_crop(belief, pose, *origin_m, res, True, 255, visited, crop)  # marks the robot's cell first
        coarse = np.empty((2, 40, 40), np.uint8)
        egocentric_overview(belief, pose, *origin_m, res, True, 255, 1, visited, coarse)
        assert np.abs(crop[0].astype(int) - coarse[0]).max() <= 1
        np.testing.assert_array_equal(crop[1], coarse[1])


def test_a_coarse_pixel_averages_the_cells_it_covers():
    belief = np.full((64, 64), 0.5, dtype=np.float32)
    belief[34:42, 32:36] = 1.0  # a known wall, 8 x 4 cells, ahead of the robot
    pose = np.array([3.2, 3.2, 0.0, 1.0], dtype=np.float32)  # at the corner of cell (32, 32), heading +y
    out = np.empty((1, 36, 36), np.uint8)
    egocentric_overview(belief, pose, 0.0, 0.0, 0.1, True, 255, 4, np.zeros((64, 64), dtype=bool), out)
    # Heading +y, pixel (i, j) covers rows 30 + 4 (18 - i) .. 33 + 4 (18 - i) and columns 30 + 4 (j - 18) ..
    # 33 + 4 (j - 18): pixels 16 and 17 of columns 18 and 19 hold the wall's rows and half of their columns.
    for i in (16, 17):
        for j in (18, 19):
            assert out[0, i, j] == round(255 * 0.75), (i, j)
    assert out[0, 15, 18] == out[0, 18, 18] == round(255 * 0.5)  # beyond the wall, and the robot's: unknown
    assert out[0, 0, 0] == 255  # beyond the map


def test_the_batch_kernel_gives_the_one_slot_kernel_for_every_slot():
    rng = np.random.default_rng(6)
    origin_m, res, shape = GEOMETRIES[2]
    n, size = 4, 36
    beliefs = np.stack([random_map(rng, shape) for _ in range(n)])
    visited = rng.random((n, *shape)) < 0.1
    poses = np.stack([random_pose(rng, origin_m, res, shape) for _ in range(n)])
    expected = np.empty((n, 2, size, size), np.uint8)
    for i in range(n):
        egocentric_overview(beliefs[i], poses[i], *origin_m, res, False, 255, 3, visited[i], expected[i])
    out = np.empty_like(expected)
    frames = np.tile([origin_m[0], origin_m[1], res], (n, 1))
    windows = np.tile(np.array([0, 0, *shape], dtype=np.int64), (n, 1))
    egocentric_overview_batch(beliefs, poses, frames, windows, False, 255, 3, visited, out)
    np.testing.assert_array_equal(out, expected)


def test_the_wrapper_stacks_the_overview_after_the_crop():
    env = EgocentricCrop(gym.make(ENV_ID, max_steps=20), size=40, overview=3)
    plain = EgocentricCrop(gym.make(ENV_ID, max_steps=20), size=40)
    assert env.observation_space == gym.spaces.Box(0, 255, (4, 40, 40), np.uint8)
    obs, _ = env.reset(seed=2)
    ref, _ = plain.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        np.testing.assert_array_equal(obs[:2], ref)  # the fine layers are the crop's, unchanged
        assert obs[3, 20, 20] == 255  # the coarse trail holds the robot's own cell
        assert env.observation_space.contains(obs)
        action = int(rng.integers(3))
        obs, *_ = env.step(action)
        ref, *_ = plain.step(action)
    assert EgocentricCrop(gym.make(ENV_ID), size=36, trail=False, overview=2).observation_space.shape == (2, 36, 36)


def test_the_vector_wrapper_gives_the_single_wrapper_slot_for_slot():
    crop = dict(size=36, rotate=True, trail=True, overview=4)
    vec = EgocentricCropVector(
        SyncVectorEnv(
            [lambda: gym.make(ENV_ID, max_steps=9) for _ in range(2)], autoreset_mode=AutoresetMode.SAME_STEP
        ),
        **crop,
    )
    singles = [EgocentricCrop(gym.make(ENV_ID, max_steps=9), **crop) for _ in range(2)]
    obs, _ = vec.reset(seed=5)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=5 + i)[0])
    rng = np.random.default_rng(1)
    for _ in range(20):
        actions = rng.integers(0, 3, 2)
        obs, _, term, trunc, info = vec.step(actions)
        for i, env in enumerate(singles):
            o, _, te, tr, _ = env.step(int(actions[i]))
            if te or tr:
                np.testing.assert_array_equal(info["final_obs"][i], o)
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)


@pytest.mark.parametrize("bad", [-1, 1.5, "4", True])
def test_a_bad_overview_is_refused_by_name(bad):
    with pytest.raises((ValueError, TypeError), match="overview"):
        EgocentricCrop(ActiveMappingEnv(), overview=bad)
    with pytest.raises((ValueError, TypeError), match="overview"):
        EgocentricCropVector(SyncVectorEnv([lambda: gym.make(ENV_ID)]), overview=bad)
