"""What the run configs share (:class:`agents.rl.config.TrainConfig`, :class:`agents.evaluation.config.EvalConfig`):
built from a dict with misspelt keys refused by the closest name (as :class:`envs.EnvConfig` refuses them),
values checked by name, and a JSON record that reads back into the same config.

Light on purpose: a script's parser reads its defaults from these classes, so this module loads no
numpy, numba, envs or torch (the key check imports :mod:`envs.keys` when it runs).
"""

from __future__ import annotations

import dataclasses
import json
import numbers
import os
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "RunConfig",
    "as_path",
    "check_choice",
    "check_count",
    "check_optional_mapping",
    "check_positive",
    "json_value",
]

C = TypeVar("C", bound="RunConfig")


def check_count(value: Any, name: str, least: int, what: str | None = None) -> int:
    """``value`` as an int of at least ``least``, or a ValueError naming ``name`` and what is
    allowed (bools refused; numpy integers taken).

    The configs' one count check. The library's is :func:`ism._checks.check_positive_int`; this one
    stays apart because a script's parser reads these classes, and importing ``ism`` loads numba.
    """
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < least:
        raise ValueError(f"{name} must be {what or f'an integer of at least {least}'}, got {value!r}")
    return int(value)


def check_positive(value: Any, name: str, optional: bool = False) -> None:
    """Refuse ``value`` unless it is an int >= 1 (or None, when ``optional``), naming ``name``."""
    if not (optional and value is None):
        check_count(value, name, 1, "a positive integer or None" if optional else "a positive integer")


def check_choice(value: Any, name: str, allowed: tuple[str, ...] | list[str]) -> None:
    """Refuse ``value`` unless it is one of ``allowed``, naming ``name`` and listing them."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


def check_optional_mapping(value: Any, name: str) -> None:
    """Refuse ``value`` unless it is a dict (a JSON object) or None."""
    if value is not None and not isinstance(value, dict):
        raise TypeError(f"{name} must be a dict of settings (a JSON object) or None, got {type(value).__name__}")


def json_value(value: Any) -> Any:
    """``value`` as JSON writes it: paths as strings, tuples as lists (nested)."""
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, (tuple, list)):
        return [json_value(v) for v in value]
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    return value


class RunConfig:
    """Mixin of the frozen run-config dataclasses: :meth:`from_dict`, :meth:`to_dict`, :meth:`replace`,
    :meth:`default`. Subclasses are ``@dataclass(frozen=True)`` and check their values in ``__post_init__``."""

    #: How a refusal of unknown keys names them (``"train setting(s)"``).
    WHAT = "setting(s)"

    @classmethod
    def field_names(cls) -> list[str]:
        """The config's fields, in order."""
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def default(cls, name: str) -> Any:
        """The default of field ``name`` (the one definition a script's parser shows)."""
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if f.name == name:
                if f.default is not dataclasses.MISSING:
                    return f.default
                if f.default_factory is not dataclasses.MISSING:
                    return f.default_factory()
                raise KeyError(f"{cls.__name__}.{name} has no default")
        raise KeyError(f"{cls.__name__} has no field {name!r}")

    @classmethod
    def from_dict(cls: type[C], data: dict[str, Any]) -> C:
        """The config of ``data``; a key that is no field is refused (``TypeError``) with the closest one."""
        # Deferred for start-up time: envs.keys loads with the envs package (its kernels).
        from envs.keys import check_keys

        if not isinstance(data, dict):
            raise TypeError(f"{cls.__name__}.from_dict takes a dict, got {type(data).__name__}")
        check_keys(data, cls.field_names(), cls.WHAT)
        return cls(**data)

    @classmethod
    def _from_record(cls: type[C], run_dir: str | Path, file_name: str, maker: str) -> C:
        """The config recorded under ``"config"`` in ``run_dir/file_name``, ``out`` set to ``run_dir``.

        :param maker: what writes that file (``"evaluate()"``), for the messages.
        :raises FileNotFoundError: without the file.
        :raises ValueError: for a file that is not JSON or holds no config record (a run of a release
            before 0.2).
        """
        path = Path(run_dir) / file_name
        if not path.is_file():
            raise FileNotFoundError(f"{path} not found: a folder written by {maker} holds one")
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ValueError(f"{path} is not valid JSON: {err}") from None
        if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
            raise ValueError(f"{path} holds no 'config' record (written by {maker} since 0.2)")
        return cls.from_dict({**record["config"], "out": Path(run_dir)})

    def record(self) -> dict[str, Any]:
        """The fields for a run folder's record (``run.json``, ``config.json``) without ``out``, the
        folder the record lies in (:meth:`_from_record` reads it from there, so a moved folder still
        reads). Env settings that JSON cannot hold (a ``GridMap``) are recorded by their description
        (:func:`agents.common.records.describe_settings`), which does not read back into a map."""
        record = self.to_dict()
        record.pop("out", None)
        env_kwargs = getattr(self, "env_kwargs", None)
        try:
            json.dumps(record.get("env_kwargs"))
        except TypeError:
            # Deferred for start-up time: the records read maps, so they load numpy and the envs.
            from agents.common.records import describe_settings

            record["env_kwargs"] = describe_settings(env_kwargs)
        return record

    def replace(self: C, **changes: Any) -> C:
        """A copy with ``changes`` (checked as :meth:`from_dict` checks them)."""
        return type(self).from_dict({**self.to_fields(), **changes})

    def to_fields(self) -> dict[str, Any]:
        """The fields as they are (no copy of nested values)."""
        return {name: getattr(self, name) for name in self.field_names()}

    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON (paths as strings); :meth:`from_dict` reads it back into an equal config."""
        return {name: json_value(value) for name, value in self.to_fields().items()}

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=2)


def as_path(value: Any, name: str) -> Path:
    """``value`` (a str or a path) as a Path, or a TypeError naming ``name``."""
    if isinstance(value, (str, os.PathLike)) and os.fspath(value).strip():
        return Path(value)
    raise TypeError(f"{name} must be a path (a str or os.PathLike), got {value!r}")
