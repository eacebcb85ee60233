"""Dask worker setup: one-thread limits and a single warm-up on every worker (incl. late joiners)."""
from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from . import _worker


class WorkerSetup(WorkerPlugin):
    """Worker plugin: :func:`._worker.initialize` on setup (existing and future workers)."""

    def __init__(self, model: str):
        self.model = model
        self.name = f"bearing-model-study-setup-{model}"

    def setup(self, worker) -> None:  # noqa: D102 - WorkerPlugin API
        _worker.initialize(self.model)


def register_worker_setup(client, model: str) -> None:
    """Register :class:`WorkerSetup` on ``client``'s cluster (idempotent per model)."""
    plugin = WorkerSetup(model)
    register = getattr(client, "register_plugin", None)
    if register is not None:
        register(plugin, name=plugin.name)
    else:  # distributed < 2023.9
        client.register_worker_plugin(plugin, name=plugin.name)
