"""python -m agents.dataset on two Ray nodes (simulated on this machine, one CPU each), with a
worker killed mid-task: the retry loses nothing and writes nothing twice."""

from dataclasses import replace

import pytest

from agents.learning.dataset import generate
from grasp_env.util import backends
from tests.agents.learning.backend_checks import assert_same_dataset

pytestmark = pytest.mark.slow  # every test here takes seconds: the slow tier (-m slow)


@pytest.fixture
def two_nodes():
    """A real two-node Ray cluster, one CPU per node, this process connected as its driver."""
    import ray
    from ray.cluster_utils import Cluster

    ray.shutdown()  # in case a test before left an instance running
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address)
        yield ray
    finally:
        ray.shutdown()
        cluster.shutdown()


def test_a_dataset_on_two_nodes_survives_a_killed_worker(two_nodes, local_reference, tmp_path,
                                                         monkeypatch):
    assert len([n for n in two_nodes.nodes() if n["Alive"]]) == 2
    marker = tmp_path / "killed"
    monkeypatch.setenv(backends.KILL_HOOK_ENV, str(marker))
    config = replace(local_reference, out=tmp_path / "run", backend="ray", workers=2)
    stats = generate(config)  # two tasks in flight, one CPU per node: both nodes work
    assert marker.exists()  # the first attempt of a task died
    assert stats["new_trials"] == 3 * 8
    assert_same_dataset(config.out, local_reference.out, scenes=3)
