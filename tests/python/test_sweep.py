"""The Dask sweep (tendon_joint.sweep) on a LocalCluster of two worker processes on 127.0.0.1:
the same results as the serial run, bit for bit, for the same seeds."""

from __future__ import annotations

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

import tendon_joint as tj  # noqa: E402
from tendon_joint.sweep import FIELDS, batches, local_cluster, monte_carlo, monte_carlo_serial  # noqa: E402


@pytest.fixture(scope="module")
def client():
    with local_cluster(n_workers=2) as cluster, distributed.Client(cluster) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


def test_the_cluster_listens_on_loopback_only(client):
    workers = client.scheduler_info()["workers"]
    assert len(workers) == 2
    assert all(addr.startswith("tcp://127.0.0.1:") for addr in workers)
    assert client.scheduler.address.startswith("tcp://127.0.0.1:")


@pytest.mark.parametrize("batch", [1, 7])
def test_the_dask_monte_carlo_equals_the_serial_one_bit_for_bit(client, batch):
    mc = tj.SensitivityMonteCarlo(tj.Model.prototype(), 1e-3, duration=0.4)
    seeds = list(range(100, 124))
    serial = monte_carlo_serial(mc, seeds)
    dist = monte_carlo(client, mc, seeds, batch=batch)
    for k in FIELDS:
        assert dist[k].tobytes() == serial[k].tobytes(), k
    np.testing.assert_array_equal(dist["seed"], seeds)
    # the seeds matter: 24 different layouts give 24 different errors
    assert len(set(serial["max_error_rad"].tolist())) == len(seeds)
    assert (serial["max_error_rad"] > 0).all()


def test_the_same_sweep_runs_again_and_again_on_one_client(client):
    # back to back, with nothing between them: the release of one call's scattered model must not
    # cancel the next call's tasks
    mc = tj.SensitivityMonteCarlo(tj.Model.prototype(), 1e-3, duration=0.05)
    first = monte_carlo(client, mc, range(4), batch=1, timeout=60)
    for _ in range(5):
        again = monte_carlo(client, mc, range(4), batch=1, timeout=60)
        assert again["max_error_rad"].tobytes() == first["max_error_rad"].tobytes()


def test_batches_cover_the_seeds_in_order():
    assert batches([1, 2, 3, 4, 5], 2) == [[1, 2], [3, 4], [5]]
    with pytest.raises(ValueError):
        batches([1], 0)
    with pytest.raises(ValueError):
        monte_carlo_serial(tj.SensitivityMonteCarlo(tj.Model.prototype(), duration=0.01), [-1])
