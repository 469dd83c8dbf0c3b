"""A team of robots as SB3 sees it: every robot of every team one env of one shared policy.

:class:`TeamVecEnv` holds ``n_teams`` team envs (:func:`envs.multi.parallel_env`, each robot's
observation the single env's crop, :class:`envs.multi.TeamEgocentricCrop`) and shows SB3 a
``VecEnv`` of ``n_teams * k`` envs, robot ``r`` of team ``t`` at index ``t * k + r``: one policy
acts for every robot (parameter sharing), each robot's reward and crop its own. SuperSuit's
``pettingzoo_env_to_vec_env_v1`` and ``concat_vec_envs_v1`` would do the same job; this adapter
saves a dependency (SuperSuit brings ``tinyscaler``, a compiled extension) and has the autoreset
of :class:`agents.SB3VecEnvAdapter` (SB3's: a done step returns the reset observation, the final
one in ``terminal_observation``).

A team's episode ends for all its robots at once; the team is then reset (team ``t`` first
with SB3's seed of its robot 0, ``seed + t * k``, then from its own stream) and every one of its
robots' infos holds its final observation. The crop is :data:`agents.rl.crop.CROP_KWARGS`
unless given.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from agents.rl.crop import CROP_KWARGS
from envs.multi import TeamEgocentricCrop, team_of
from ism._checks import check_positive_int

__all__ = ["TeamVecEnv", "make_team_vec_env"]


class TeamVecEnv(VecEnv):
    """``n_teams`` teams of ``n_robots`` as one SB3 ``VecEnv`` of every robot (the module's docstring).

    :param env_id: a registered single-env id, whose settings the teams take (:func:`envs.multi.team_of`).
    :param n_teams: team envs, >= 1.
    :param n_robots: robots per team, >= 1.
    :param env_kwargs: more settings (every single-env setting, ``reward``, ``comm_range_m``).
    :param crop_kwargs: the crop's settings (:class:`envs.multi.TeamEgocentricCrop`).
    """

    def __init__(
        self,
        env_id: str,
        n_teams: int,
        n_robots: int,
        env_kwargs: dict[str, Any] | None = None,
        crop_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self.n_teams = check_positive_int(n_teams, "n_teams")
        self.n_robots = check_positive_int(n_robots, "n_robots")
        crop = CROP_KWARGS if crop_kwargs is None else crop_kwargs
        self.teams = [
            TeamEgocentricCrop(team_of(env_id, n_robots, **(env_kwargs or {})), **crop) for _ in range(n_teams)
        ]
        first = self.teams[0]
        agent = first.possible_agents[0]
        image = cast(spaces.Box, first.observation_space(agent))  # the crop alone: a uint8 Box
        self._shape, self._dtype = image.shape, image.dtype
        super().__init__(n_teams * n_robots, image, first.action_space(agent))
        self._actions: np.ndarray | None = None
        self._started = False

    def _team_seeds(self) -> list[int | None]:
        seeds = [None if s is None else int(s) for s in self._seeds[:: self.n_robots]] if self._seeds else []
        self._reset_seeds()
        return seeds or [None] * self.n_teams

    def _reset_team(self, t: int, seed: int | None, obs: np.ndarray) -> None:
        crops, infos = self.teams[t].reset(seed=seed)
        for r, agent in enumerate(self.teams[t].possible_agents):
            obs[t * self.n_robots + r] = crops[agent]
            self.reset_infos[t * self.n_robots + r] = infos[agent]

    def reset(self) -> VecEnvObs:
        obs = np.zeros((self.num_envs, *self._shape), dtype=self._dtype)
        for t, seed in enumerate(self._team_seeds()):
            self._reset_team(t, seed, obs)
        self._started = True
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None or not self._started:
            raise RuntimeError("call reset() and step_async() before step_wait()")
        k = self.n_robots
        obs = np.zeros((self.num_envs, *self._shape), dtype=self._dtype)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for t, team in enumerate(self.teams):
            agents = team.possible_agents
            actions = {agent: int(self._actions[t * k + r]) for r, agent in enumerate(agents)}
            crops, rew, terminated, truncated, team_infos = team.step(actions)
            done = bool(terminated[agents[0]] or truncated[agents[0]])
            for r, agent in enumerate(agents):
                i = t * k + r
                obs[i], rewards[i], dones[i] = crops[agent], rew[agent], done
                infos[i] = {
                    **team_infos[agent],
                    "TimeLimit.truncated": bool(truncated[agent] and not terminated[agent]),
                }
            if done:
                for r in range(k):
                    infos[t * k + r]["terminal_observation"] = obs[t * k + r].copy()
                self._reset_team(t, None, obs)
        self._actions = None
        return obs, rewards, dones, infos

    def close(self) -> None:
        for team in self.teams:
            team.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    def _robots(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of each robot's team env (robots of one team share it)."""
        return [getattr(self.teams[i // self.n_robots].unwrapped, attr_name) for i in self._robots(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for t in sorted({i // self.n_robots for i in self._robots(indices)}):
            setattr(self.teams[t].unwrapped, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list:
        return [
            getattr(self.teams[i // self.n_robots].unwrapped, method_name)(*method_args, **method_kwargs)
            for i in self._robots(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._robots(indices)]


def make_team_vec_env(
    env_id: str,
    n_teams: int,
    n_robots: int,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    crop_kwargs: dict[str, Any] | None = None,
) -> VecEnv:
    """``n_teams`` teams of ``n_robots`` as a seeded SB3 ``VecEnv`` of every robot, behind SB3's
    ``VecMonitor`` (each robot's episode return and length): what ``train.py --robots`` trains on."""
    venv = VecMonitor(TeamVecEnv(env_id, n_teams, n_robots, env_kwargs, crop_kwargs))
    venv.seed(seed)
    return venv
