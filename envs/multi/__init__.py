"""Teams of robots on one exact map (:mod:`envs.multi.team`): a PettingZoo ``ParallelEnv``
(:func:`parallel_env`), its AEC form (:func:`env`, PettingZoo's own conversion), and the single
env's crop and overview per robot (:class:`envs.multi.crop.TeamEgocentricCrop`).
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import conversions

from envs.multi.crop import TeamEgocentricCrop
from envs.multi.team import TEAM_OPTIONS, TEAM_REWARDS, TeamEnv

__all__ = ["TEAM_OPTIONS", "TEAM_REWARDS", "TeamEgocentricCrop", "TeamEnv", "env", "parallel_env", "team_of"]


def parallel_env(n_robots: int = 2, **settings: Any) -> TeamEnv:
    """A team of ``n_robots`` on one exact map, PettingZoo's Parallel API (:class:`TeamEnv`).

    :param n_robots: robots in the team, at least 1.
    :param settings: :class:`TeamEnv`'s ``reward`` and ``comm_range_m``, and every single-env
        setting (:class:`envs.EnvConfig`: maps, folders, sensors, ISM method, budgets).
    """
    return TeamEnv(n_robots=n_robots, **settings)


def env(n_robots: int = 2, **settings: Any) -> Any:
    """The team env in PettingZoo's AEC form, by its own conversion (``parallel_to_aec``): the
    robots act one after another, the team steps when the last has acted."""
    return conversions.parallel_to_aec(parallel_env(n_robots, **settings))


def team_of(env_id: str, n_robots: int, **settings: Any) -> TeamEnv:
    """A team of ``n_robots`` with the settings of the registered single-env id ``env_id`` (those
    ``gymnasium.make(env_id)`` would use), ``settings`` over them; refuses an id that is not an
    :class:`envs.ActiveMappingEnv` (the view-level ids)."""
    import gymnasium as gym

    from envs.env import ActiveMappingEnv

    if not isinstance(env_id, str) or env_id not in gym.registry:
        raise ValueError(f"env_id must be a registered id such as 'exactmap/Explore-v0', got {env_id!r}")
    # The id's own entry point checks the settings (ExploreFolder-v0 needs map_dir) and says what it makes.
    single = {k: v for k, v in settings.items() if k not in ("reward", "comm_range_m", "render_mode")}
    made = gym.make(env_id, disable_env_checker=True, **single)
    try:
        if not isinstance(made.unwrapped, ActiveMappingEnv):
            raise ValueError(f"a team needs an id of the single env (envs.ActiveMappingEnv), got {env_id!r}")
    finally:
        made.close()
    return parallel_env(n_robots, **{**gym.spec(env_id).kwargs, **settings})
