"""The egocentric crop kernels against the former NumPy crop, and EgocentricCropVector against single crops."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

import envs  # noqa: F401  (registers the ids)
from envs import EgocentricCrop, EgocentricCropVector
from envs.wrappers import egocentric_crop, egocentric_crop_batch

ENV_ID = "exactmap/Explore-v0"


# --- The oracle: EgocentricCrop.observation as it was before the kernel (NumPy), kept verbatim ---------


def oracle_state(
    size: int, rotate: bool, trail: bool, outside: float, origin_m: tuple[float, float], res: float, shape: tuple
) -> SimpleNamespace:
    """The attributes the former ``EgocentricCrop.__init__`` set, for :func:`oracle_observation`."""
    half = float(size // 2)
    idx = np.arange(size, dtype=np.float64)
    return SimpleNamespace(
        size=size,
        rotate=rotate,
        trail=trail,
        keep_pose=False,
        outside=round(255.0 * outside),
        _origin_m=origin_m,
        _res=res,
        _shape=shape,
        _ahead=(half - idx)[:, None] * np.ones(size),
        _right=np.ones(size)[:, None] * (idx - half)[None, :],
        _visited=np.zeros(shape, dtype=bool),
    )


def oracle_observation(self: SimpleNamespace, observation: dict) -> Any:
    """The body of the former ``EgocentricCrop.observation``, unchanged."""
    x, y, c, s = (float(v) for v in observation["pose"])
    heading = math.atan2(s, c) if self.rotate else 0.5 * math.pi
    ch, sh = math.cos(heading), math.sin(heading)
    # Ahead is the heading, right is the heading turned by -90 degrees.
    gx = (x - self._origin_m[0]) / self._res + self._ahead * ch + self._right * sh
    gy = (y - self._origin_m[1]) / self._res + self._ahead * sh - self._right * ch
    col, row = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    rows, cols = self._shape
    inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
    r, k = np.where(inside, row, 0), np.where(inside, col, 0)
    occ = np.rint(observation["map"][0][r, k] * 255.0).astype(np.uint8)
    occ[~inside] = self.outside
    layers = [occ]
    if self.trail:
        cr, cc = math.floor((y - self._origin_m[1]) / self._res), math.floor((x - self._origin_m[0]) / self._res)
        if 0 <= cr < rows and 0 <= cc < cols:
            self._visited[cr, cc] = True
        layers.append(np.where(inside & self._visited[r, k], 255, 0).astype(np.uint8))
    image = np.stack(layers)
    if self.keep_pose:
        return {"image": image, "pose": observation["pose"].copy()}
    return image


# --- Random maps and poses that probe the rounding, the floors and the edges ----------------------------


def random_map(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """float32 probabilities, many of them at the rounding ties ``(k + 1/2) / 255`` and at 0 and 1."""
    p = rng.random(shape).astype(np.float32)
    ties = ((rng.integers(0, 255, shape) + 0.5) / 255.0).astype(np.float32)
    pick = rng.random(shape)
    p = np.where(pick < 0.4, ties, p)
    p = np.where(pick > 0.95, np.float32(1.0), p)
    p = np.where((pick > 0.9) & (pick <= 0.95), np.float32(0.0), p)
    return p.astype(np.float32)


def random_pose(rng: np.random.Generator, origin_m: tuple[float, float], res: float, shape: tuple) -> np.ndarray:
    """A float32 pose inside, near or beyond the map's edges, sometimes on a cell border or an axis heading."""
    rows, cols = shape
    kind = rng.integers(0, 4)
    if kind == 0:  # anywhere, up to 1.5 maps beyond the edges
        cx, cy = rng.uniform(-0.5 * cols, 1.5 * cols), rng.uniform(-0.5 * rows, 1.5 * rows)
    elif kind == 1:  # within two cells of an edge
        cx = rng.choice([rng.uniform(-2, 2), rng.uniform(cols - 2, cols + 2)])
        cy = rng.uniform(-2, rows + 2)
    elif kind == 2:  # exactly on a cell border
        cx, cy = float(rng.integers(-3, cols + 3)), float(rng.integers(-3, rows + 3))
    else:
        cx, cy = rng.uniform(0, cols), rng.uniform(0, rows)
    if rng.random() < 0.3:
        heading = float(rng.choice([0.0, 0.5, 1.0, -0.5, 0.25])) * math.pi
    else:
        heading = rng.uniform(-math.pi, math.pi)
    x, y = origin_m[0] + cx * res, origin_m[1] + cy * res
    return np.array([x, y, math.cos(heading), math.sin(heading)], dtype=np.float32)


GEOMETRIES = [((0.0, 0.0), 0.1, (64, 64)), ((-1.3, 0.7), 0.05, (30, 47)), ((2.5, -0.35), 0.2, (41, 20))]


