"""Unknown keys in settings dicts: refused with the allowed keys and a "did you mean".

A misspelt nested setting (``sensor={"preset": "lidar", "range_m": 5}``) would otherwise reach a
factory as an unexpected keyword deep inside a reset, or be silently ignored. Every settings dict
of the env (the top-level settings, ``sensor``, ``ism_options``, ``map_kwargs``,
``map_dir_kwargs``) is checked here, once, at the boundary.
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Callable, Iterable, Mapping

__all__ = ["check_keys", "keyword_names", "unknown_keys_message"]


def keyword_names(fn: Callable, skip: int = 0) -> list[str]:
    """The names a caller may pass to ``fn`` as keywords, leaving out its first ``skip`` parameters
    (``self``, an rng, a path) and any ``*args`` / ``**kwargs``."""
    params = list(inspect.signature(fn).parameters.values())[skip:]
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return [p.name for p in params if p.kind in kinds]


def unknown_keys_message(unknown: Iterable[str], allowed: Iterable[str], what: str) -> str:
    """``unknown <what> 'range_m' (did you mean 'max_range_m'?); allowed: [...]``."""
    allowed = sorted(allowed)
    parts = []
    for key in unknown:
        close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.5)  # 0.5: a swapped pair ("rnage") too
        parts.append(f"{key!r} (did you mean {close[0]!r}?)" if close else repr(key))
    return f"unknown {what} {', '.join(parts)}; allowed: {allowed if allowed else 'none'}"


def check_keys(given: Mapping, allowed: Iterable[str], what: str) -> None:
    """Raise ``TypeError`` (as Python does for an unexpected keyword) when ``given`` has a key
    outside ``allowed``; the message lists the allowed keys and the closest match of each unknown one.

    :param given: the dict to check.
    :param allowed: the keys it may have.
    :param what: how the message names the keys, e.g. ``"key(s) of sensor"``.
    """
    allowed = list(allowed)
    unknown = [k for k in given if k not in allowed]
    if unknown:
        raise TypeError(unknown_keys_message(unknown, allowed, what))
