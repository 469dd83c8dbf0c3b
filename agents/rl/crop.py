"""The egocentric crop the SB3 baselines see (:class:`envs.EgocentricCrop`): its defaults and its checks.

Torch-free, so that the env actors of :mod:`agents.rl.ray_vec_env` and the evaluation harness read
the defaults without loading the learning stack.
"""

from __future__ import annotations

from typing import Any

import envs
from envs import EgocentricCrop
from envs.keys import check_keys
from envs.wrappers3d import check_projection_size

__all__ = ["CROP3D_KWARGS", "CROP_KEYS", "CROP_KWARGS", "crop_settings"]

#: The crop the models see by default (see :class:`envs.EgocentricCrop`).
CROP_KWARGS: dict[str, Any] = {"size": 48, "rotate": True, "trail": True}

#: The settings a training run's crop may change (:func:`crop_settings`).
CROP_KEYS = ("size", "rotate", "trail", "outside", "overview")

#: The 3-D ids' crop by default (:class:`envs.wrappers3d.Projection25D`), of which only ``size`` may change.
CROP3D_KWARGS: dict[str, Any] = {"size": 48}


def crop_settings(crop_kwargs: dict[str, Any] | None, env_id: str | None = None) -> dict[str, Any]:
    """:data:`CROP_KWARGS` with ``crop_kwargs`` over it (:data:`CROP3D_KWARGS` for a 3-D ``env_id``);
    refuses a key outside :data:`CROP_KEYS` (``size`` for 3-D; naming the closest) and, at the
    crop's own checks, a bad value, naming the setting."""
    three_d = env_id in envs.ENV3D_IDS
    defaults, keys = (CROP3D_KWARGS, ("size",)) if three_d else (CROP_KWARGS, CROP_KEYS)
    if crop_kwargs is None:
        return dict(defaults)
    if not isinstance(crop_kwargs, dict):
        raise TypeError(f"crop_kwargs must be a dict of crop settings {list(keys)}, got {crop_kwargs!r}")
    check_keys(crop_kwargs, keys, "crop setting(s)")
    crop = {**defaults, **crop_kwargs}
    if three_d:
        check_projection_size(crop["size"])
    else:
        EgocentricCrop(envs.ActiveMappingEnv(), **crop)  # the crop's own checks, before anything is built on it
    return crop
