"""Sweeps that outgrow one machine, on Dask (``dask.distributed``): the same code runs on a
:class:`~distributed.LocalCluster` of worker processes or on a cluster of many machines, by the
scheduler address the :class:`~distributed.Client` is given.

The sweep here is the layout-error Monte Carlo of section III ("errors in the supposed origin or
insertion location of about 1 mm"): plants whose every origin and insertion is off by ``error``
(m) in a random tangent direction, one seed a plant (:class:`tendon_joint.SensitivityMonteCarlo`).
Every sample is a pure function of its seed, so the distributed result equals the serial one bit
for bit, whatever the number of workers or the batch size.

Example (one machine, two worker processes on loopback)::

    from tendon_joint import Model, SensitivityMonteCarlo
    from tendon_joint.sweep import local_cluster, monte_carlo
    from distributed import Client

    mc = SensitivityMonteCarlo(Model.prototype(), error=1e-3, duration=2.0)
    with local_cluster(n_workers=2) as cluster, Client(cluster) as client:
        result = monte_carlo(client, mc, range(1000))

On many machines: ``dask scheduler`` on one, ``dask worker tcp://SCHEDULER:8786 --nworkers 2
--nthreads 1`` on each (with ``RAYON_NUM_THREADS=1`` in its environment and this package
installed), and ``Client("tcp://SCHEDULER:8786")`` in place of the local cluster.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, Iterable, List, Optional, Sequence

import numpy as np

from ._native import SensitivityMonteCarlo

if TYPE_CHECKING:  # pragma: no cover
    from distributed import Client, LocalCluster

__all__ = ["local_cluster", "monte_carlo", "monte_carlo_serial", "batches"]

#: The arrays of a Monte Carlo result, one entry a seed.
FIELDS = ("seed", "max_error_rad", "rms_error_rad", "min_tension", "max_tension")


def _seeds(seeds: Iterable[int]) -> List[int]:
    out = [int(s) for s in seeds]
    if any(s < 0 or s >= 2**64 for s in out):
        raise ValueError("seeds must be integers in [0, 2**64)")
    return out


def batches(seeds: Sequence[int], size: int) -> List[List[int]]:
    """``seeds`` cut into consecutive batches of ``size`` (the last may be shorter)."""
    if size < 1:
        raise ValueError(f"batch size = {size}: must be >= 1")
    return [list(seeds[i : i + size]) for i in range(0, len(seeds), size)]


def _concat(parts: Sequence[Dict[str, np.ndarray]]) -> Dict[str, np.ndarray]:
    if not parts:
        return {k: np.empty(0, dtype=np.uint64 if k == "seed" else float) for k in FIELDS}
    return {k: np.concatenate([p[k] for p in parts]) for k in FIELDS}


def monte_carlo_serial(mc: SensitivityMonteCarlo, seeds: Iterable[int]) -> Dict[str, np.ndarray]:
    """All samples in this process (on all its cores), in the order of ``seeds``."""
    return mc.sample(_seeds(seeds))


def _sample(mc: SensitivityMonteCarlo, seeds: List[int]) -> Dict[str, np.ndarray]:
    return mc.sample(seeds)


def monte_carlo(
    client: "Client",
    mc: SensitivityMonteCarlo,
    seeds: Iterable[int],
    batch: int = 25,
    timeout: Optional[float] = None,
) -> Dict[str, np.ndarray]:
    """The samples of ``seeds`` computed on the cluster of ``client``, in batches of ``batch``
    seeds a task, gathered in the order of ``seeds``. ``mc`` is sent to every worker once (it
    pickles as its model and options; each worker recomputes the nominal run). With ``timeout``
    (s), a sweep that has not finished by then raises ``TimeoutError``."""
    all_seeds = _seeds(seeds)
    # hash=False: a key of its own for every call. Scattered by content, a second sweep of the same
    # `mc` would reuse the key of the first, whose release (when its future is dropped) can reach
    # the scheduler after the new scatter and cancel the new sweep's tasks ("lost dependencies").
    shared = client.scatter(mc, broadcast=True, hash=False)
    work = batches(all_seeds, batch)
    futures = client.map(_sample, [shared] * len(work), work, pure=False)
    if timeout is not None:
        from distributed import wait

        wait(futures, timeout=timeout)
    parts = client.gather(futures)
    return _concat(parts)


def local_cluster(n_workers: int = 2, **kwargs: Any) -> "LocalCluster":
    """A LocalCluster of ``n_workers`` single-threaded worker processes on 127.0.0.1 (no
    dashboard), each of them given one core for the library (``RAYON_NUM_THREADS=1``), so that
    ``n`` workers use ``n`` cores."""
    from distributed import LocalCluster

    env = {"RAYON_NUM_THREADS": "1", **kwargs.pop("env", {})}
    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        env=env,
        **kwargs,
    )
