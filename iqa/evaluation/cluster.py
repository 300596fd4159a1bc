"""The bench's jobs as Ray tasks: one task per (split, home, configuration) job, one CPU each, on any node of a
cluster (`ray start --head` / `ray start --address`), or on a Ray started here (`--ray local`).

Every node runs the same code as the driver (a job refuses to run on a node whose code hash differs: its
episodes would not be the run's); the dataset goes to the cluster once, each episode's end comes back through a
queue actor, and a job that fails, or whose worker or node dies, is lost alone. Ray is an optional dependency
(`pip install -e '.[cluster]'`).
"""

from __future__ import annotations

import logging
import os
import queue as queues
from collections.abc import Collection
from contextlib import suppress
from pathlib import Path
from typing import Any

from iqa.evaluation.dataset import Dataset
from iqa.evaluation.jobs import ApproachCache, HomeJob, Job, JobKey, JobLost, PoolLost
from iqa.evaluation.pools import announced_job, one_thread_each

CONNECT_SECONDS = 30  # how long the driver tries to reach a cluster's head before giving up
DEFAULT_TOKEN = Path.home() / ".ray" / "auth_token"  # where `ray get-auth-token --generate` keeps a token
log = logging.getLogger(__name__)
PROGRESS_BATCH = 1000  # episode reports taken from the queue actor in one call


class ClusterError(RuntimeError):
    """No cluster to run on: Ray is not installed, or its head cannot be reached."""


class CodeMismatch(RuntimeError):
    """A node whose code differs from the driver's."""


def ray_job(ds: Dataset, job: Job, approach: ApproachCache, code: str, reports: Any) -> HomeJob:
    """One job in a Ray worker: refused if the node runs other code, its episodes announced as they end, its
    result naming the node."""
    import ray

    from iqa.evaluation.resume import code_version

    node = ray.util.get_node_ip_address()
    if code_version() != code:
        raise CodeMismatch(f"node {node} runs code {code_version()}, the driver {code}: install the driver's "
                           "commit on every node")
    one_thread_each()

    def announce(key: JobKey) -> None:
        """Tell the driver an episode ended; a lost queue only costs progress (the result still comes back)."""
        with suppress(Exception):
            reports.put(key)

    result = announced_job(ds, job, approach, announce)
    result.node = node
    return result


def auth_environment(address: str, token: Path | None, insecure: bool) -> dict[str, str]:
    """The Ray variables that make this driver authenticate to the cluster with its token (Ray's token mode: a
    shared secret in a file, never on a command line); ClusterError if there is no token to use. `insecure`
    joins a cluster that runs without authentication, loudly."""
    if insecure:
        log.warning("--ray-insecure: joining %s WITHOUT authentication; anyone who reaches its port can run code "
                    "on its nodes: use it only on a network you alone can reach", address)
        return {"RAY_AUTH_MODE": "disabled"}
    if address == "local":
        return {"RAY_AUTH_MODE": "token"}  # Ray makes a token of its own for a cluster it starts here
    if token is not None:
        try:
            if not token.read_text().strip():
                raise ClusterError(f"--ray-token {token}: the file is empty")
        except OSError as exc:
            raise ClusterError(f"--ray-token {token}: unreadable ({exc.strerror})") from None
        if token.stat().st_mode & 0o077:
            raise ClusterError(f"--ray-token {token}: others can read it (chmod 600 {token})")
        return {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
    if os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH") or DEFAULT_TOKEN.is_file():
        return {"RAY_AUTH_MODE": "token"}
    raise ClusterError(f"no token to join it: pass --ray-token FILE (the token the cluster was started with, "
                       f"docs/cluster.md), or put it in {DEFAULT_TOKEN}; --ray-insecure joins a cluster without "
                       "authentication")


class RayPool:
    """The tasks of a Ray cluster ("local": a Ray started in this process with `workers` CPUs), joined with its
    token unless `insecure`."""

    def __init__(self, address: str, workers: int, token: Path | None = None, insecure: bool = False) -> None:
        try:
            import ray
            from ray.util.queue import Queue
            from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy
        except ImportError:
            raise ClusterError("Ray is not installed (pip install -e '.[cluster]')") from None
        from iqa.evaluation.resume import code_version

        os.environ.update(auth_environment(address, token, insecure))
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        os.environ.setdefault("RAY_gcs_rpc_server_connect_timeout_s", str(CONNECT_SECONDS))
        self._ray = ray
        try:
            if address == "local":
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ClusterError(f"cannot join the cluster ({type(exc).__name__}: {str(exc).splitlines()[0]}); is the "
                               "head's address right, and is the token the cluster's?") from None
        # the progress queue lives on the driver's own node, so that losing another node never loses it
        here = NodeAffinitySchedulingStrategy(node_id=ray.get_runtime_context().get_node_id(), soft=False)
        self._reports = Queue(actor_options={"num_cpus": 0, "scheduling_strategy": here})
        self._task = ray.remote(num_cpus=1, max_retries=0)(ray_job)
        self._code = code_version()
        self._ds: tuple[Dataset, Any] | None = None

    def slots(self) -> int:
        """The cluster's CPUs now (nodes may join or leave while the run goes on)."""
        try:
            return max(1, int(self._ray.cluster_resources().get("CPU", 1)))
        except Exception:  # the head is gone: one slot, whose job will be lost with a clear reason
            return 1

    def submit(self, job: Job, ds: Dataset, approach: ApproachCache) -> Any:
        """Start the job as a task (the dataset put in the object store once)."""
        if self._ds is None or self._ds[0] is not ds:
            self._ds = (ds, self._ray.put(ds))
        return self._task.remote(self._ds[1], job, approach, self._code, self._reports)

    def wait(self, handles: Collection[Any], timeout: float) -> list[Any]:
        """The tasks that ended."""
        try:
            done, _ = self._ray.wait(list(handles), num_returns=len(handles), timeout=timeout)
        except Exception as exc:
            raise PoolLost(f"the cluster is gone ({type(exc).__name__}: {exc})") from None
        return done

    def result(self, handle: Any) -> HomeJob:
        """The task's result, or why it has none: the job's own error, or its worker or node lost."""
        from ray import exceptions

        try:
            return self._ray.get(handle)
        except exceptions.RayTaskError as exc:
            cause = exc.cause if exc.cause is not None else exc
            raise JobLost(f"{type(cause).__name__}: {cause}") from None
        except exceptions.RayError as exc:
            raise JobLost(f"its Ray worker or node was lost ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''})") from None

    def progress(self) -> list[JobKey]:
        """The episodes announced since the last call."""
        try:
            waiting = min(self._reports.qsize(), PROGRESS_BATCH)
            return [tuple(k) for k in self._reports.get_nowait_batch(waiting)] if waiting else []
        except (queues.Empty, self._ray.exceptions.RayError):  # the queue's actor lost: progress comes per job
            return []

    def close(self) -> None:
        """Leave the cluster (a Ray started here stops)."""
        self._ray.shutdown()
