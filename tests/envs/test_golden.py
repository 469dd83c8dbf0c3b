"""Golden episodes: the SHA-256 of what seeded runs produce, recorded once and compared since.

An equality test (a batch slot against a single env, a kernel against its oracle) cannot see a
change that moves both sides together: a new sampler, a reordered draw, a changed default. These
hashes can. They pin the readings, the belief, the rewards and the poses of a few seeded episodes,
and the sampler's own stream, so any change in what a seed produces fails here and must be
recorded on purpose (and said in the changelog).

The streams were recorded on x86-64 Linux (glibc 2.36, numba without SVML) when the sampler moved
off its bit-for-bit match with the retired NumPy sampler (issue 24). The kernels use the C
library's ``exp``, ``log``, ``erfc``, ``log1p`` and ``expm1``; on another C library a hash may
differ while every distributional test still passes. To record new hashes after a deliberate
change, run this file with ``EXACTMAP_PRINT_GOLDEN=1`` and paste what it prints.
"""

from __future__ import annotations

import hashlib
import os

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
import ism

GOLDEN = {
    "sampler": "86cdf09c96977be22d7357d7b86fe5bf2d3c904cf26ebaf6800b3ec144154591",
    "explore-v0": "9f9bae3ef7db158a7b4fc6ba6c95524f41b9503a70fed544eae7d906f198086b",
    "explore-v0-kinect-short": "81ff5e17125c8a772a2726f1b0993ced780623a77bd53f92b24016ec08c66b25",
    "vector-3": "fc819fd2e7b850f996375dd811113bb594aa44d20eb1bd0b300c33a0c9d9636d",
    "views": "837b3358c8c9381a051bec1cbfc1ea71ea3b97269fe3cf29bd5b3797b3bc033b",
}


def digest(*arrays: object) -> str:
    """SHA-256 over the arrays' dtypes, shapes and bytes, in order."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def check(name: str, value: str) -> None:
    if os.environ.get("EXACTMAP_PRINT_GOLDEN"):
        print(f'    "{name}": "{value}",')
    assert value == GOLDEN[name], f"{name}: a seed now produces something else (see this file's docstring)"


def test_the_sampler_stream():
    sensor = ism.lidar(w_short=0.1, w_hit=0.8, lambda_short_per_m=1.5, q_max=0.9, w_max=0.05)
    d = np.concatenate([np.linspace(0.0, 12.0, 997), [np.inf, np.nan]])
    rng = np.random.default_rng(2024)
    z = np.stack([sensor.sample(d, rng) for _ in range(3)])
    check("sampler", digest(z, ism.sampling.pcg64_state(rng)))


def run_single(env_id: str, steps: int, **kwargs: object) -> str:
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=11)
    env.action_space.seed(5)
    parts: list[object] = [obs["map"]]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        parts += [obs["map"], np.float64(reward), np.asarray(obs["pose"])]
        if terminated or truncated:
            obs, info = env.reset()
            parts.append(obs["map"])
    parts.append(env.unwrapped.readings_m)
    env.close()
    return digest(*parts)


def test_an_explore_v0_episode():
    check("explore-v0", run_single("exactmap/Explore-v0", 60))


def test_an_episode_with_short_readings_and_range_noise():
    sensor = {"preset": "kinect", "w_short": 0.2, "w_hit": 0.7, "lambda_short_per_m": 2.0}
    check("explore-v0-kinect-short", run_single("exactmap/Explore-v0", 40, sensor=sensor))


def test_a_native_batch_across_autoresets():
    venv = gym.make_vec("exactmap/Explore-v0", num_envs=3, vectorization_mode="vector_entry_point", max_steps=25)
    obs, _ = venv.reset(seed=3)
    venv.action_space.seed(9)
    parts: list[object] = [obs["map"]]
    for _ in range(60):  # past two autoresets
        obs, reward, terminated, truncated, _ = venv.step(venv.action_space.sample())
        parts += [obs["map"], reward, terminated, truncated]
    venv.close()
    check("vector-3", digest(*parts))


@pytest.mark.slow
def test_a_view_env_episode():
    env = gym.make("exactmap/ExploreViews-v0")
    obs, _ = env.reset(seed=4)
    env.action_space.seed(2)
    parts: list[object] = []
    for _ in range(6):
        mask = env.unwrapped.action_masks()
        action = int(np.flatnonzero(mask)[0])
        obs, reward, terminated, truncated, _ = env.step(action)
        parts += [np.float64(reward), *(np.asarray(v) for v in obs.values())]
        if terminated or truncated:
            break
    env.close()
    check("views", digest(*parts))
