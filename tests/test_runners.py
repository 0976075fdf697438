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


def _pid_after(seconds: float) -> int:
    import time

    time.sleep(seconds)
    return os.getpid()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_recycle_ends_the_workers_after_their_calls_and_later_calls_start_fresh_ones():
    ex = RespawningExecutor(_pool())
    try:
        assert ex.recycle() == 0  # a pool that ran nothing has no worker to end
        # calls still running when recycle is called finish on their workers first
        futs = [ex.submit(_pid_after, 0.5) for _ in range(4)]
        ended = ex.recycle()
        old = {f.result(timeout=120) for f in futs}
        assert 1 <= ended <= 2 and 1 <= len(old) <= 2
        assert not any(_alive(pid) for pid in old)
        new = {ex.submit(_pid_after, 0.0).result(timeout=120) for _ in range(3)}
        assert new and not new & old
        assert ex.submit(_square_or_die, 5, None).result(timeout=120) == 25
    finally:
        ex.shutdown()
    assert ex.respawns == 0  # recycling is not a break
    with pytest.raises(RuntimeError, match="shut down"):
        ex.recycle()


def test_a_worker_killed_while_its_pool_is_recycled_costs_a_resubmission(tmp_path):
    ex = RespawningExecutor(_pool(1))
    marker = str(tmp_path / "killed")
    try:
        fut = ex.submit(_kill_later, marker)
        ex.recycle()
        assert fut.result(timeout=120) == "survived"
    finally:
        ex.shutdown()
    assert os.path.exists(marker)


def _kill_later(marker: str) -> str:
    """The first caller (that creates the marker) SIGKILLs itself after 0.5 s."""
    import time

    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return "survived"
    time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGKILL)
    return "killed"  # pragma: no cover
