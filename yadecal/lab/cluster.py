"""Where batches run: the local machine (default) or an existing Dask cluster.

``client_for(scheduler=None, cluster=None, workers=2)`` returns None for local runs (the
laboratory then runs ``workers`` YADE processes side by side), or a dask.distributed Client:
connected to a running scheduler address (``tcp://host:8786``), or to a SLURM/PBS cluster
started through dask-jobqueue.  Workers must see the same run-store folder (a shared file
system) and have YADE installed.
"""
from __future__ import annotations


def client_for(scheduler: str | None = None, cluster: str | None = None, workers: int = 2,
               cores_per_job: int = 1, memory: str = "2GB", walltime: str = "04:00:00"):
    if scheduler and cluster:
        raise ValueError("give either a scheduler address or a cluster kind, not both")
    if not scheduler and not cluster:
        return None
    from dask.distributed import Client
    if scheduler:
        return Client(scheduler)
    import dask_jobqueue
    kinds = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}
    if cluster not in kinds:
        raise ValueError(f"cluster {cluster!r} unknown; choose one of {sorted(kinds)}")
    job_cluster = kinds[cluster](cores=cores_per_job, processes=cores_per_job, memory=memory,
                                 walltime=walltime)
    job_cluster.scale(jobs=workers)
    return Client(job_cluster)
