"""Where the runs of a campaign execute: one run (:func:`run_task`), in this process, in local
worker processes (``concurrent.futures``) or on a Dask cluster.

Every backend executes :func:`run_task` for each
:class:`~trackmpc.analysis.campaign.expansion.RunTask`
and hands each finished row to a callback in this process.  The same tasks give the same rows,
row for row, whatever the backend, the number of workers and the completion order (the timing
columns are wall-clock measurements and are the only exception): a run's seed depends only on
its inputs, and the runs of one process are serialised (see ``_RUN_LOCK``).
"""

from __future__ import annotations

import logging
import math
import re
import signal
import socket
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from trackmpc.analysis.campaign.expansion import RunTask
from trackmpc.errors import CampaignError

__all__ = ["check_scheduler", "dask_client", "execute", "run_task"]

#: Seconds to wait for a Dask scheduler's port to answer before giving up.
SCHEDULER_CONNECT_TIMEOUT_S = 3.0

_LOG = logging.getLogger(__name__)

_MAX_ERROR_CHARS = 2000


def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}_{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(_flatten(value, name))
        else:
            out[name] = value
    return out


def _failed_row(
    task: RunTask, exc: BaseException, wall_s: float, cpu_s: float = math.nan
) -> dict[str, Any]:
    message = f"{type(exc).__name__}: {exc}"
    if len(message) > _MAX_ERROR_CHARS:
        message = message[: _MAX_ERROR_CHARS - 3] + "..."
    row = task.inputs()
    row.update(status="failed", error=message, wall_s=float(wall_s), cpu_s=float(cpu_s))
    return row


#: Runs in one process are serialised: CasADi evaluation in concurrent threads of a process is
#: not reproducible (found in CI: a Dask worker with two threads changed one run's metrics).
#: Parallelism comes from processes (the local pool, Dask workers with processes=True).
_RUN_LOCK = threading.Lock()


def run_task(task: RunTask) -> dict[str, Any]:
    """Execute one run and return its table row.

    Never raises for a failing run (any ``Exception`` from loading, building, simulating or
    scoring becomes ``status = "failed"`` with the error); KeyboardInterrupt propagates.
    Thread-safe: runs of one process are serialised (see ``_RUN_LOCK``).
    """
    with _RUN_LOCK:
        return _run_task(task)


def _run_task(task: RunTask) -> dict[str, Any]:
    from trackmpc.scenario.run import run

    start, cpu = time.perf_counter(), time.process_time()
    try:
        result = run(task.scenario_source, overrides=task.overrides)
    except Exception as exc:  # a failed run is a row, never the end of a campaign
        _LOG.warning(
            "run %s (%s, %s, %s, seed index %d) failed: %s",
            task.run_id,
            task.scenario,
            dict(task.grid),
            task.variant,
            task.seed_index,
            exc,
        )
        return _failed_row(task, exc, time.perf_counter() - start, time.process_time() - cpu)
    row = task.inputs()
    row.update(
        status="ok", error=None, wall_s=time.perf_counter() - start, cpu_s=time.process_time() - cpu
    )
    row.update(_flatten(result.metrics.to_dict()))
    # the plausibility monitor's findings (trackmpc.sim.plausibility), "; "-joined, or None
    row["warnings"] = "; ".join(result.log.metadata.get("warnings") or ()) or None
    _LOG.debug("run %s finished in %.2f s", task.run_id, row["wall_s"])
    return row


def _worker_init() -> None:
    """Worker processes leave Ctrl-C to the parent, which stops them and keeps the results."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_local(
    todo: Sequence[RunTask], workers: int, finished: Callable[[dict[str, Any]], None]
) -> None:
    if workers == 1:
        for task in todo:
            finished(run_task(task))
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    # spawn: no fork of a parent that may hold threads (Dask, CasADi) or locks
    executor = ProcessPoolExecutor(
        max_workers=min(workers, len(todo)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_init,
    )
    try:
        futures = {executor.submit(run_task, task): task for task in todo}
        for future in as_completed(futures):
            task = futures[future]
            try:
                row = future.result()
            except BrokenProcessPool:
                raise CampaignError(
                    "a worker process died (crashed, was killed, or could not start: a script "
                    "using workers > 1 must guard its entry point with "
                    "`if __name__ == '__main__':`); the finished runs are kept: run again with "
                    "resume=True"
                ) from None
            except Exception as exc:  # e.g. a result that could not be pickled
                row = _failed_row(task, exc, math.nan)
            finished(row)
    except BaseException:
        # Stop now: cancel what has not started and end the workers' runs in flight (their
        # results would be lost anyway); everything finished is already in a part file.
        procs = dict(getattr(executor, "_processes", None) or {})  # private, best effort
        executor.shutdown(wait=False, cancel_futures=True)
        for process in procs.values():
            if process.is_alive():
                process.terminate()
        raise
    executor.shutdown(wait=True)


def check_scheduler(address: str, timeout_s: float = SCHEDULER_CONNECT_TIMEOUT_S) -> None:
    """Fail fast when nothing answers at a Dask scheduler ``address`` (``tcp://host:port``).

    A TCP connection is tried once (``distributed.Client`` would retry for 30 s and end in an
    ``OSError`` without saying what to do).

    Raises
    ------
    CampaignError
        Naming the address, when it is malformed, not TCP or does not answer.
    """
    match = re.fullmatch(r"(?:(\w+)://)?(\[[^\]]+\]|[^:/]+):(\d+)/?", address.strip())
    if match is None:
        raise CampaignError(
            f"scheduler = {address!r} is not allowed: give a Dask scheduler "
            "address such as tcp://host:8786"
        )
    protocol, host, port = match.group(1) or "tcp", match.group(2).strip("[]"), int(match.group(3))
    if protocol not in ("tcp", "tls"):
        return  # other transports (ucx, inproc): let distributed connect
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise CampaignError(
            f"no Dask scheduler answers at {address} ({exc.strerror or exc}): "
            "start one there (dask scheduler), correct the address, or leave "
            "the scheduler out to start a local cluster"
        ) from None


@contextmanager
def dask_client(workers: int = 1, scheduler: Any = None) -> Iterator[Any]:
    """A ``distributed.Client``: ``scheduler`` itself when it is one, a client of the scheduler
    at that address, or a client of a new ``LocalCluster`` of ``workers`` single-threaded worker
    processes; what is created here is closed on exit.  Keep one open to run many batches
    (:func:`execute`) on the same workers."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise CampaignError(
            "backend 'dask' needs dask.distributed: pip install 'trackmpc[dask]'"
        ) from None
    own: list[Any] = []
    if isinstance(scheduler, Client):
        client = scheduler
    elif scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{10 * SCHEDULER_CONNECT_TIMEOUT_S:g}s")
        except OSError as exc:
            raise CampaignError(
                f"could not connect to the Dask scheduler at {scheduler}: {exc}"
            ) from None
        own.append(client)
    else:
        # silence_logs: the workers' own log lines are noise on the console; worse, a worker
        # whose heartbeat meets the closing scheduler logs a harmless ERROR with a traceback
        # at shutdown now and then (dask/distributed#7105).  A run that fails still reaches
        # the table as a failed row (its exception through the future).
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.CRITICAL,
        )
        client = Client(cluster)
        own += [client, cluster]
        _LOG.info("Dask LocalCluster with %d workers; dashboard %s", workers, client.dashboard_link)
    try:
        yield client
    finally:
        for obj in own:
            try:
                obj.close()
            except Exception:
                _LOG.debug("closing %r failed", obj, exc_info=True)


