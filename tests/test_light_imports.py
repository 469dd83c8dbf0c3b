"""The packages import light: no torch, SB3, Ray, matplotlib or rosbags on ``import ism, envs, agents``,
and a planner-only evaluation worker runs its episodes without torch (issue 24, light imports).

Each check runs in a fresh interpreter, since this test process has loaded everything already.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "stable_baselines3", "sb3_contrib", "ray", "matplotlib", "rosbags")


def loaded_after(code: str) -> list[str]:
    """The heavy modules in ``sys.modules`` after ``code`` ran in a new interpreter."""
    roots = "{m.split('.')[0] for m in sys.modules}"
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted({roots} & {set(HEAVY)!r})))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize("package", ["ism", "envs", "agents"])
def test_importing_a_package_loads_no_heavy_module(package):
    assert loaded_after(f"import {package}") == []


def test_the_public_planner_names_load_no_heavy_module():
    code = "import agents, envs\nagents.FrontierAgent, agents.InfoGainAgent, agents.make_agent, agents.AGENTS"
    assert loaded_after(code) == []


@pytest.mark.slow
def test_a_learned_agent_name_loads_torch_when_asked_for():
    assert "torch" in loaded_after("import agents\nagents.SB3Agent")


def test_a_planner_only_worker_runs_episodes_without_torch():
    code = (
        "from agents.common.records import describe_settings\n"
        "from agents.parallel.spec import EvalSpec, run_task\n"
        "settings = {'max_steps': 20}\n"
        "names = ('random', 'frontier', 'infogain')\n"
        "spec = EvalSpec('exactmap/Explore-v0', settings, names, 0, None, None, describe_settings(settings))\n"
        "for name in spec.agents:\n"
        "    outcome = run_task(spec, name, 1)\n"
        "    assert outcome.error is None, outcome.error\n"
    )
    assert loaded_after(code) == []
