"""Where the bench's jobs run: worker processes on this machine (`LocalPool`), or a Ray cluster's tasks
(`iqa.evaluation.cluster.RayPool`). Both take a job, tell which have ended and which episodes ended meanwhile,
and raise `JobLost` for a job that failed, so the runner treats them alike."""

from __future__ import annotations

import multiprocessing
import queue as queues
from collections.abc import Collection
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from iqa.evaluation import runner
from iqa.evaluation.dataset import Dataset
from iqa.evaluation.jobs import ApproachCache, HomeJob, Job, JobKey, JobLost, PoolLost

_REPORTS: Any = None  # in a worker process: the queue its episodes are announced on


def one_thread_each() -> None:
    """Keep a worker's native thread pools (OpenBLAS, OpenMP) to one thread: a worker is one CPU's job, and a
    pool's idle threads spin on the other CPUs, which the other workers need (a 320x240 camera frame cost 59 ms
    of CPU with two OpenBLAS threads, 17 ms with one). The results are the same: no kernel the bench uses
    splits a sum over threads (tested: the same episodes)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def _listen(reports: Any) -> None:
    """A worker process's start: one thread per pool, and the queue to announce episodes on."""
    global _REPORTS
    one_thread_each()
    _REPORTS = reports


def announced_job(ds: Dataset, job: Job, approach: ApproachCache, announce: Any) -> HomeJob:
    """Run one job, announcing each episode's end (its job's key) with `announce`."""
    key = job.key
    return runner.home_job(ds, job.split, job.home, [job.config], approach, on_episode=lambda _: announce(key),
                           task=job.task)


def _local_job(ds: Dataset, job: Job, approach: ApproachCache) -> HomeJob:
    """A worker process's job."""
    return announced_job(ds, job, approach, _REPORTS.put)


class LocalPool:
    """Worker processes on this machine."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._reports = multiprocessing.get_context().SimpleQueue()
        self._pool = ProcessPoolExecutor(max_workers=workers, initializer=_listen, initargs=(self._reports,))

    def slots(self) -> int:
        """The worker processes."""
        return self.workers

    def submit(self, job: Job, ds: Dataset, approach: ApproachCache) -> Future:
        """Queue a job for the next free worker."""
        return self._pool.submit(_local_job, ds, job, approach)

    def wait(self, handles: Collection[Any], timeout: float) -> list[Any]:
        """The jobs that ended."""
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def result(self, handle: Future) -> HomeJob:
        """The job's result, or why it has none."""
        try:
            return handle.result()
        except BrokenProcessPool as exc:  # a worker died: the pool takes no more jobs
            raise PoolLost(str(exc)) from None
        except Exception as exc:  # any error in one job must not end the others
            raise JobLost(f"{type(exc).__name__}: {exc}") from None

    def progress(self) -> list[JobKey]:
        """The episodes announced since the last call."""
        out = []
        try:
            while not self._reports.empty():
                out.append(self._reports.get())
        except (OSError, EOFError, queues.Empty):  # a worker killed while writing: its job is lost anyway
            pass
        return out

    def close(self) -> None:
        """Stop the workers (jobs still queued are dropped)."""
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._reports.close()
