"""Kill the real solver child processes from the test, the way a crash would (SIGKILL).

A solve runs in a child process of the caller (:mod:`osm_kls.optimize._isolated`). The test
watches the solver's own progress reports; from the first one that announces a tour the solver
found (an incumbent, sent to the parent just before that report), every child process of the
test started since the killer was made is killed, and so is every one started after: the solver
dies for good after its first incumbent.
"""

from __future__ import annotations

import logging
import re
import signal
import threading
from types import TracebackType

import psutil

#: The progress reports that follow the first incumbent of the ``cuts`` formulation.
FIRST_INCUMBENT = re.compile(r"tour (rounded from|on) the root LP")


class SolverKiller(logging.Handler):
    """Kill the solver processes once a report says the first incumbent was sent.

    Use as a context manager around the solve; pass :meth:`report` as the solve's progress
    callback, or attach the killer as a logging handler where the plan logs solver progress.
    """

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self._me = psutil.Process()
        self._before = {child.pid for child in self._me.children()}
        self._armed = threading.Event()
        self._done = threading.Event()
        self._watcher = threading.Thread(target=self._watch, daemon=True)
        self.killed: list[int] = []

    def report(self, message: str) -> None:
        """A progress callback: arm on the first incumbent's report."""
        if FIRST_INCUMBENT.search(message):
            self._armed.set()
            self._kill_new_children()

    def emit(self, record: logging.LogRecord) -> None:
        """A logging handler: the same as :meth:`report` on each log message."""
        self.report(record.getMessage())

    def __enter__(self) -> SolverKiller:
        self._watcher.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._done.set()
        self._watcher.join()

    def _watch(self) -> None:
        # children started after arming (the next formulation) die as soon as they appear
        while not self._done.wait(0.02):
            if self._armed.is_set():
                self._kill_new_children()

    def _kill_new_children(self) -> None:
        for child in self._me.children():
            if child.pid in self._before or child.pid in self.killed:
                continue
            try:
                child.send_signal(signal.SIGKILL)
            except psutil.NoSuchProcess:
                continue
            self.killed.append(child.pid)
