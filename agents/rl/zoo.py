"""Hyperparameter files in the RL Zoo's format (``hyperparams/ppo.yml``), read by ``scripts/train.py --hyperparams``.

One YAML file per algorithm; each top-level key is an env id, its value the settings for that env::

    exactmap/ExploreViews-v0:
      n_timesteps: !!float 6e4     # the run's total env steps (train.py --steps overrides it)
      n_envs: 4                    # envs stepped together (--n-envs overrides it)
      policy: MultiInputPolicy     # must be the policy the algorithm uses here
      n_steps: 64                  # every other key: an argument of the algorithm's constructor
      learning_rate: !!float 3e-4

The files the package ships are in ``agents/rl/hyperparams/`` (:func:`packaged_file`). What the Zoo
writes as Python code is refused rather than evaluated: ``policy_kwargs`` must be a mapping (not
the Zoo's ``"dict(...)"`` string), and schedules (``lin_3e-4``) are not read. The Zoo keys this
project does not implement (``normalize``, ``frame_stack``, ``env_wrapper``, ``callback``, ...) are
refused with the others, naming the key.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from envs.loaders import yaml_problem

__all__ = ["ZooEntry", "load_zoo_hyperparams", "packaged_file"]

#: The folder of the packaged hyperparameter files.
PACKAGED_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Constructor arguments set by the project itself, never by a file.
_RESERVED = {"policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model", "self"}
#: Above this size a file is not a hyperparameter file.
MAX_FILE_BYTES = 1 << 20


class ZooEntry(NamedTuple):
    """One env's entry: the algorithm's arguments, and the run settings it gives (None if it does not)."""

    hyperparams: dict[str, Any]
    n_timesteps: int | None
    n_envs: int | None


def packaged_file(algo: str) -> Path:
    """``agents/rl/hyperparams/<algo>.yml``."""
    return PACKAGED_DIR / f"{algo}.yml"


def _positive_int(value: Any, key: str, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 1 or int(value) != value:
        raise ValueError(f"{where}: {key!r} must be a positive whole number, got {value!r}")
    return int(value)


def load_zoo_hyperparams(path: str | Path, env_id: str, algo_class: type, policy: str) -> ZooEntry:
    """The entry for ``env_id`` in a Zoo-format file, checked against ``algo_class``'s arguments.

    :param path: the YAML file.
    :param env_id: the env trained on; its entry must be in the file.
    :param algo_class: the SB3 algorithm class whose constructor the keys must name.
    :param policy: the policy the project uses for this algorithm; a ``policy`` key must equal it.
    :raises FileNotFoundError: when the file is missing.
    :raises ValueError: for a file that is not a YAML mapping of env ids, a missing entry, or a key
        that is wrong (named, with the allowed ones).
    """
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"hyperparameter file {str(file)!r} not found")
    if file.stat().st_size > MAX_FILE_BYTES:
        raise ValueError(f"{file} is larger than a hyperparameter file can be ({MAX_FILE_BYTES} bytes)")
    try:
        data = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as err:
        raise ValueError(f"{file} is not a YAML file: {yaml_problem(err)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{file} must map env ids to their settings, got {type(data).__name__}")
    if env_id not in data:
        raise ValueError(f"{file} has no entry for {env_id!r}; it has {sorted(map(str, data))}")
    entry = data[env_id]
    where = f"{file} [{env_id}]"
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a mapping of settings, got {entry!r}")
    allowed = sorted(set(inspect.signature(algo_class).parameters) - _RESERVED)
    params: dict[str, Any] = {}
    n_timesteps = n_envs = None
    for key, value in entry.items():
        if key == "n_timesteps":
            n_timesteps = _positive_int(value, key, where)
        elif key == "n_envs":
            n_envs = _positive_int(value, key, where)
        elif key == "policy":
            if value != policy:
                raise ValueError(f"{where}: 'policy' must be {policy!r} (the policy used here), got {value!r}")
        elif key not in allowed:
            raise ValueError(
                f"{where}: unknown key {key!r}; allowed: n_timesteps, n_envs, policy and {algo_class.__name__}'s "
                f"arguments {allowed}"
            )
        elif key == "policy_kwargs" and not isinstance(value, dict):
            raise ValueError(f"{where}: 'policy_kwargs' must be a mapping (a 'dict(...)' string is not evaluated)")
        elif isinstance(value, str) and key in ("learning_rate", "clip_range", "clip_range_vf"):
            raise ValueError(f"{where}: {key!r} must be a number, got {value!r} (schedules are not read)")
        else:
            params[key] = value
    return ZooEntry(params, n_timesteps, n_envs)
