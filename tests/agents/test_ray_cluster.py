"""Several Ray nodes on one machine (``ray.cluster_utils.Cluster``, a head and two workers of one
CPU each): an evaluation joins the cluster by its address, its episodes spread over the nodes, and
a node removed mid-run loses nothing; RayVecEnv's actors on the worker nodes step over their links
as the local batch does."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

pytest.importorskip("ray")
pytestmark = [pytest.mark.ray, pytest.mark.slow]

from ray.cluster_utils import Cluster  # noqa: E402

from agents.common.raycluster import local_instance_environment  # noqa: E402
from agents.evaluation.runner import read_episodes  # noqa: E402
from agents.rl.ray_vec_env import RayVecEnv  # noqa: E402
from agents.rl.sb3 import make_training_vec_env  # noqa: E402
from tests.agents.parallel_cases import CASE, assert_same_results, run_case  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    local_instance_environment()  # the token and usage-stats variables, for the nodes and this driver
    nodes = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        workers = [nodes.add_node(num_cpus=1) for _ in range(2)]
        nodes.wait_for_nodes()
        yield nodes, workers
    finally:
        nodes.shutdown()


def test_a_node_removed_mid_run_loses_nothing(cluster, serial_case, tmp_path):
    nodes, workers = cluster
    out = tmp_path / "cluster"
    removed: list[int] = []

    def remove_a_node_after_the_first_row() -> None:
        for _ in range(60_000):
            if (out / "episodes.csv").is_file():
                removed.append(len(read_episodes(out / "episodes.csv")))
                nodes.remove_node(workers[0], allow_graceful=False)
                return
            time.sleep(0.005)

    remover = threading.Thread(target=remove_a_node_after_the_first_row)
    remover.start()
    messages: list[str] = []
    try:
        run_case(out, backend="ray", ray_address=nodes.address, log=messages.append)
    finally:
        remover.join()
    total = len(CASE["agents"]) * CASE["episodes"]
    assert removed and removed[0] < total, "the node was removed after the run"
    assert_same_results(serial_case, out)
    spread = [m for m in messages if m.startswith("ray: ") and " episodes on node " in m]
    assert len(spread) == 1 and spread[0].count(" on node ") >= 2, messages  # more than one node ran episodes


def test_ray_vec_env_actors_on_other_nodes_step_over_their_links(cluster):
    nodes, _ = cluster
    kwargs = {"max_steps": 25}
    # Two actors of one CPU: on two nodes of the three (the test above may have removed one).
    remote = RayVecEnv("exactmap/Explore-v0", 2, 1, seed=7, env_kwargs=kwargs, address=nodes.address)
    local = make_training_vec_env("exactmap/Explore-v0", 2, seed=7, env_kwargs=kwargs).venv
    try:
        assert remote.direct_links == 2
        assert np.array_equal(remote.reset(), local.reset())
        actions = np.array([0, 1], dtype=np.int64)
        for _ in range(30):  # across the autoreset of the 25-step episodes
            (obs_r, rew_r, done_r, _), (obs_l, rew_l, done_l, _) = remote.step(actions), local.step(actions)
            assert np.array_equal(obs_r, obs_l) and np.array_equal(rew_r, rew_l) and np.array_equal(done_r, done_l)
    finally:
        remote.close()
        local.close()
