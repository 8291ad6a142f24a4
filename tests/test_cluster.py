"""Batches on an existing Dask cluster: a local dask.distributed scheduler with two worker
processes stands in for a remote one.  The runs are real YADE runs; they must give the same
properties as the local pool and land in the same run store."""
import pytest
from dask import distributed          # the [dask] extra, installed by setup.sh: never skipped

from yadecal.lab.cluster import client_for
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen


def test_no_scheduler_means_local():
    assert client_for() is None
    with pytest.raises(ValueError, match="either a scheduler address or a cluster kind"):
        client_for(scheduler="tcp://localhost:8786", cluster="slurm")


def test_batch_on_a_dask_scheduler_matches_the_local_pool(tmp_path, yade_available):
    spec = Specimen(n_particles=150)
    requests = [Laboratory(tmp_path / "local").request("direct_tension", specimen=spec.with_seed(s),
                                                       material={"bond_tensile_strength": 20e6})
                for s in (1, 2)]
    local = Laboratory(tmp_path / "local").run_many(requests, workers=2, progress=False)

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    try:
        client = client_for(scheduler=cluster.scheduler_address)
        remote_lab = Laboratory(tmp_path / "remote")
        remote = remote_lab.run_many(requests, client=client, progress=False)
        client.close()
    finally:
        cluster.close()

    for a, b in zip(local, remote):
        assert a.ok and b.ok, (a.message, b.message)
        assert b.request is not None and b.key == a.key
        assert b.properties["tensile_strength"] == pytest.approx(a.properties["tensile_strength"], rel=1e-6)
    # the workers wrote into the shared store: a second pass is served from it without YADE
    again = remote_lab.run_many(requests, workers=1, progress=False)
    assert all(r.cached for r in again)
