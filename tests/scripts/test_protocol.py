"""A named protocol through scripts/evaluate.py, and agents of your own in the harness."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

import envs  # noqa: F401
from agents.evaluation import protocol as protocol_module
from agents.evaluation.protocol import PROTOCOLS, MapSet, Protocol
from agents.evaluation.runner import read_episodes
from agents.registry import check_agent_names, is_agent_name, load_own_agent
from envs import save_image_map
from envs.generators import rooms_map
from envs.registration import DUNGEON_KWARGS

QUIET = ["--no-progress"]

OWN_AGENTS = textwrap.dedent(
    '''
    from agents import Agent


    def spin(obs, info):
        """Turn left, always."""
        return 1


    class Forward(Agent):
        def act(self, obs, info=None):
            if info is not None and info.get("collided"):
                return int(self.rng.integers(1, 3))
            return 0


    NOT_AN_AGENT = 3
    '''
)


@pytest.fixture
def own_agents(tmp_path):
    path = tmp_path / "my_agents.py"
    path.write_text(OWN_AGENTS)
    return path


@pytest.fixture
def tiny_protocol(monkeypatch, tmp_path):
    """exactmap-v1's structure at test size: generated maps, a data folder with a split, your own folder."""
    data = tmp_path / "data"
    (data / "plans").mkdir(parents=True)
    for k in range(4):
        save_image_map(rooms_map(np.random.default_rng(k), shape=(40, 40)), data / "plans" / f"{k + 1}.png")
    small = {"max_steps": 12}
    episodes, seeds = {"test": 3, "validation": 2}, {"test": 0, "validation": 500}
    plans = {
        "test": {**small, "map_dir_kwargs": {"pixel_m": 0.1, "files": [2, 4]}},
        "validation": {**small, "map_dir_kwargs": {"pixel_m": 0.1, "files": [0, 2]}},
    }
    tiny = Protocol(
        "tiny-v0",
        (
            MapSet("generated", "exactmap/Explore-v0", "generated", episodes, seeds,
                   {"test": small, "validation": small}),
            MapSet("plans", "exactmap/ExploreFolder-v0", "plans", {"test": 2, "validation": 2}, seeds, plans,
                   data_folder="plans"),
            MapSet("folder", "exactmap/ExploreFolder-v0", "yours", {"test": 2, "validation": 2}, seeds,
                   {"test": small, "validation": small}, own_folder=True),
        ),
    )  # fmt: skip
    monkeypatch.setitem(PROTOCOLS, "tiny-v0", tiny)
    monkeypatch.setenv("EXACTMAP_DATA", str(data))
    return data


def test_exactmap_v1_is_fixed():
    """What exactmap-v1 runs: a published protocol never changes (a change is a new version)."""
    v1 = PROTOCOLS["exactmap-v1"]
    record = v1.record("test")
    assert record["sets"]["generated"] == {
        "env_id": "exactmap/Explore-v0", "about": v1.sets[0].about, "episodes": 50, "seed": 0, "settings": {},
        "data_folder": None, "own_folder": False,
    }  # fmt: skip
    dungeon = v1.record("test")["sets"]["dungeon"]
    assert (dungeon["episodes"], dungeon["seed"], dungeon["data_folder"]) == (40, 0, "maps/dungeon")
    assert dungeon["settings"] == {"map_dir_kwargs": {**DUNGEON_KWARGS, "files": [80, 100]}}
    validation = v1.record("validation")["sets"]["dungeon"]
    assert (validation["episodes"], validation["seed"]) == (50, 20000)
    assert validation["settings"]["map_dir_kwargs"]["files"] == [0, 80]  # the test plans are never validated on
    assert protocol_module._DUNGEON_KWARGS == DUNGEON_KWARGS


def test_a_protocol_runs_every_set_into_its_folder_and_gathers_the_tables(
    tiny_protocol, own_agents, command_of, tmp_path, capsys
):
    own_dir = tmp_path / "mine"
    own_dir.mkdir()
    save_image_map(rooms_map(np.random.default_rng(9), shape=(32, 48)), own_dir / "a.png")
    out = tmp_path / "proto"
    agents = f"frontier,{own_agents}:spin"
    args = ["--protocol", "tiny-v0", "--agents", agents, "--map-dir", str(own_dir), "--pixel-m", "0.1"]
    assert command_of("evaluate").main([*args, "--out", str(out), *QUIET]) == 0
    printed = capsys.readouterr().out
    assert "protocol tiny-v0 (test split)" in printed
    for name, episodes in (("generated", 3), ("plans", 2), ("folder", 2)):
        rows = read_episodes(out / name / "episodes.csv")
        assert sorted({r["agent"] for r in rows}) == sorted(agents.split(","))
        assert len(rows) == 2 * episodes
    plans = {r["map_name"] for r in read_episodes(out / "plans" / "episodes.csv")}
    assert plans == {"3", "4"}  # the test split: files [2, 4) of the folder
    report = (out / "protocol.md").read_text()
    assert report.count("| agent |") == 3 and "## plans" in report and "Paired, entropy AUC" in report
    record = json.loads((out / "protocol.json").read_text())
    assert record["protocol"] == "tiny-v0" and record["ran"] == ["generated", "plans", "folder"]
    run = json.loads((out / "generated" / "run.json").read_text())
    assert run["config"]["seed"] == 0 and run["config"]["episodes"] == 3
    # The same command continues: nothing reruns, the tables are the same.
    assert command_of("evaluate").main([*args, "--out", str(out), *QUIET]) == 0
    assert (out / "protocol.md").read_text() == report


