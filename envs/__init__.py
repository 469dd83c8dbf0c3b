"""exactmap's Gymnasium active-mapping environments (built on :mod:`ism`).

Importing this package registers the ``exactmap/`` ids (:data:`envs.registration.VARIANTS`), so both
``gymnasium.make("envs:exactmap/Explore-v0")`` and ``import envs; gymnasium.make("exactmap/Explore-v0")``
work.
"""

from envs.config import EnvConfig
from envs.env import ActiveMappingEnv
from envs.generators import GENERATORS, hall_map, maze_map, paper_map, rooms_map
from envs.loaders import MapFolder, load_image_map, load_ros_map, save_image_map, save_ros_map
from envs.mapfiles import load_map
from envs.maps import GridMap, MapFrame, ReachableRegion, reachable_region
from envs.registration import VARIANTS, VARIANTS3D, VIEW_VARIANTS, register_3d_envs, register_envs, register_view_envs
from envs.robot import Action
from envs.vector import ActiveMappingVectorEnv
from envs.wrappers import EgocentricCrop, EgocentricCropVector

__all__ = [
    "GENERATORS",
    "VARIANTS",
    "VIEW_VARIANTS",
    "VARIANTS3D",
    "ENV3D_IDS",
    "Action",
    "ActiveMappingEnv",
    "ActiveMappingVectorEnv",
    "EgocentricCrop",
    "EgocentricCropVector",
    "EnvConfig",
    "GridMap",
    "MapFrame",
    "MapFolder",
    "ReachableRegion",
    "hall_map",
    "load_image_map",
    "load_map",
    "load_ros_map",
    "maze_map",
    "paper_map",
    "reachable_region",
    "register_envs",
    "register_view_envs",
    "register_3d_envs",
    "rooms_map",
    "save_image_map",
    "save_ros_map",
]

ENV_IDS = register_envs()
#: The decision-level ids (:data:`envs.registration.VIEW_VARIANTS`), apart from :data:`ENV_IDS`:
#: they are not :class:`envs.ActiveMappingEnv` and have no vector entry point.
VIEW_ENV_IDS = register_view_envs()
#: The 3-D ids (:data:`envs.registration.VARIANTS3D`): a ground robot and a drone in worlds of voxels.
ENV3D_IDS = register_3d_envs()
