"""The ``exactmap/`` ids, registered once when :mod:`envs` is imported.

Each id is :class:`envs.ActiveMappingEnv` with a few settings changed (listed in :data:`VARIANTS`);
every other setting keeps the default of :class:`envs.EnvConfig`, and ``gymnasium.make(id, **settings)``
overrides any of them. Each id's vector entry point is :class:`envs.ActiveMappingVectorEnv`, so
``gymnasium.make_vec(id, num_envs=n, **settings)`` gives the native batch.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envs.env import ActiveMappingEnv
from envs.vector import ActiveMappingVectorEnv

__all__ = [
    "VARIANTS",
    "VIEW_VARIANTS",
    "make_folder_env",
    "make_folder_vector_env",
    "register_envs",
    "register_view_envs",
]

NAMESPACE = "exactmap"

#: The DungeonMaps floor plans (``maps/dungeon`` of :func:`envs.data.data_dir`): 640 x 480 pixels of
#: 5 cm, walls grey 127, free grey 195, a yellow start marker. Resampled to 10 cm cells: 240 x 320.
DUNGEON_KWARGS: dict[str, Any] = {"pixel_m": 0.05, "resolution_m": 0.1, "threshold": 160.0}

#: Id -> (what it is, the settings it changes).
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "Explore-v0": ("rooms and corridors, 64 x 64 cells of 10 cm, 90-ray 360 deg lidar (3 m), discrete actions", {}),
    "ExploreKinect-v0": (
        "as Explore-v0 with a Kinect-like depth camera: 64 rays over 57 deg, 0.5-4.5 m, depth-dependent noise",
        {"sensor": "kinect", "max_steps": 600},
    ),
    "ExploreContinuous-v0": (
        "as Explore-v0 with continuous (linear, angular) velocity actions in [-1, 1]^2",
        {"continuous": True},
    ),
    "ExploreHall-v0": ("an open hall with random boxes and discs, 64 x 64 cells of 10 cm", {"map_source": "hall"}),
    "ExploreMaze-v0": ("a perfect maze of 70 cm corridors, 64 x 64 cells of 10 cm", {"map_source": "maze"}),
    "PaperScenario-v0": (
        "the paper's 2-D scenario: 100 x 100 cells of 5 cm, ten wall edges, Kinect-like sensor, fixed start",
        {"map_source": "paper", "sensor": "kinect", "step_m": 0.1, "max_steps": 300},
    ),
    "ExploreFolder-v0": (
        "a folder of map images (map_dir=..., required), e.g. the DungeonMaps: one map per reset, 10 cm cells",
        {
            "map_dir_kwargs": DUNGEON_KWARGS,
            "sensor": {"preset": "lidar", "n_rays": 120, "max_range_m": 4.0},
            "max_steps": 1000,
        },
    ),
}


#: The decision-level ids (choose among candidate views; a planner drives): id -> (what it is,
#: entry point, settings). The env is :mod:`envs.views` over the navigation of :mod:`envs.navigation`;
#: its string entry point imports that module (and scipy's image routines) only when one of these
#: ids is made, for the start-up time of ``import envs``. They have no vector entry point.
VIEW_VARIANTS: dict[str, tuple[str, str, dict[str, Any]]] = {
    "ExploreViews-v0": (
        "Explore-v0's maps and physics; the action chooses one of 16 candidate views, a planner drives there",
        "envs.views:make_views_env",
        {"base_id": f"{NAMESPACE}/Explore-v0"},
    ),
    "ExploreViewsFolder-v0": (
        "as ExploreViews-v0 on ExploreFolder-v0 (map_dir=..., required), e.g. the DungeonMaps",
        "envs.views:make_views_folder_env",
        {"base_id": f"{NAMESPACE}/ExploreFolder-v0"},
    ),
}


def make_folder_env(map_dir: str | None = None, **settings: Any) -> ActiveMappingEnv:
    """The ``ExploreFolder-v0`` entry point: like :class:`envs.ActiveMappingEnv`, with ``map_dir`` required."""
    if map_dir is None:
        raise TypeError(f"{NAMESPACE}/ExploreFolder-v0 needs map_dir=<a folder of map images>")
    return ActiveMappingEnv(map_dir=map_dir, **settings)


def make_folder_vector_env(num_envs: int = 8, map_dir: str | None = None, **settings: Any) -> ActiveMappingVectorEnv:
    """The ``ExploreFolder-v0`` vector entry point: :class:`envs.ActiveMappingVectorEnv` with ``map_dir`` required."""
    if map_dir is None:
        raise TypeError(f"{NAMESPACE}/ExploreFolder-v0 needs map_dir=<a folder of map images>")
    return ActiveMappingVectorEnv(num_envs, map_dir=map_dir, **settings)


#: The 3-D ids (:class:`envs.explore3d.Explore3DEnv`): name -> (what it is, its settings).
VARIANTS3D: dict[str, tuple[str, dict[str, Any]]] = {
    "Explore3D-v0": (
        "a ground robot with a tilting Kinect (32 x 24 pixels, 4 m) in generated rooms of 10 cm voxels",
        {"platform": "ground"},
    ),
    "ExploreDrone-v0": ("as Explore3D-v0 with a drone: x, y, z and yaw, the camera level", {"platform": "drone"}),
}


def register_3d_envs() -> list[str]:
    """Register every id of :data:`VARIANTS3D` that is not registered yet; return the full ids.
    ``gymnasium.make_vec`` batches them natively (:class:`envs.vector3d.Explore3DVectorEnv`)."""
    ids = []
    for name, (_, kwargs) in VARIANTS3D.items():
        env_id = f"{NAMESPACE}/{name}"
        ids.append(env_id)
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="envs.explore3d:Explore3DEnv",
                vector_entry_point="envs.vector3d:Explore3DVectorEnv",
                kwargs=dict(kwargs),
            )
    return ids


def register_envs() -> list[str]:
    """Register every id of :data:`VARIANTS` that is not registered yet; return the full ids."""
    ids = []
    for name, (_, kwargs) in VARIANTS.items():
        env_id = f"{NAMESPACE}/{name}"
        ids.append(env_id)
        if env_id in gym.registry:
            continue
        folder = name == "ExploreFolder-v0"
        gym.register(
            id=env_id,
            entry_point="envs.registration:make_folder_env" if folder else "envs.env:ActiveMappingEnv",
            vector_entry_point=(
                "envs.registration:make_folder_vector_env" if folder else "envs.vector:ActiveMappingVectorEnv"
            ),
            kwargs=dict(kwargs),
        )
    return ids


def register_view_envs() -> list[str]:
    """Register every id of :data:`VIEW_VARIANTS` that is not registered yet; return the full ids."""
    ids = []
    for name, (_, entry_point, kwargs) in VIEW_VARIANTS.items():
        env_id = f"{NAMESPACE}/{name}"
        ids.append(env_id)
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs))
    return ids
