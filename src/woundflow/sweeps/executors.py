"""Where a sweep's points run: in process, in local processes, or on a Dask cluster.

Every executor takes chunks of points, ``[(key, params_dict), ...]``, runs
:func:`evaluate_chunk` on each and yields each chunk's records as soon as it is done,
in completion order. A point whose function raises is a ``failed`` record (the sweep
goes on); a chunk lost with its worker process is run again, and a point that kills
its worker again and again is recorded ``failed`` with that reason.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import sys
import time
import traceback
from typing import Any, Callable, Iterator, Sequence

from woundflow.errors import WoundflowError

__all__ = [
    "Chunk",
    "evaluate_chunk",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "make_executor",
    "SweepExecutionError",
]

#: A batch of points: ``[(key, params_dict), ...]``.
Chunk = list[tuple[str, dict[str, float]]]

PointFunction = Callable[[dict[str, float]], dict[str, Any]]


class SweepExecutionError(WoundflowError, RuntimeError):
    """The execution back end failed (not a simulation): the sweep can be resumed."""


def _failure_message(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".strip()
    return " ".join(text.split())[:2000]


def evaluate_chunk(function: PointFunction, chunk: Chunk) -> list[dict[str, Any]]:
    """Run ``function`` on each point of ``chunk``; failures become ``failed`` records.

    Returns:
        One record per point: ``key``, ``params``, ``status`` (``done``/``failed``),
        ``message``, ``outcomes`` (the function's dict, {} on failure), ``elapsed`` (s).
    """
    records = []
    for key, params in chunk:
        start = time.perf_counter()
        try:
            outcomes = dict(function(dict(params)))
            status, message = "done", ""
        except Exception as exc:  # noqa: BLE001 - any failure of one point is recorded
            outcomes, status, message = {}, "failed", _failure_message(exc)
        records.append({
            "key": key,
            "params": params,
            "status": status,
            "message": message,
            "outcomes": {k: (float(v) if v is not None else float("nan")) for k, v in outcomes.items()},
            "elapsed": time.perf_counter() - start,
        })
    return records


def _lost_records(chunk: Chunk, reason: str) -> list[dict[str, Any]]:
    return [{"key": k, "params": p, "status": "failed", "message": reason, "outcomes": {},
             "elapsed": None} for k, p in chunk]


class SerialExecutor:
    """Runs every chunk in this process, one after the other (``workers=1``)."""

    n_workers = 1

    def run(self, function: PointFunction, chunks: Sequence[Chunk]) -> Iterator[list[dict[str, Any]]]:
        """Yield each chunk's records in order."""
        for chunk in chunks:
            yield evaluate_chunk(function, chunk)

    def close(self) -> None:
        """Nothing to release."""


def _mp_context() -> multiprocessing.context.BaseContext:
    # fork is the fastest start on Linux and inherits compiled numba code; elsewhere spawn.
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    return multiprocessing.get_context(method)


def _die_with_parent() -> None:
    """Worker initializer: on Linux, ask for SIGKILL when the driver process dies.

    A sweep killed with ``kill -9`` then leaves no orphaned workers computing.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


class LocalExecutor:
    """Local worker processes (:class:`concurrent.futures.ProcessPoolExecutor`).

    At most ``2 * workers`` chunks are in flight. If a worker process dies (killed,
    out of memory, a crash in compiled code) the pool is rebuilt and the chunks that
    were in flight are run again; a chunk caught in two such losses is split into
    single points, and a single point caught in two is recorded ``failed``.

    Args:
        workers: Number of processes (default: all cores, ``os.cpu_count()``).
    """

    def __init__(self, workers: int | None = None) -> None:
        self.n_workers = int(workers or os.cpu_count() or 1)
        if self.n_workers < 1:
            raise WoundflowError(f"workers must be >= 1, got {workers!r}")
        self._pool: cf.ProcessPoolExecutor | None = None

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = cf.ProcessPoolExecutor(self.n_workers, mp_context=_mp_context(),
                                            initializer=_die_with_parent)
        return self._pool

    def run(self, function: PointFunction, chunks: Sequence[Chunk]) -> Iterator[list[dict[str, Any]]]:
        """Yield each chunk's records as it completes."""
        queue: list[tuple[Chunk, int]] = [(list(c), 0) for c in reversed(chunks)]  # pop() from the end
        pool = self._new_pool()
        in_flight: dict[cf.Future, tuple[Chunk, int]] = {}
        limit = 2 * self.n_workers
        while queue or in_flight:
            broken = False
            while queue and len(in_flight) < limit and not broken:
                chunk, losses = queue.pop()
                try:
                    in_flight[pool.submit(evaluate_chunk, function, chunk)] = (chunk, losses)
                except cf.process.BrokenProcessPool:
                    queue.append((chunk, losses))  # not started: no loss counted
                    broken = True
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED) if in_flight else (set(), set())
            for future in done:
                chunk, losses = in_flight.pop(future)
                try:
                    yield future.result()
                except cf.process.BrokenProcessPool:
                    broken = True
                    in_flight[future] = (chunk, losses)  # handled below with the others
            if broken:
                lost = list(in_flight.values())
                in_flight.clear()
                for chunk, losses in lost:
                    losses += 1
                    if losses < 2:
                        queue.append((chunk, losses))
                    elif len(chunk) > 1:
                        queue.extend(([point], 0) for point in chunk)
                    else:
                        yield _lost_records(chunk, "worker process died twice while running this point")
                pool = self._new_pool()

    def close(self) -> None:
        """Shut the worker processes down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """A ``dask.distributed`` cluster, given by its scheduler address or a Client.

    Tasks lost with a worker are rescheduled by Dask itself; a chunk whose workers
    die ``distributed.scheduler.allowed-failures`` times (default 3) raises
    ``KilledWorker`` and its points are recorded ``failed`` with that reason. Any
    other task-level error (e.g. woundflow missing on the workers) stops the sweep
    with :class:`SweepExecutionError`; what finished so far is kept.

    Args:
        address: Scheduler address, e.g. ``tcp://10.0.0.5:8786``.
        client: An existing ``distributed.Client`` (instead of ``address``).
    """

    def __init__(self, address: str | None = None, client: Any = None) -> None:
        from distributed import Client

        if client is None and address is None:
            raise WoundflowError("DaskExecutor needs a scheduler address or a Client")
        self._own_client = client is None
        try:
            self.client = Client(address, timeout="30s") if client is None else client
        except (OSError, TimeoutError) as exc:
            raise SweepExecutionError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None
        info = self.client.scheduler_info()
        threads = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        self.n_workers = max(1, threads)

    def run(self, function: PointFunction, chunks: Sequence[Chunk]) -> Iterator[list[dict[str, Any]]]:
        """Yield each chunk's records as it completes."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        remote_function = self.client.scatter(function, broadcast=True) if _is_large(function) else function
        futures = [self.client.submit(evaluate_chunk, remote_function, chunk, pure=False) for chunk in chunks]
        chunk_of = {future.key: chunk for future, chunk in zip(futures, chunks)}
        try:
            for future in as_completed(futures):
                chunk = chunk_of[future.key]
                if future.status == "finished":
                    yield future.result()
                    continue
                exc = future.exception()
                if isinstance(exc, KilledWorker):
                    yield _lost_records(chunk, f"Dask workers died running this point ({exc})")
                    continue
                detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
                raise SweepExecutionError(f"Dask task failed outside the simulation: {detail}")
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Close the client if this executor opened it (the cluster keeps running)."""
        if self._own_client:
            self.client.close()


def _is_large(function: Any) -> bool:
    import pickle

    try:
        return len(pickle.dumps(function)) > 100_000
    except Exception:  # noqa: BLE001 - cloudpickle will cope
        return False


def make_executor(workers: int | None = None, scheduler: str | None = None, client: Any = None):
    """Pick an executor: a Dask cluster if ``scheduler``/``client`` is given, else local.

    ``workers=1`` runs in this process (no pool); otherwise local processes, all cores
    by default.
    """
    if scheduler is not None or client is not None:
        return DaskExecutor(scheduler, client=client)
    if workers is not None and int(workers) < 1:
        raise WoundflowError(f"--workers must be >= 1, got {workers}")
    if workers == 1:
        return SerialExecutor()
    return LocalExecutor(workers)
