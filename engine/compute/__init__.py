"""Where runs happen: this computer's threads, a Dask cluster, the app's worker process.

    backends       Backend, ThreadBackend, DaskBackend, open_backend, probe_scheduler
    dask_plugins   the WarmUp worker plugin (kernels compiled on every Dask worker)
    process        the body of the app's sweep worker process and its pipe
    cluster        ``vdr-tca cluster``: Dask workers on batch systems (dask-jobqueue)

This package re-exports nothing: import from the module that owns a name.
"""