def _run_dask(
    todo: Sequence[RunTask],
    workers: int,
    scheduler: Any,
    finished: Callable[[dict[str, Any]], None],
) -> None:
    with dask_client(workers, scheduler) as client:
        from distributed import as_completed

        futures: list[Any] = []
        try:
            tag = uuid.uuid4().hex[:8]  # unique keys: the same run may be submitted again later
            futures = client.map(
                run_task,
                list(todo),
                key=[f"trackmpc-run-{t.run_id}-{tag}" for t in todo],
                pure=False,
            )
            task_of = {f.key: t for f, t in zip(futures, todo)}
            for future in as_completed(futures):
                task = task_of[future.key]
                try:
                    row = future.result()
                except Exception as exc:  # e.g. KilledWorker: a failed row
                    row = _failed_row(task, exc, math.nan)
                finished(row)
                future.release()
        except BaseException:
            try:
                client.cancel(futures)
            except Exception:  # best effort while interrupted
                _LOG.debug("cancelling the Dask futures failed", exc_info=True)
            raise


def execute(
    tasks: Sequence[RunTask],
    finished: Callable[[dict[str, Any]], None],
    *,
    backend: str = "local",
    workers: int = 1,
    scheduler: Any = None,
) -> None:
    """Run ``tasks`` on a backend and hand each row to ``finished(row)`` in this process, in
    completion order (the entry to the backends of :func:`~trackmpc.analysis.campaign.run_campaign`
    and
    :mod:`trackmpc.analysis.tune`).

    ``backend`` is ``"local"`` (``workers`` processes; 1 runs in this process, in order) or
    ``"dask"`` (``scheduler``: an address or a ``distributed.Client``, e.g. one held open by
    :func:`dask_client`; None starts a LocalCluster of ``workers`` for this call).  An exception
    raised by ``finished`` (or Ctrl-C) stops the batch: runs not started are cancelled, local
    workers are ended, and the exception propagates.
    """
    if backend == "local":
        _run_local(tasks, workers, finished)
    elif backend == "dask":
        _run_dask(tasks, workers, scheduler, finished)
    else:
        raise CampaignError(f"backend {backend!r} is not known: choose 'local' or 'dask'")
