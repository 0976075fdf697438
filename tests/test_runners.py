"""The process pool that survives a killed worker (flows.runners), without Prefect's engine."""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor

import pytest

from flows.runners import RespawningExecutor, WorkerLostError


def _square_or_die(x: int, marker: str | None) -> int:
    """x*x; with a marker path, the first caller to create it SIGKILLs its own process."""
    if marker is not None:
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            os.kill(os.getpid(), signal.SIGKILL)
        except FileExistsError:
            pass
    return x * x


def _always_die(_x: int) -> int:
    os.kill(os.getpid(), signal.SIGKILL)
    return 0  # pragma: no cover


def _pool(n: int = 2) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"))


def test_killed_worker_costs_a_resubmission_not_the_results(tmp_path):
    ex = RespawningExecutor(_pool())
    marker = str(tmp_path / "killed")
    try:
        futs = [ex.submit(_square_or_die, i, marker if i == 3 else None) for i in range(8)]
        assert [f.result(timeout=120) for f in futs] == [i * i for i in range(8)]
    finally:
        ex.shutdown()
    assert os.path.exists(marker)
    assert ex.respawns == 1  # one fresh pool for every call lost with the broken one


def test_a_task_that_kills_every_worker_fails_with_a_clear_error():
    ex = RespawningExecutor(_pool(1), max_respawns=1)
    try:
        with pytest.raises(WorkerLostError, match="died 2 times"):
            ex.submit(_always_die, 0).result(timeout=120)
        # the runner still works for the next task
        assert ex.submit(_square_or_die, 4, None).result(timeout=120) == 16
    finally:
        ex.shutdown()


def test_ordinary_exceptions_are_not_resubmitted():
    ex = RespawningExecutor(_pool(1))
    try:
        with pytest.raises(TypeError):
            ex.submit(_square_or_die, "a", None).result(timeout=60)
    finally:
        ex.shutdown()
    assert ex.respawns == 0


def test_process_runner_of_the_flow_is_the_respawning_one():
    from flows.assess_flow import make_task_runner
    from flows.runners import RespawningProcessPoolTaskRunner

    r = make_task_runner("process", workers=2)
    assert isinstance(r, RespawningProcessPoolTaskRunner)
    assert isinstance(r.duplicate(), RespawningProcessPoolTaskRunner)
