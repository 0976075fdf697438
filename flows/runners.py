"""A process-pool task runner that survives a killed worker process.

Prefect's :class:`~prefect.task_runners.ProcessPoolTaskRunner` runs tasks on one
:class:`concurrent.futures.ProcessPoolExecutor`. When the kernel kills one of its worker processes
(the out-of-memory killer, an operator's ``kill -9``), the executor is *broken*: the task that was
running there and every task still queued or running on the other workers fail with
:class:`~concurrent.futures.process.BrokenProcessPool`, and with them the whole flow run.

:class:`RespawningProcessPoolTaskRunner` keeps Prefect's runner (its context and settings
propagation, log and event forwarding) and replaces only the executor by
:class:`RespawningExecutor`: when a call fails because the pool broke, it starts a fresh pool
with the same arguments, once for all the calls that were lost with it, and submits each lost
call again. A call that breaks the pool ``max_respawns`` + 1 times in a row (a task that is
killed every time, e.g. because it needs more memory than the machine has) fails with a
:class:`WorkerLostError` that says so. The calls are Prefect's pickled task-engine calls with
their task-run ids, so a resubmitted task reports its states to the same task run.

What a resubmission repeats is the task from its start: tasks here are pure functions of their
arguments (a SUMO trip, a vehicle run, a damage part), so the data are identical to an
undisturbed run.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from prefect.task_runners import ProcessPoolTaskRunner

log = logging.getLogger("trackwear.runners")

MAX_RESPAWNS = 2
"""How often one call may be resubmitted after the pool broke under it."""


class WorkerLostError(RuntimeError):
    """A task's worker process died (killed by a signal) on every attempt."""


class RespawningExecutor(Executor):
    """A :class:`ProcessPoolExecutor` that is replaced by a fresh one when it breaks.

    Parameters
    ----------
    executor : ProcessPoolExecutor
        The pool to start with; its replacements are built with the same worker count,
        multiprocessing context, initializer and initializer arguments.
    max_respawns : int
        How often one call is resubmitted after a break before it fails.
    """

    def __init__(self, executor: ProcessPoolExecutor, max_respawns: int = MAX_RESPAWNS):
        self._pool = executor
        self._generation = 0
        self._lock = threading.Lock()
        self._closed = False
        self.max_respawns = int(max_respawns)
        self.respawns = 0
        """Fresh pools started so far (for tests and logs)."""

    def _fresh_pool(self) -> ProcessPoolExecutor:
        old = self._pool
        return ProcessPoolExecutor(max_workers=old._max_workers, mp_context=old._mp_context,
                                   initializer=old._initializer, initargs=old._initargs)

    def _replace(self, generation: int) -> tuple[ProcessPoolExecutor, int]:
        """The current pool, replaced first if it is still the broken one of ``generation``."""
        with self._lock:
            if self._closed:
                raise RuntimeError("the task runner is shut down")
            if self._generation == generation:
                broken = self._pool
                self._pool = self._fresh_pool()
                self._generation += 1
                self.respawns += 1
                broken.shutdown(wait=False, cancel_futures=True)
                log.warning("a worker process died; started a fresh process pool (%d so far)",
                            self.respawns)
            return self._pool, self._generation

    def submit(self, fn, /, *args, **kwargs) -> Future:
        outer: Future = Future()
        attempts = [0]

        def launch(pool: ProcessPoolExecutor, generation: int) -> None:
            try:
                inner = pool.submit(fn, *args, **kwargs)
            except BrokenProcessPool:  # broke between our replace and this submit
                retry(generation)
                return
            except Exception as exc:  # shut down, bad arguments: the caller sees it
                outer.set_exception(exc)
                return
            inner.add_done_callback(lambda f: done(f, generation))

        def done(inner: Future, generation: int) -> None:
            if inner.cancelled():
                outer.cancel()
                return
            exc = inner.exception()
            if isinstance(exc, BrokenProcessPool):
                retry(generation)
            elif exc is not None:
                outer.set_exception(exc)
            else:
                outer.set_result(inner.result())

        def retry(generation: int) -> None:
            attempts[0] += 1
            if attempts[0] > self.max_respawns:
                outer.set_exception(WorkerLostError(
                    f"the worker process running this task died {attempts[0]} times (killed "
                    f"by a signal, e.g. the out-of-memory killer); not retried again"))
                return
            try:
                pool, gen = self._replace(generation)
            except Exception as exc:
                outer.set_exception(exc)
                return
            launch(pool, gen)

        with self._lock:
            pool, generation = self._pool, self._generation
        launch(pool, generation)
        return outer

    def recycle(self) -> int:
        """End the worker processes once their calls are done; later calls run on fresh ones.

        A worker process keeps what the tasks it ran left behind: the modules and compiled
        kernels they loaded, the caches they filled and the heap pages it could not return.
        Between stages (and before the flow's own work, which submits nothing) that memory
        is of no use. The current pool is replaced by a fresh one, whose workers start with
        its first call (none when no call comes), and the old pool is shut down, waiting for
        the calls already submitted to it. A call that loses its worker while the old pool
        winds down is resubmitted to the fresh pool, as after any break.

        Returns
        -------
        int
            The worker processes that were ended.
        """
        with self._lock:
            if self._closed:
                raise RuntimeError("the task runner is shut down")
            old = self._pool
            self._pool = self._fresh_pool()
            self._generation += 1
        ended = len(getattr(old, "_processes", None) or {})
        old.shutdown(wait=True)
        return ended

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            self._closed = True
            pool = self._pool
        pool.shutdown(wait=wait, cancel_futures=cancel_futures)


class RespawningProcessPoolTaskRunner(ProcessPoolTaskRunner):
    """Prefect's process-pool task runner on a :class:`RespawningExecutor`: a worker process
    killed mid-run costs its tasks a resubmission on a fresh pool, not the flow run."""

    def __init__(self, max_workers: int | None = None, max_respawns: int = MAX_RESPAWNS):
        super().__init__(max_workers=max_workers)
        self.max_respawns = max_respawns

    @property
    def max_workers(self) -> int:
        """The pool's number of worker processes."""
        return self._max_workers

    def duplicate(self):
        dup = super().duplicate()
        dup.max_respawns = self.max_respawns
        return dup

    def recycle_workers(self) -> int:
        """End the idle worker processes (:meth:`RespawningExecutor.recycle`), returning the
        memory they hold to the system; a later task starts fresh ones. Returns how many
        ended (0 outside the runner's context)."""
        ex = getattr(self, "_executor", None)
        return ex.recycle() if isinstance(ex, RespawningExecutor) else 0

    def __enter__(self):
        super().__enter__()
        if isinstance(self._executor, ProcessPoolExecutor):
            self._executor = RespawningExecutor(self._executor, self.max_respawns)
        return self
