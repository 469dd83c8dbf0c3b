"""The Ray backend on one local instance (two CPUs, no dashboard) shared by the module: evaluation
with the serial results, a Ray worker killed mid-episode, RayVecEnv's rollouts against the local
batch in a short PPO run, and scripts/train.py --backend ray with a resume."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytestmark = [pytest.mark.ray, pytest.mark.slow]

import agents.commands.train as train_command  # noqa: E402
from agents.common.raycluster import ray_session  # noqa: E402
from agents.evaluation.runner import EpisodesFailed, evaluate, read_episodes  # noqa: E402
from agents.rl.ray_vec_env import RayVecEnv  # noqa: E402
from agents.rl.sb3 import make_model, make_training_vec_env  # noqa: E402
from tests.agents.parallel_cases import (  # noqa: E402
    CASE,
    assert_same_results,
    killing_the_first,
    map_folder_with_a_broken_map,
    run_case,
)

ROOT = Path(__file__).resolve().parents[2]
SHORT = {"max_steps": 25}


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    with ray_session(None, num_cpus=2):  # include_dashboard=False, the sandbox's variables set
        yield


def test_ray_tasks_give_the_serial_results(serial_case, tmp_path):
    messages: list[str] = []
    run_case(tmp_path / "ray", backend="ray", log=messages.append)
    assert_same_results(serial_case, tmp_path / "ray")
    n = len(CASE["agents"]) * CASE["episodes"]
    assert [m for m in messages if m.startswith(f"ray: {n} episodes on node ")], messages


def _task_pids(name: str) -> list[int]:
    """Processes whose title is ``ray::<name>``: Ray workers running that task now."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                title = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")[0]
            except OSError:
                continue
            if title == f"ray::{name}".encode():
                found.append(int(entry))
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the worker through /proc")
def test_a_teams_ray_tasks_give_its_local_rows(tmp_path):
    # A team policy (a coordinated planner, and the shipped PPO model per robot) as one Ray task per episode.
    settings = {"robots": 2, "agents": ("frontier-coord", "ppo"), "episodes": 2, "env_kwargs": SHORT}
    here = evaluate(tmp_path / "here", progress=False, log=None, **settings)
    there = evaluate(tmp_path / "ray", progress=False, log=None, backend="ray", workers=2, **settings)
    timed = {"wall_time_s", "decision_ms"}
    assert [{k: v for k, v in r.items() if k not in timed} for r in here] == [
        {k: v for k, v in r.items() if k not in timed} for r in there
    ]
    assert all(r["robots"] == 2 for r in there)


def test_a_killed_ray_worker_costs_a_retry(serial_case, tmp_path):
    messages: list[str] = []
    with killing_the_first(lambda: _task_pids("_episode_task")) as killed:
        run_case(tmp_path / "killed", backend="ray", log=messages.append)
    assert killed, "no Ray worker ran an episode"
    assert_same_results(serial_case, tmp_path / "killed")
    retries = [m for m in messages if " failed (" in m and "; retrying, attempt 2 of 3" in m]
    assert len(retries) == 1 and "Error" in retries[0].split(" failed (")[1], messages  # the cause, named


RAY_RUN = """
import glob, sys
from agents.evaluation.runner import evaluate
from tests.agents.parallel_cases import killing_the_first
from tests.agents.test_ray import _task_pids
before = set(glob.glob("/tmp/ray/session_*"))
with killing_the_first(lambda: _task_pids("_episode_task")) as killed:
    evaluate(sys.argv[1], agents=["frontier"], episodes=3, env_kwargs={"max_steps": 40}, progress=False,
             backend="ray", workers=2)
print("killed", killed, "left", sorted(set(glob.glob("/tmp/ray/session_*")) - before))
"""


