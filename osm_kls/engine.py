"""Independent tasks, run in this process or on Dask distributed.

Campaign sessions are solved as independent tasks (:mod:`.campaign`). :func:`connect` opens the
engine before any work, so an unreachable scheduler is reported at once; :meth:`Engine.map`
runs a function over the tasks and returns the results in task order, whatever order the
workers finish in, so a plan is the same on 1 or N workers.

Every solve forks a child process (:mod:`.optimize._isolated`); Dask's worker processes are
daemonic by default and a daemonic process may not have children, so the local cluster starts
its workers with ``distributed.worker.daemon`` off. On an existing cluster whose workers are
daemonic, each solve runs inside the worker instead (``_isolated`` says so in the log).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from ._errors import InvalidConfigError

__all__ = ["IN_PROCESS", "PROGRESS_LOG", "Engine", "connect"]

log = logging.getLogger(__name__)
#: Where every finished task is logged when no progress bar shows (the CLI shows it on stderr).
PROGRESS_LOG = "osm_kls.progress"
progress_log = logging.getLogger(PROGRESS_LOG)
#: Tasks submitted per worker at a time.
IN_FLIGHT = 2

#: The ``scheduler`` value that runs every task in this process, one after the other.
IN_PROCESS = "in-process"
#: Seconds to wait for an existing scheduler to answer.
_CONNECT_TIMEOUT = 5


@dataclass(frozen=True)
class Engine:
    """Where tasks run, and whether a progress bar shows them.

    Attributes
    ----------
    client
        A ``distributed.Client``, or ``None``: every task in this process.
    progress
        Show a progress bar of the tasks of every :meth:`map` (else each finished task is
        logged on :data:`PROGRESS_LOG`).
    """

    client: Any = None
    progress: bool = False

    @property
    def workers(self) -> int:
        """Worker processes (1 in this process)."""
        if self.client is None:
            return 1
        return max(len(self.client.scheduler_info().get("workers", {})), 1)

    def map(
        self,
        function: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        what: str = "tasks",
    ) -> list[Any]:
        """``[function(task) for task in tasks]``, on the workers; results in task order.

        On Dask, at most :data:`IN_FLIGHT` tasks per worker are submitted at a time, each as a
        graph of its own: the scheduler never receives all the tasks' data at once (no "large
        graph" warning, little memory), and it reschedules the tasks of a worker that dies.
        Without a progress bar every finished task is logged on :data:`PROGRESS_LOG`, for
        people watching a log instead of a terminal.
        """
        from tqdm.auto import tqdm

        progress = self.progress
        bar = tqdm(total=len(tasks), desc=what, disable=not progress, leave=False)
        began = time.perf_counter()

        def finished(count: int) -> None:
            bar.update(1)
            if not progress:
                progress_log.info(
                    "%s: %d of %d done (%.0f s)",
                    what,
                    count,
                    len(tasks),
                    time.perf_counter() - began,
                )

        try:
            if self.client is None or len(tasks) < 2:
                results = []
                for task in tasks:
                    results.append(function(task))
                    finished(len(results))
                return results
            return self._map_on_dask(function, tasks, finished)
        finally:
            bar.close()

    def _map_on_dask(
        self, function: Callable[[Any], Any], tasks: Sequence[Any], finished: Callable[[int], None]
    ) -> list[Any]:
        from distributed import as_completed

        done: list[Any] = [None] * len(tasks)
        pending = iter(enumerate(tasks))
        running = as_completed()
        position: dict[str, int] = {}

        def submit_next() -> None:
            k, task = next(pending, (-1, None))
            if k >= 0:
                future = self.client.submit(function, task, pure=False)
                position[future.key] = k
                running.add(future)

        for _ in range(IN_FLIGHT * self.workers):
            submit_next()
        for count, future in enumerate(running, start=1):
            done[position.pop(future.key)] = future.result()
            finished(count)
            submit_next()
        return done


@contextmanager
def connect(scheduler: str | None, *, workers: int = 0, progress: bool = False) -> Iterator[Engine]:
    """Open the engine for a plan and close it afterwards.

    Parameters
    ----------
    scheduler
        ``None``: a ``LocalCluster`` of ``workers`` processes (0: one per core) started here
        (in a daemonic process, which may not start one, the tasks run in it instead);
        :data:`IN_PROCESS`: no Dask, every task in this process; else the address of a running
        Dask scheduler (``tcp://host:8786``).
    progress
        Show a progress bar of the tasks (:attr:`Engine.progress`).

    Raises
    ------
    InvalidConfigError
        When the scheduler at the address does not answer.
    """
    if scheduler == IN_PROCESS:
        yield Engine(progress=progress)
        return
    if scheduler is None and multiprocessing.current_process().daemon:
        log.warning("a daemonic process cannot start a local Dask cluster: tasks run in it")
        yield Engine(progress=progress)
        return
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=_CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise InvalidConfigError(
                f"cannot reach the Dask scheduler at {scheduler} ({exc}); start one with "
                f"`dask scheduler`, or leave --scheduler out for a local cluster"
            ) from None
        with client:
            yield Engine(client, progress)
        return
    n_workers = workers or os.cpu_count() or 1
    with (
        dask.config.set({"distributed.worker.daemon": False}),
        LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: two clusters at once do not clash
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        log.info("local Dask cluster of %d worker processes", n_workers)
        yield Engine(client, progress)
