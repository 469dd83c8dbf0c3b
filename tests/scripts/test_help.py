"""Every script's ``--help`` is light (issue 24): it loads no numba, scipy, torch, SB3, matplotlib or Ray,
so it answers at once; and the ``exactmap-*`` entry points name importable ``main`` functions that
answer ``--help`` too.

These are the end-to-end runs of the scripts themselves (each in a fresh interpreter, since this
test process has loaded everything already); the other tests call the library's commands
(:mod:`agents.commands`). Nothing here is timed: ``scripts/benchmark.py`` measures ``cli_help_s``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    tomllib = None

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted(p.stem for p in (ROOT / "scripts").glob("*.py"))
HEAVY = ("numba", "scipy", "torch", "stable_baselines3", "sb3_contrib", "matplotlib", "ray", "envs")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's packages, whatever is installed


def loaded_by_help(argv_code: str) -> dict:
    """Status and heavy modules of ``--help`` run by ``argv_code`` (Python that ends in SystemExit)."""
    probe = (
        "import json, sys\n"
        f"HEAVY = {json.dumps(list(HEAVY))}\n"
        "status = None\n"
        "try:\n" + "".join(f"    {line}\n" for line in argv_code.splitlines()) + "except SystemExit as stop:\n"
        "    status = stop.code\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & set(HEAVY))\n"
        "print('\\nLOADED ' + json.dumps({'status': status, 'heavy': heavy}))\n"
    )
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=ENV, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert "usage:" in run.stdout, run.stdout + run.stderr
    return json.loads(run.stdout.rsplit("LOADED ", 1)[1])


def test_every_script_is_found():
    assert set(SCRIPTS) >= {"benchmark", "evaluate", "map_log", "regenerate_docs", "reproduce_paper", "soak", "train"}


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_scripts_help_loads_no_heavy_module(script):
    path = ROOT / "scripts" / f"{script}.py"
    code = f"import runpy\nsys.argv = [{str(path)!r}, '--help']\nrunpy.run_path(sys.argv[0], run_name='__main__')"
    assert loaded_by_help(code) == {"status": 0, "heavy": []}


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_script_file_answers_help(script):
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / f"{script}.py"), "--help"], capture_output=True, text=True, env=ENV
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("usage:") and "(default:" in run.stdout


def entry_points() -> dict[str, str]:
    """``[project.scripts]`` of pyproject.toml (none read on Python 3.10, which has no tomllib)."""
    if tomllib is None:
        return {}
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)["project"]["scripts"]


@pytest.mark.skipif(tomllib is None, reason="reads pyproject.toml with tomllib (Python 3.11+)")
def test_the_entry_points_are_the_five_commands():
    assert set(entry_points()) == {
        "exactmap-evaluate",
        "exactmap-train",
        "exactmap-map-log",
        "exactmap-map-depth",
        "exactmap-benchmark",
    }


@pytest.mark.parametrize("name", sorted(entry_points()))
def test_an_entry_points_target_is_importable_and_answers_help_light(name):
    module, _, function = entry_points()[name].partition(":")
    assert module.startswith("agents.commands.") and function == "main"
    code = f"from {module} import {function}\n{function}(['--help'])"
    assert loaded_by_help(code) == {"status": 0, "heavy": []}
