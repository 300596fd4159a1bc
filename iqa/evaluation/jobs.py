"""The bench's jobs and what runs them: a job (a configuration's tasks in one home of one split), what it
produces, why one can be lost, and the pool protocol that worker processes here (`iqa.evaluation.pools`) and a
Ray cluster (`iqa.evaluation.cluster`) both follow."""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from iqa.evaluation.dataset import Dataset
from iqa.evaluation.memories import TaskMap
from iqa.evaluation.records import Config, Episode
from services.planner.approach_store import Entry

ApproachCache = dict[str, Entry]  # see HomeLayout.approach_cache
JobKey = tuple[str, str, str, int | None]  # (split, home, configuration name, its one task or None: all in order)


@dataclass
class HomeJob:
    """What one job produced (a home's tasks under its configurations): its episodes, the door approach poses
    searched in the home, and the task maps its memory configurations folded in."""

    episodes: list[Episode]
    approach: ApproachCache
    maps: list[TaskMap] = field(default_factory=list)
    node: str = ""  # where it ran ("": this machine's worker processes; a Ray node's address)


@dataclass(frozen=True)
class Job:
    """One configuration's tasks in one home of one split, in order (a memory's sequence), or one task of a
    configuration without memory, whose tasks do not depend on one another."""

    split: str
    home: str
    config: Config
    task: int | None = None

    @property
    def key(self) -> JobKey:
        """The job's name in a run's bookkeeping."""
        return (self.split, self.home, self.config.name, self.task)

    @property
    def label(self) -> str:
        """The job as the run's messages name it."""
        return f"{self.split} {self.home}{'' if self.task is None else f' task {self.task}'} {self.config.name}"


def remembers(cfg: Config) -> bool:
    """Whether a configuration's tasks depend on the ones before (a memory, its place evidence), so its tasks of
    a home run as one job in order; the others' tasks start from the same reset world and run one by one."""
    return cfg.agent != "oracle" and cfg.planner_settings().use_memory


def run_jobs_of(ds: Dataset, splits: Iterable[str], homes: Iterable[str], configs: Iterable[Config]) -> list[Job]:
    """Every job of a run, longest first: the memory sequences, then the single tasks, homes taking turns (so
    that workers starting together search different homes' door approaches)."""
    splits, homes, configs = list(splits), list(homes), list(configs)
    sequences = [Job(sp, h, c) for c in configs if remembers(c) for sp in splits for h in homes]
    singles = [Job(sp, h, c, t.index) for c in configs if not remembers(c) for sp in splits
               for t in ds.splits[sp] for h in homes if t.home == h]
    turns = {h: i for i, h in enumerate(homes)}
    return sorted(sequences, key=lambda j: turns[j.home]) + singles


class JobLost(Exception):
    """A job that ended without its episodes: it raised, or its worker or node died (the message says which)."""


class PoolLost(JobLost):
    """The pool can run no more jobs (its workers or its cluster are gone)."""


class Pool(Protocol):
    """Runs jobs somewhere and reports on them."""

    def slots(self) -> int:
        """How many jobs may run at once now."""
        ...

    def submit(self, job: Job, ds: Dataset, approach: ApproachCache) -> Any:
        """Start a job; a handle to wait on."""
        ...

    def wait(self, handles: Collection[Any], timeout: float) -> list[Any]:
        """The handles whose jobs have ended, waiting up to `timeout` seconds for one."""
        ...

    def result(self, handle: Any) -> HomeJob:
        """An ended job's result; JobLost (PoolLost) naming why there is none."""
        ...

    def progress(self) -> list[JobKey]:
        """One key per episode that ended since the last call."""
        ...

    def close(self) -> None:
        """Let the workers go."""
        ...
