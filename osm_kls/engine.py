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
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from ._errors import InvalidConfigError

__all__ = ["IN_PROCESS", "Engine", "connect"]

log = logging.getLogger(__name__)

#: The ``scheduler`` value that runs every task in this process, one after the other.
IN_PROCESS = "in-process"
#: Seconds to wait for an existing scheduler to answer.
_CONNECT_TIMEOUT = 5


@dataclass
class Engine:
    """Where tasks run: ``client`` is a ``distributed.Client``, or ``None`` for this process."""

    client: Any = None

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
        progress: bool = False,
        what: str = "tasks",
    ) -> list[Any]:
        """``[function(task) for task in tasks]``, on the workers; results in task order."""
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), desc=what, disable=not progress, leave=False)
        try:
            if self.client is None or len(tasks) < 2:
                results = []
                for task in tasks:
                    results.append(function(task))
                    bar.update(1)
                return results
            from distributed import as_completed

            futures = self.client.map(function, list(tasks), pure=False)
            position = {future.key: i for i, future in enumerate(futures)}
            done: list[Any] = [None] * len(tasks)
            for future in as_completed(futures):
                done[position[future.key]] = future.result()
                bar.update(1)
            return done
        finally:
            bar.close()


@contextmanager
def connect(scheduler: str | None, *, workers: int = 0) -> Iterator[Engine]:
    """Open the engine for a plan and close it afterwards.

    Parameters
    ----------
    scheduler
        ``None``: a ``LocalCluster`` of ``workers`` processes (0: one per core) started here
        (in a daemonic process, which may not start one, the tasks run in it instead);
        :data:`IN_PROCESS`: no Dask, every task in this process; else the address of a running
        Dask scheduler (``tcp://host:8786``).

    Raises
    ------
    InvalidConfigError
        When the scheduler at the address does not answer.
    """
    if scheduler == IN_PROCESS:
        yield Engine()
        return
    if scheduler is None and multiprocessing.current_process().daemon:
        log.warning("a daemonic process cannot start a local Dask cluster: tasks run in it")
        yield Engine()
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
            yield Engine(client)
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
        yield Engine(client)