def test_a_private_instance_prints_no_colour_codes_and_leaves_no_session_folder(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(RAY_RUN)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    env.pop("RAY_ADDRESS", None)
    done = subprocess.run([sys.executable, str(script), str(tmp_path / "out")], capture_output=True, text=True,
                          env=env, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    out = done.stdout + done.stderr
    assert "killed [" in done.stdout and "left []" in done.stdout, out[-2000:]
    assert "\x1b[" not in out, out[-2000:]  # a log file gets text
    assert "; retrying, attempt 2 of 3" in done.stderr, out[-2000:]


def test_a_bad_map_in_a_ray_task_is_reported_by_name_and_the_others_go_on(tmp_path):
    folder = map_folder_with_a_broken_map(tmp_path / "maps")  # broken.png is map 0 (episodes 0 and 3)
    kwargs = {"map_dir": str(folder), "map_dir_kwargs": {"pixel_m": 0.05}, "max_steps": 8}
    with pytest.raises(EpisodesFailed) as caught:
        evaluate(tmp_path / "out", agents=["random"], episodes=4, env_kwargs=kwargs, progress=False, log=None,
                 backend="ray")  # fmt: skip
    assert [(f.agent, f.episode) for f in caught.value.failures] == [("random", 0), ("random", 3)]
    assert all("broken.png" in f.error for f in caught.value.failures)
    rows = read_episodes(tmp_path / "out" / "episodes.csv")
    assert [(r["episode"], r["map_name"]) for r in rows] == [(1, "plan1"), (2, "plan2")]


def test_ray_vec_env_rollouts_equal_the_local_batch():
    ray_venv = make_training_vec_env("exactmap/Explore-v0", 4, seed=3, env_kwargs=SHORT, vec="ray", env_workers=2)
    actors = ray_venv.venv
    assert isinstance(actors, RayVecEnv) and len(actors.actors) == 2 and actors.envs_per_actor == 2
    assert actors.direct_links == 2  # every command goes over the actors' own links
    assert actors.get_attr("render_mode") == [None] * 4 and actors.env_is_wrapped(object) == [False] * 4
    with pytest.raises(ValueError, match=r"indices must lie in \[0, 4\)"):
        actors.get_attr("render_mode", indices=[4])
    with pytest.raises(ValueError, match="one action per env"):
        actors.step_async(np.zeros(3, dtype=np.int64))
    models = []
    for venv in (ray_venv, make_training_vec_env("exactmap/Explore-v0", 4, seed=3, env_kwargs=SHORT)):
        model = make_model("ppo", venv, seed=1, n_steps=16, batch_size=32, n_epochs=1)
        model.learn(64)  # 4 rollouts of 4 x 16 steps, across the autoresets of 25-step episodes
        models.append(model)
        venv.close()
    ray_buffer, local_buffer = (m.rollout_buffer for m in models)
    for name in ("observations", "actions", "rewards", "episode_starts", "values", "log_probs"):
        assert np.array_equal(getattr(ray_buffer, name), getattr(local_buffer, name)), name
    assert [e["r"] for e in models[0].ep_info_buffer] == [e["r"] for e in models[1].ep_info_buffer]
    for a, b in zip(models[0].policy.parameters(), models[1].policy.parameters()):
        assert np.array_equal(a.detach().numpy(), b.detach().numpy())


def _steps(venv: RayVecEnv, n: int) -> list:
    """Observations, rewards and dones of ``n`` steps from a reset with seed 5, with fixed actions."""
    venv.seed(5)
    venv.reset()
    actions = np.arange(venv.num_envs, dtype=np.int64)
    return [venv.step(actions)[:3] for _ in range(n)]


def _same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for s, t in zip(a, b) for x, y in zip(s, t))


def test_a_ray_vec_env_whose_links_cannot_be_reached_steps_through_ray_calls(monkeypatch):
    settings = {"env_id": "exactmap/Explore-v0", "n_actors": 2, "envs_per_actor": 1, "env_kwargs": SHORT}
    direct = RayVecEnv(**settings)
    try:
        assert direct.direct_links == 2
        expected = _steps(direct, 30)  # across the autoreset of the 25-step episodes
        with pytest.raises(AttributeError, match="no_such_method"):
            direct.env_method("no_such_method")
        assert _same(_steps(direct, 3), expected[:3])  # the link still answers in order after an error
        ray.kill(direct.actors[1])
        deadline = time.monotonic() + 30.0
        with pytest.raises(RuntimeError, match="actor 1 is gone"):
            while time.monotonic() < deadline:  # ray.kill returns before the process is gone
                _steps(direct, 1)
    finally:
        direct.close()

    def unreachable(*args, **kwargs):
        raise TimeoutError("timed out")

    monkeypatch.setattr("agents.rl.ray_vec_env.CONNECT_TIMEOUT_S", 1.0)  # how long each actor waits for its link
    monkeypatch.setattr("agents.rl.ray_vec_env.socket.create_connection", unreachable)
    fallback = RayVecEnv(**settings)
    try:
        assert fallback.direct_links == 0
        got = _steps(fallback, 30)
        with pytest.raises(AttributeError, match="no_such_method"):
            fallback.env_method("no_such_method")
    finally:
        fallback.close()
    assert _same(got, expected) and any(done.any() for _, _, done in got)


def test_bad_ray_vec_env_settings_are_refused():
    for kwargs, error, message in (
        ({"n_actors": 0}, ValueError, "n_actors must be"),
        ({"envs_per_actor": 1.5}, TypeError, "envs_per_actor must be a positive integer, got 1.5 of type float"),
        ({"spin_s": -0.1}, ValueError, r"spin_s must be a number of seconds in \[0, 1\)"),
    ):
        with pytest.raises(error, match=message):
            RayVecEnv("exactmap/Explore-v0", **{"n_actors": 1, "envs_per_actor": 1, **kwargs})
    with pytest.raises(ValueError, match="env_workers must be a positive integer that divides n_envs=4"):
        make_training_vec_env("exactmap/Explore-v0", 4, vec="ray", env_workers=3)


def test_the_train_script_trains_on_ray_actors_and_resumes(tmp_path):
    script = train_command  # scripts/train.py's library module
    out = tmp_path / "run"
    argv = ["--backend", "ray", "--env-workers", "1", "--envs-per-worker", "2", "--env-kwargs", '{"max_steps": 25}',
            "--eval-every", "256", "--eval-episodes", "1", "--checkpoint-every", "256", "--no-progress",
            "--out", str(out)]  # fmt: skip
    assert script.main([*argv, "--steps", "256"]) == 0  # one rollout: PPO's 128 steps x 2 envs
    assert (out / "checkpoints" / "model_256_steps.zip").is_file()
    assert script.main([*argv, "--steps", "512", "--resume"]) == 0
    assert (out / "checkpoints" / "model_512_steps.zip").is_file() and (out / "model.zip").is_file()
    config = json.loads((out / "config.json").read_text())
    assert (config["vec"], config["env_workers"], config["n_envs"]) == ("ray", 1, 2)
    with pytest.raises(SystemExit):
        script.main(["--env-workers", "2", "--out", str(tmp_path / "x")])  # needs --backend ray
    with pytest.raises(SystemExit):
        script.main(["--backend", "ray", "--env-workers", "3", "--out", str(tmp_path / "y")])  # 8 envs over 3
