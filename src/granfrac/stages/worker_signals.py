"""The sweep's Dask worker plugin that lets its runs stop cleanly on a signal."""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from granfrac.stages.interrupt import catch_in_process


class StopOnSignals(WorkerPlugin):
    """In each worker process, SIGINT and SIGTERM (Ctrl-C in the terminal, a batch
    scheduler's time limit, the cluster closing its workers) make the load or pack running
    there end its step, write its checkpoint (load) or keep its last phase (pack), and stop
    (stages.interrupt); the sweep run again continues each run from there. ``setup`` runs in
    the worker's main thread, where Python lets a process set its signal handlers."""

    def setup(self, worker) -> None:
        catch_in_process()
