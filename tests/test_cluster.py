"""Campaigns on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from osm_kls.cli import main

from .conftest import HEDGES, PBF

DASK = Path(sys.executable).with_name("dask")
ROOT = Path(__file__).resolve().parent.parent
#: Seconds the test gives the campaign on the cluster before it counts as hung.
HANG = 300

pytestmark = pytest.mark.slow


def _started(*argv: object, log: Path) -> subprocess.Popen:
    """A process in a session of its own (so its solver children die with it)."""
    with log.open("w") as stderr:
        return subprocess.Popen(
            [str(a) for a in argv],
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            start_new_session=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """The scheduler's address and the two worker processes."""
    from distributed import Client

    file = tmp_path / "scheduler.json"
    scheduler = _started(
        DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
        "--scheduler-file", file, log=tmp_path / "scheduler.log",
    )  # fmt: skip
    workers: list[subprocess.Popen] = []
    try:
        for _ in range(300):
            if file.exists() and file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        workers = [
            _started(
                DASK,
                "worker",
                "--scheduler-file",
                file,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                log=tmp_path / f"worker{k}.log",
            )
            for k in range(2)
        ]
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for process in [*workers, scheduler]:
            _stop(process)


def _argv(out: Path) -> list[str]:
    area = ",".join(map(str, HEDGES))
    return [
        "plan", "--area", area, "--osm", str(PBF), "--out", str(out), "--grid", "uniform",
        "--max-session-length", "150", "--time-limit", "20",
    ]  # fmt: skip


def _sessions(out: Path) -> list[tuple[float, str]]:
    summary = json.loads((out / "summary.json").read_text())
    return [(s["length_m"], s["status"]) for s in summary["sessions"]]


def test_a_campaign_on_a_cluster_survives_a_killed_worker(cluster, tmp_path: Path):
    address, workers = cluster
    out = tmp_path / "cluster"
    plan = subprocess.Popen(
        [sys.executable, "-m", "osm_kls.cli", *_argv(out), "--scheduler", address],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert plan.stderr is not None
    lines = []
    try:
        for line in plan.stderr:  # the progress lines of a log, not a terminal
            lines.append(line)
            if "sessions: 1 of" in line:
                _stop(workers[0])
                break
        _, rest = plan.communicate(timeout=HANG)
    finally:
        if plan.poll() is None:
            plan.kill()
    lines += rest.splitlines(keepends=True)
    assert any("sessions: 1 of" in line for line in lines), "".join(lines)
    assert any("sessions: 2 of" in line for line in lines), "".join(lines)  # went on after it
    assert workers[0].poll() is not None
    if plan.returncode != 0:  # a clear failure is allowed: one line that says what happened
        errors = [line for line in lines if line.startswith("osm-kls:")]
        assert len(errors) == 1, "".join(lines)
        return
    reference = tmp_path / "in-process"
    assert main([*_argv(reference), "--scheduler", "in-process", "--no-progress"]) == 0
    assert _sessions(out) == _sessions(reference)
    assert len(_sessions(out)) > 2
