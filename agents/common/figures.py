"""Figures drawn into files, apart from pyplot: whatever backend the user's session has (a notebook,
``render_mode="human"``'s window) is left as it was, and no figure stays open after it is saved."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["save_figure", "subplots"]


def subplots(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """A new ``matplotlib.figure.Figure`` and its axes, as ``pyplot.subplots(*args, **kwargs)``
    makes them (``figsize`` goes to the figure, the rest to ``Figure.subplots``)."""
    from matplotlib.figure import Figure  # deferred for start-up time: matplotlib loads in about 0.5 s

    fig = Figure(figsize=kwargs.pop("figsize", None))
    return fig, fig.subplots(*args, **kwargs)


def save_figure(fig: Any, path: Path, **savefig: Any) -> None:
    """Write ``fig`` to ``path`` atomically (``savefig``'s keywords, e.g. ``dpi``, passed on)."""
    from agents.common.files import write_atomic  # deferred for start-up time: it loads ism (numba)

    write_atomic(path, lambda tmp: fig.savefig(tmp, **savefig))