@pytest.mark.parametrize("size", [36, 37, 48, 51])
@pytest.mark.parametrize("rotate", [True, False])
@pytest.mark.parametrize("trail", [True, False])
@pytest.mark.parametrize("outside", [0.0, 1.0, 0.3])
def test_the_kernel_gives_the_numpy_crop_pixel_for_pixel(size, rotate, trail, outside):
    rng = np.random.default_rng([size, rotate, trail, int(10 * outside)])
    for origin_m, res, shape in GEOMETRIES:
        ref = oracle_state(size, rotate, trail, outside, origin_m, res, shape)
        visited = np.zeros(shape, dtype=bool)
        belief = random_map(rng, shape)
        for step in range(40):  # one trail grows over the poses, as in an episode
            if step % 10 == 0:
                belief = random_map(rng, shape)
            pose = random_pose(rng, origin_m, res, shape)
            expected = oracle_observation(ref, {"map": belief[None], "pose": pose})
            out = np.full((2 if trail else 1, size, size), 7, dtype=np.uint8)  # stale values must be overwritten
            egocentric_crop(belief, pose, origin_m[0], origin_m[1], res, rotate, ref.outside, visited, out)
            np.testing.assert_array_equal(out, expected, err_msg=f"pose {pose}, geometry {origin_m, res, shape}")
            np.testing.assert_array_equal(visited, ref._visited)


def test_the_batch_kernel_gives_the_one_slot_kernel_for_every_slot():
    rng = np.random.default_rng(5)
    origin_m, res, shape = GEOMETRIES[1]
    n, size = 5, 37
    beliefs = np.stack([random_map(rng, shape) for _ in range(n)])[:, None]  # (N, 1, rows, cols) as a vector env
    visited = rng.random((n, *shape)) < 0.1
    for _ in range(6):
        poses = np.stack([random_pose(rng, origin_m, res, shape) for _ in range(n)])
        expected_visited = visited.copy()
        expected = np.empty((n, 2, size, size), dtype=np.uint8)
        for i in range(n):
            egocentric_crop(beliefs[i, 0], poses[i], *origin_m, res, True, 255, expected_visited[i], expected[i])
        out = np.empty_like(expected)
        frames = np.tile([origin_m[0], origin_m[1], res], (len(poses), 1))
        windows = np.tile(np.array([0, 0, *beliefs.shape[2:]], dtype=np.int64), (len(poses), 1))
        egocentric_crop_batch(beliefs[:, 0], poses, frames, windows, True, 255, visited, out)
        np.testing.assert_array_equal(out, expected)
        np.testing.assert_array_equal(visited, expected_visited)


def test_the_wrapper_gives_the_numpy_crop_along_an_episode():
    raw = gym.make(ENV_ID, max_steps=30)
    env = EgocentricCrop(raw, size=41, rotate=True, trail=True, outside=1.0)
    base = env.unwrapped
    ref = oracle_state(41, True, True, 1.0, base.origin_m, base.resolution_m, base.map_shape)
    rng = np.random.default_rng(1)
    obs, _ = raw.reset(seed=3)  # the raw observations, cropped by both
    env.clear_trail()
    np.testing.assert_array_equal(env.observation(obs), oracle_observation(ref, obs))
    for _ in range(30):
        obs, *_ = raw.step(int(rng.integers(3)))
        np.testing.assert_array_equal(env.observation(obs), oracle_observation(ref, obs))


# --- EgocentricCropVector against single EgocentricCrop envs ---------------------------------------------


def make_vector(max_steps: tuple[int, ...], mode: AutoresetMode) -> SyncVectorEnv:
    return SyncVectorEnv([lambda m=m: gym.make(ENV_ID, max_steps=m) for m in max_steps], autoreset_mode=mode)


def same(a: Any, b: Any) -> None:
    """Equal crops, or equal ``{"image", "pose"}`` dicts."""
    if isinstance(b, dict):
        assert a.keys() == b.keys()
        for key in b:
            np.testing.assert_array_equal(a[key], b[key])
    else:
        np.testing.assert_array_equal(a, b)


def slot(obs: Any, i: int) -> Any:
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]


CROPS = [
    dict(size=36, rotate=True, trail=True, outside=1.0),
    dict(size=39, rotate=False, trail=True, outside=0.0, keep_pose=True),
    dict(size=40, rotate=True, trail=False, outside=0.5),
]


