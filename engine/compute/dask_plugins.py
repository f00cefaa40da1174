"""What a Dask backend installs on its workers: :class:`WarmUp`, a ``distributed.WorkerPlugin``
that loads (or compiles) the engine's kernels once per worker process, on the workers there when
it is registered and on every worker that joins later (a batch job that starts late, a worker its
nanny restarted). Registered by :class:`engine.compute.backends.DaskBackend` and by ``vdr-tca
cluster`` (engine.compute.cluster).

Imports ``distributed``: imported only where a Dask backend is made, never by the engine alone.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import asyncio
import os
import time

from distributed import WorkerPlugin

from engine import __version__


def plugin_name(zoo: bool) -> str:
    """The name the scheduler keeps the plugin under: one per engine version and per ``zoo``, so
    that registering it again (every ``--scheduler`` sweep does) is a no-op (``idempotent``)."""
    return f"vdr-tca-warm-up{'-zoo' if zoo else ''}-{__version__}"


class WarmUp(WorkerPlugin):
    """``setup``: ``engine.warm_up(zoo=zoo)`` in a thread of the worker (its event loop keeps
    answering the scheduler meanwhile). Afterwards ``warmed`` is True, ``pid`` the worker's
    process and ``seconds`` how long it took."""

    idempotent = True

    def __init__(self, zoo: bool = False):
        self.zoo = bool(zoo)
        self.name = plugin_name(self.zoo)
        self.warmed = False
        self.pid = None
        self.seconds = None

    async def setup(self, worker):
        t0 = time.perf_counter()
        await asyncio.to_thread(warm_kernels, self.zoo)
        self.seconds = time.perf_counter() - t0
        self.pid = os.getpid()
        self.warmed = True


def warm_kernels(zoo: bool) -> None:
    """On a worker: load (or compile) the kernels once, so no task waits for them."""
    from engine import warm_up

    warm_up(zoo=zoo)


def register_warm_up(client, zoo: bool) -> bool:
    """Register :class:`WarmUp` on ``client``'s scheduler: it runs on every worker now (this
    waits for them) and on each that joins later. False when the scheduler or a worker refused it
    (the caller then warms the workers of now with ``client.run``)."""
    try:
        responses = client.register_plugin(WarmUp(zoo))
    except Exception:
        return False
    return all(isinstance(r, dict) and r.get("status") == "OK" for r in (responses or {}).values())


def warm_state(dask_worker) -> dict[str, bool]:
    """On a worker (``client.run(warm_state)``): its :class:`WarmUp` plugins by name, and whether
    each has finished loading the kernels."""
    return {name: p.warmed for name, p in dask_worker.plugins.items() if isinstance(p, WarmUp)}
