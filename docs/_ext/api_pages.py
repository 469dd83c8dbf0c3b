"""Write ``docs/api/{ism,envs,agents}.md`` from the package tree: one section per room, one per module.

Run from the repository's root after adding, moving or removing a module
(``python docs/_ext/api_pages.py``); ``tests/test_docs.py`` fails while a module has no section.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: What each package's page says under its title.
TITLES = {
    "ism": "The map core: grids, rays, sensor models, the exact ISM and its baselines, information gain.",
    "envs": "The Gymnasium environments, their maps, the simulator core, wrappers and the view env's navigation.",
    "agents": "Exploration policies, learned agents, the evaluation harness and parallel runs.",
}


def _automodule(name: str, members: bool = True) -> list[str]:
    options = [] if members else ["   :no-members:"]
    return ["```{eval-rst}", f".. automodule:: {name}", *options, "```", ""]


def _public(package: str) -> list[pkgutil.ModuleInfo]:
    """The package's modules and subpackages that do not start with ``_``: modules first, by name."""
    found = pkgutil.iter_modules(importlib.import_module(package).__path__)
    return sorted((i for i in found if not i.name.startswith("_")), key=lambda i: (i.ispkg, i.name))


def page(package: str) -> str:
    """The API page of ``package``: its docstring, a section per module, then a section per room."""
    lines = [
        f"% API reference of the `{package}` package: one section per module, from its docstrings (autodoc).",
        "% Written by docs/_ext/api_pages.py from the package tree (rerun it after adding, moving or",
        "% removing a module); tests/test_docs.py checks that every public module has a section.",
        "",
        f"# `{package}`",
        "",
        TITLES[package],
        "",
        *_automodule(package, members=False),
    ]
    infos = _public(package)
    modules = [i for i in infos if not i.ispkg]
    if modules:
        lines += [f"## The modules of `{package}`", ""]
        for info in modules:
            lines += [f"### `{package}.{info.name}`", "", *_automodule(f"{package}.{info.name}")]
    for room in (i for i in infos if i.ispkg):
        name = f"{package}.{room.name}"
        lines += [f"## `{name}`", "", *_automodule(name, members=False)]
        for info in _public(name):
            lines += [f"### `{name}.{info.name}`", "", *_automodule(f"{name}.{info.name}")]
    return "\n".join(lines).rstrip() + "\n"


def main() -> None:
    sys.path.insert(0, str(ROOT))
    for package in TITLES:
        (ROOT / "docs" / "api" / f"{package}.md").write_text(page(package))


if __name__ == "__main__":
    main()
