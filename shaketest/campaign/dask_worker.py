"""What a Dask worker does once, before its first campaign run: import and load the kernel.

A ``dask worker`` process lives for many runs. Without this, its first run pays the imports
(scipy, h5py, the stages) and numba's loading of the compiled kernel from its cache, about a
second idle, and the campaign's first results arrive that much later on every worker (and
again on a worker its nanny restarted after a crash). :class:`Preload` is registered by the
campaign on the cluster it connects to (:func:`shaketest.campaign.runner.connect`); Dask runs
its ``setup`` on every worker present and on every worker that joins later, so the runs find
the modules imported and the kernel loaded, as the local pool's fork server gives its workers
(:mod:`shaketest.campaign.preload`). BLAS threads: a nanny starts its worker with one BLAS
thread (Dask's ``distributed.nanny.pre-spawn-environ``), which is what a run wants.
"""

from __future__ import annotations

try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # without dask the campaign never connects; the class is never used
    WorkerPlugin = object

#: the plugin's name on the cluster: registering again replaces it rather than adding one
PLUGIN_NAME = "shaketest-preload"


class Preload(WorkerPlugin):
    """Imports :mod:`shaketest.campaign.preload` in the worker (modules and kernel)."""

    name = PLUGIN_NAME

    def setup(self, worker) -> None:
        import importlib

        importlib.import_module("shaketest.campaign.threads")
        importlib.import_module("shaketest.campaign.preload")


def register_preload(client) -> None:
    """Register :class:`Preload` on the cluster of ``client``; it returns once every worker
    now present has run it."""
    client.register_plugin(Preload(), name=PLUGIN_NAME)
