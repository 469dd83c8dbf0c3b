"""Several Ray nodes on one machine (``ray.cluster_utils.Cluster``, a head and two workers of one
CPU each): an evaluation joins the cluster by its address, its episodes spread over the nodes, and
a node removed mid-run loses nothing."""

from __future__ import annotations

import threading
import time

import pytest

pytest.importorskip("ray")

from ray.cluster_utils import Cluster  # noqa: E402

from agents.evaluation import read_episodes  # noqa: E402
from agents.ray_backend import local_instance_environment  # noqa: E402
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
    spread = [m for m in messages if m.startswith("ray: ")]
    assert len(spread) == 1 and spread[0].count(" on node ") >= 2, messages  # more than one node ran episodes