def test_the_validation_split_takes_other_seeds_and_plans(tiny_protocol, command_of, tmp_path):
    out = tmp_path / "val"
    args = ["--protocol", "tiny-v0", "--split", "validation", "--sets", "plans", "--agents", "frontier"]
    assert command_of("evaluate").main([*args, "--out", str(out), *QUIET]) == 0
    rows = read_episodes(out / "plans" / "episodes.csv")
    assert {r["map_name"] for r in rows} == {"1", "2"} and {r["seed"] for r in rows} == {500, 501}
    assert not (out / "generated").exists()


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--episodes", "3"], "fixes --episodes"),
        (["--env", "exactmap/ExploreMaze-v0"], "fixes --env"),
        (["--seed", "4"], "fixes --seed"),
        (["--sets", "generated,nope"], "distinct names"),
        (["--sets", "folder"], "give it with --map-dir"),
    ],
)
def test_a_protocol_refuses_what_it_fixes_or_lacks(extra, match, tiny_protocol, command_of, tmp_path, capsys):
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--protocol", "tiny-v0", *extra, "--out", str(tmp_path / "x")])
    assert match in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_missing_data_folder_names_the_variable_and_the_sets_that_run(tiny_protocol, command_of, tmp_path, capsys,
                                                                         monkeypatch):  # fmt: skip
    monkeypatch.setenv("EXACTMAP_DATA", str(tmp_path / "nowhere"))
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--protocol", "tiny-v0", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert "$EXACTMAP_DATA" in err and "--sets generated" in err


def test_split_and_sets_need_a_protocol(command_of, tmp_path, capsys):
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--sets", "generated", "--out", str(tmp_path / "x")])
    assert "apply to --protocol only" in capsys.readouterr().err


def test_own_agents_load_by_module_or_file(own_agents, monkeypatch):
    import gymnasium as gym

    from agents import Agent
    from agents.base import FunctionAgent
    from agents.registry import make_agent

    env = gym.make("exactmap/Explore-v0")
    spin = make_agent(f"{own_agents}:spin", env)
    assert isinstance(spin, FunctionAgent) and spin.name == f"{own_agents}:spin" and spin.act({}, None) == 1
    forward = make_agent(f"{own_agents}:Forward", env)
    assert isinstance(forward, Agent) and forward.act({}, {"collided": False}) == 0
    monkeypatch.syspath_prepend(str(own_agents.parent))
    assert make_agent("my_agents:Forward", env).act({}, None) == 0  # an importable module
    assert is_agent_name("pkg.mod:Name") and is_agent_name("frontier") and not is_agent_name("nope")


@pytest.mark.parametrize(
    ("name", "error", "match"),
    [
        ("no_such_module_xyz:Agent", ValueError, "cannot load agent"),
        ("{file}:missing", ValueError, "cannot load agent"),
        ("{file}:NOT_AN_AGENT", TypeError, "must be an agents.Agent subclass or a function"),
        ("/nowhere/x.py:f", ValueError, "no file"),
        ("json:JSONDecoder", TypeError, "not an agents.Agent subclass"),
    ],
)
def test_bad_own_agents_are_refused_by_name(name, error, match, own_agents):
    with pytest.raises(error, match=match):
        load_own_agent(name.format(file=own_agents))


def test_agent_names_are_checked_once_for_the_command_and_the_config(command_of, tmp_path, capsys):
    with pytest.raises(ValueError, match="a name given twice"):
        check_agent_names(["frontier", "frontier"])
    with pytest.raises(SystemExit):
        command_of("evaluate").main(["--agents", "frontier,nope", "--out", str(tmp_path / "x")])
    assert "package.module:Name or path/to/file.py:Name" in capsys.readouterr().err


def test_own_agents_run_in_worker_processes(own_agents, command_of, tmp_path):
    out = tmp_path / "w"
    args = ["--agents", f"{own_agents}:Forward,random", "--episodes", "2", "--workers", "2", "--env-kwargs",
            '{"max_steps": 10}', "--out", str(out), *QUIET]  # fmt: skip
    assert command_of("evaluate").main(args) == 0
    rows = read_episodes(out / "episodes.csv")
    assert sorted(r["agent"] for r in rows) == sorted([f"{own_agents}:Forward"] * 2 + ["random"] * 2)


def test_agent_file_names_are_the_names_where_they_are_safe():
    from agents.registry import AGENTS, agent_file_name

    assert all(agent_file_name(name) == name for name in AGENTS)
    assert agent_file_name("fast") == "fast"
    a, b = agent_file_name("one/my.py:Agent"), agent_file_name("two/my.py:Agent")
    assert a.startswith("my.py_Agent-") and b.startswith("my.py_Agent-") and a != b
    assert agent_file_name("..") != ".." and "/" not in agent_file_name("pkg.mod:Name")
