"""The single env's egocentric crop (and overview) per robot of a team (:class:`TeamEgocentricCrop`)."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from envs.multi.team import TeamEnv
from envs.wrappers import CropSettings, crop_into

__all__ = ["TeamEgocentricCrop"]


class TeamEgocentricCrop(CropSettings, BaseParallelWrapper):
    """Each robot's observation as :class:`envs.EgocentricCrop` makes the single env's: a uint8
    crop of the map it observes (the shared one, or its own with ``comm_range_m``) centred on it,
    turned with its heading, with its own trail and, with ``overview=k``, the coarse layers.

    With ``keep_pose=True`` the observation is ``{"image": crop, "pose", "teammates",
    "teammates_known"}`` (the team env's own keys beside the crop), so a policy can see where its
    teammates are; the crop alone otherwise. The settings are :class:`envs.EgocentricCrop`'s.

    :param env: a :class:`envs.multi.TeamEnv` (made by :func:`envs.multi.parallel_env`).
    """

    def __init__(
        self,
        env: TeamEnv,
        size: int = 48,
        rotate: bool = True,
        trail: bool = True,
        outside: float = 1.0,
        keep_pose: bool = False,
        overview: int = 0,
    ) -> None:
        if not isinstance(getattr(env, "unwrapped", None), TeamEnv):
            raise TypeError(f"env must be an envs.multi.TeamEnv (parallel_env(...)), got {type(env).__name__}")
        super().__init__(env)
        image = self.set_crop_settings(size, rotate, trail, outside, keep_pose, overview)
        team = cast(TeamEnv, env.unwrapped)
        self._team = team
        inner = env.observation_space(team.possible_agents[0])
        self._space: spaces.Space = (
            spaces.Dict({"image": image, **{k: v for k, v in inner.spaces.items() if k != "map"}})
            if self.keep_pose
            else image
        )
        self._image_shape = image.shape
        shape = cast(spaces.Box, inner["map"]).shape[1:]
        self._visited = np.zeros((team.n_robots, *shape), dtype=bool)

    def observation_space(self, agent: str) -> spaces.Space:
        """Every robot's crop space (the same object each call, as PettingZoo asks)."""
        self.env.observation_space(agent)  # refuses an agent that is not one
        return self._space

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        self._visited[:] = False
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._crops(obs), infos

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        return self._crops(obs), rewards, terminated, truncated, infos

    def _crops(self, observations: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
        frame = self._team.frame
        out: dict[str, Any] = {}
        for agent, obs in observations.items():
            r = self._team.possible_agents.index(agent)
            image = np.empty(self._image_shape, np.uint8)
            crop_into(
                obs["map"][0], obs["pose"], frame, self.rotate, self.outside, self.overview, self._visited[r], image
            )
            out[agent] = {"image": image, **{k: v for k, v in obs.items() if k != "map"}} if self.keep_pose else image
        return out