@pytest.mark.parametrize("max_steps", [(25, 25, 25), (9, 25, 14)])
@pytest.mark.parametrize("crop", CROPS)
def test_same_step_autoreset_matches_single_envs(max_steps, crop):
    vec = EgocentricCropVector(make_vector(max_steps, AutoresetMode.SAME_STEP), **crop)
    singles = [EgocentricCrop(gym.make(ENV_ID, max_steps=m), **crop) for m in max_steps]
    n, seed, rng = len(singles), 11, np.random.default_rng(2)
    obs, _ = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        same(slot(obs, i), env.reset(seed=seed + i)[0])
    resets = 0
    for _ in range(60):
        actions = rng.integers(0, 3, n)
        obs, rewards, term, trunc, info = vec.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(int(actions[i]))
            assert (rewards[i], term[i], trunc[i]) == (r, te, tr)
            if te or tr:
                assert info["_final_obs"][i]
                same(info["final_obs"][i], o)  # the cropped terminal observation, with the old trail
                o, _ = env.reset()
                resets += 1
            else:
                assert "final_obs" not in info or not info["_final_obs"][i]
            same(slot(obs, i), o)
        assert vec.observation_space.contains(obs)
    assert resets >= 6
    # A seeded reset starts every trail anew, as the single envs' resets do.
    obs, _ = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        same(slot(obs, i), env.reset(seed=seed + i)[0])


def test_next_step_autoreset_matches_single_envs():
    crop = dict(size=36, rotate=True, trail=True)
    max_steps = (9, 25, 14)
    vec = EgocentricCropVector(make_vector(max_steps, AutoresetMode.NEXT_STEP), **crop)
    singles = [EgocentricCrop(gym.make(ENV_ID, max_steps=m), **crop) for m in max_steps]
    rng = np.random.default_rng(3)
    obs, _ = vec.reset(seed=4)
    for i, env in enumerate(singles):
        same(obs[i], env.reset(seed=4 + i)[0])
    pending = [False] * len(singles)
    for _ in range(50):
        actions = rng.integers(0, 3, len(singles))
        obs, _, term, trunc, _ = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # this step resets slot i and ignores its action
                o, _ = env.reset()
                pending[i] = False
            else:
                o, _, te, tr, _ = env.step(int(actions[i]))
                pending[i] = te or tr
            same(obs[i], o)


def test_a_masked_reset_clears_the_trails_of_the_masked_slots_only():
    crop = dict(size=36, rotate=False, trail=True)
    vec = EgocentricCropVector(make_vector((6, 6), AutoresetMode.DISABLED), **crop)
    singles = [EgocentricCrop(gym.make(ENV_ID, max_steps=6), **crop) for _ in range(2)]
    obs, _ = vec.reset(seed=0)
    for i, env in enumerate(singles):
        env.reset(seed=i)
    for _ in range(6):
        obs, *_ = vec.step(np.array([0, 0]))
        last = [env.step(0)[0] for env in singles]
    obs, _ = vec.reset(options={"reset_mask": np.array([True, False])})
    same(obs[0], singles[0].reset()[0])
    same(obs[1], last[1])  # slot 1 was not reset: same observation, same trail


def test_spaces_and_keep_pose():
    n = 3
    raw = make_vector((25,) * n, AutoresetMode.SAME_STEP)
    vec = EgocentricCropVector(raw, size=44, trail=True, keep_pose=True)
    single = vec.single_observation_space
    assert isinstance(single, gym.spaces.Dict) and set(single.spaces) == {"image", "pose"}
    assert single["image"] == gym.spaces.Box(0, 255, (2, 44, 44), np.uint8)
    assert single["pose"] == raw.single_observation_space["pose"]
    assert vec.observation_space == batch_space(single, n)
    assert vec.single_action_space == raw.single_action_space and vec.num_envs == n
    obs, _ = vec.reset(seed=0)
    assert obs["image"].shape == (n, 2, 44, 44) and obs["image"].dtype == np.uint8
    np.testing.assert_array_equal(obs["pose"], raw._observations["pose"])
    assert obs["pose"] is not raw._observations["pose"]  # a fresh array, never the inner env's
    plain = EgocentricCropVector(make_vector((25,) * n, AutoresetMode.SAME_STEP), size=36, trail=False)
    assert plain.single_observation_space == gym.spaces.Box(0, 255, (1, 36, 36), np.uint8)
    assert plain.observation_space == batch_space(plain.single_observation_space, n)
    obs, _ = plain.reset(seed=0)
    assert plain.observation_space.contains(obs)


def test_bad_vector_wrapper_arguments():
    with pytest.raises(ValueError, match="size must be >= 36"):
        EgocentricCropVector(make_vector((5,), AutoresetMode.SAME_STEP), size=20)
    with pytest.raises(ValueError, match="outside"):
        EgocentricCropVector(make_vector((5,), AutoresetMode.SAME_STEP), outside=1.5)
    with pytest.raises(TypeError, match="VectorEnv"):
        EgocentricCropVector(gym.make(ENV_ID))
    with pytest.raises(TypeError, match="Dict observation"):
        EgocentricCropVector(SyncVectorEnv([lambda: gym.make("CartPole-v1")]))
    odd = make_vector((5,), AutoresetMode.SAME_STEP)
    odd.metadata = {**odd.metadata, "autoreset_mode": "EveryOtherStep"}
    with pytest.raises(ValueError, match="EveryOtherStep"):
        EgocentricCropVector(odd)
