"""The egocentric crop the SB3 baselines see (:class:`envs.EgocentricCrop`): its defaults and its checks.

Torch-free, so that the env actors of :mod:`agents.rl.ray_vec_env` and the evaluation harness read
the defaults without loading the learning stack.
"""

from __future__ import annotations

from typing import Any

import envs
from envs import EgocentricCrop
from envs.keys import check_keys

__all__ = ["CROP_KEYS", "CROP_KWARGS", "crop_settings"]

#: The crop the models see by default (see :class:`envs.EgocentricCrop`).
CROP_KWARGS: dict[str, Any] = {"size": 48, "rotate": True, "trail": True}

#: The settings a training run's crop may change (:func:`crop_settings`).
CROP_KEYS = ("size", "rotate", "trail", "outside", "overview")


def crop_settings(crop_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """:data:`CROP_KWARGS` with ``crop_kwargs`` over it; refuses a key outside :data:`CROP_KEYS`
    (naming the closest) and, at the crop's own checks, a bad value, naming the setting."""
    if crop_kwargs is None:
        return dict(CROP_KWARGS)
    if not isinstance(crop_kwargs, dict):
        raise TypeError(f"crop_kwargs must be a dict of crop settings {list(CROP_KEYS)}, got {crop_kwargs!r}")
    check_keys(crop_kwargs, CROP_KEYS, "crop setting(s)")
    crop = {**CROP_KWARGS, **crop_kwargs}
    EgocentricCrop(envs.ActiveMappingEnv(), **crop)  # the crop's own checks, before anything is built on it
    return crop
