"""The explorer's controlled runs in forked processes that a newer slider position kills.

The page's controlled run (the solver's default, the mesh controlled to ``space_tol``,
:mod:`woundflow.explorer.page`) takes 0.2 to 1.5 s, ten times a live redraw. In a thread of
the server it had two costs for a press made while it computed: it held the interpreter lock
half the time, so the live redraw took twice as long, and it could stop only at its next
progress report, which the error control's reruns do not make (they report only times beyond
the furthest reported), so it ran on for up to 1.3 s after the press. Here it runs in a
process of its own and a newer press stops it (``SIGSTOP``, then ``SIGKILL``): it stops at
once, wherever it is, and never shares the server's interpreter.

A fresh interpreter takes seconds of CPU to import woundflow and load its compiled kernels,
too much to pay for every killed run. So one *zygote* process, started once per server
(:func:`shared`), imports everything and runs a short simulation of each kind, then forks a
child for each run: a fork of the warm zygote starts computing within milliseconds, and
killing it loses nothing the next run needs. The zygote is single-threaded (it only reads
jobs and forks), so the fork is safe; the children's results come back through the zygote,
the only writer on the pipe to the server, so that a killed child never leaves half a
message there.

Protocol (two pipes): server to zygote, pickled ``("run", job, compute's arguments)`` and
``("cancel", job)``; zygote to server, the job's number (8 bytes) then the pickled ``(run,
None)``, or ``(None, error text)`` when the child died or raised (a bug: compute keeps
parameter and solver errors as the run's message); job 0 says the zygote has warmed up, job -1
carries the zygote's own traceback. A cancelled job's result, if it was already on its way, is
dropped unread. A cancelled child is stopped at once (``SIGSTOP``) and killed a little later
(see :func:`_serve`).
"""

from __future__ import annotations

import itertools
import os
import pickle
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import Any, cast

__all__ = ["ControlledRuns", "shared", "AVAILABLE"]

#: Forked workers need ``os.fork`` (POSIX); elsewhere the page computes in a thread.
AVAILABLE = hasattr(os, "fork") and sys.platform != "win32"

#: The job numbers of the zygote's "warmed up" and "failed" messages (jobs count from 1).
_READY, _FAILED = 0, -1
#: Bytes of the job number that heads every message from the zygote.
_HEADER = 8
_SINGLE_THREADED = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class ControlledRuns:
    """A zygote process and the server side of its pipes: submit runs, cancel them.

    Results arrive on a reader thread, which calls the ``done`` callback given to
    :meth:`submit` (a page hands them to its Document with ``add_next_tick_callback``).

    Args:
        warm_up: Run a whole simulation in the zygote before the first fork (a page's runs then
            start computing at once); False starts faster and leaves each child to load what it
            needs (tests).
    """

    def __init__(self, warm_up: bool = True) -> None:
        from multiprocessing.connection import Connection

        to_zygote_r, to_zygote_w = os.pipe()
        from_zygote_r, from_zygote_w = os.pipe()
        env = {**os.environ, **_SINGLE_THREADED}
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "woundflow.explorer.worker",
                str(to_zygote_r),
                str(from_zygote_w),
                str(int(warm_up)),
            ],
            pass_fds=(to_zygote_r, from_zygote_w),
            env=env,
            # not the server's own streams: a test or a terminal reading them to their end does not wait
            # for it; what goes wrong in it comes back through the pipe (see _main)
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=True,
            # its own process group: no Ctrl-C of the terminal reaches it, close() kills it with its children
            start_new_session=True,
        )
        os.close(to_zygote_r)
        os.close(from_zygote_w)
        self._send_conn = Connection(to_zygote_w, readable=False)
        self._recv_conn = Connection(from_zygote_r, writable=False)
        self._lock = threading.Lock()
        self._jobs = itertools.count(1)
        self._waiting: dict[int, Callable[[Any, str | None], None]] = {}
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, name="woundflow-explorer-runs", daemon=True)
        self._reader.start()

    @property
    def alive(self) -> bool:
        """True while the zygote runs."""
        return self.process.poll() is None

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Wait until the zygote has warmed up (runs submitted before then wait for it too)."""
        return self._ready.wait(timeout)

    def children(self) -> list[int]:
        """Process ids of the zygote's children now, i.e. the runs computing (Linux only)."""
        path = f"/proc/{self.process.pid}/task/{self.process.pid}/children"
        with open(path) as file:
            return [int(pid) for pid in file.read().split()]

    def submit(self, done: Callable[[Any, str | None], None], *args: Any, **kwargs: Any) -> int:
        """Start ``model.compute(*args, **kwargs)`` in a fresh child; returns the job's number.

        ``done(run, None)`` is called from the reader thread with the :class:`ExplorerRun`, or
        ``done(None, text)`` if the child died or raised; never for a cancelled job.
        """
        with self._lock:
            job = next(self._jobs)
            self._waiting[job] = done
            self._send_conn.send(("run", job, args, kwargs))
        return job

    def cancel(self, job: int) -> None:
        """Kill the job's child (if it still runs); its result, if already sent, is dropped."""
        with self._lock:
            if self._waiting.pop(job, None) is not None:
                try:
                    self._send_conn.send(("cancel", job))
                except OSError:  # the zygote is gone: nothing left to kill
                    pass

    def close(self) -> None:
        """Kill the zygote and every child (its process group) at once."""
        with self._lock:
            self._waiting.clear()
            try:
                self._send_conn.close()
            except OSError:
                pass
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):  # already gone
            pass
        self.process.wait(5)

    def _read(self) -> None:
        failure = None
        while True:
            try:
                message = self._recv_conn.recv_bytes()
            except (EOFError, OSError):
                break
            job = int.from_bytes(message[:_HEADER], "little", signed=True)
            if job == _READY:
                self._ready.set()
                continue
            with self._lock:
                done = self._waiting.pop(job, None)
            if done is None and job != _FAILED:  # cancelled: not even unpickled (30 ms for a big run)
                continue
            run, error = pickle.loads(message[_HEADER:])
            if job == _FAILED:
                failure = error
            elif done is not None:
                _deliver(done, run, error)
        # the zygote is gone: the runs still waiting get a message (the next submit starts a new zygote)
        self.process.wait()
        with self._lock:
            waiting, self._waiting = list(self._waiting.values()), {}
        why = failure or f"exit status {self.process.returncode}"
        for done in waiting:
            _deliver(done, None, f"the controlled-run process stopped ({why})")


def _deliver(done: Callable[[Any, str | None], None], run: Any, error: str | None) -> None:
    try:
        done(run, error)
    except Exception:  # e.g. the page's session has closed: the other pages' results still come
        import logging

        logging.getLogger(__name__).exception("explorer: a controlled run's result was not delivered")


_shared: ControlledRuns | None = None
_shared_lock = threading.Lock()


def shared() -> ControlledRuns | None:
    """The process's zygote, started on first use; None where forking is not available."""
    global _shared
    if not AVAILABLE:
        return None
    with _shared_lock:
        if _shared is None or not _shared.alive:
            _shared = ControlledRuns()
            import atexit

            atexit.register(_shared.close)
        return _shared


# ---------------------------------------------------------------------------------- the zygote
def _warm_up() -> None:
    """Import and compile everything a run uses, so that each fork starts computing at once."""
    import numpy as np

    import woundflow as wf
    from woundflow.explorer import model
    from woundflow.fitting import LayerObservations, synthesize

    values = wf.preset("control-fiber").model_dump()
    # a whole run that closes, with data: every code path a page's run takes (each child would
    # otherwise load what the warm-up missed again, and lose it when it exits)
    table = synthesize(wf.preset("control-fiber"), np.arange(0.0, 25.0, 4.0), noise=0.0, seed=0)
    observations = LayerObservations.from_table(table, "warm-up")
    model.compute(values, model.DEFAULT_T_END, observations)
    model.compute(values, model.DEFAULT_T_END, observations, n_cells=model.INTERACTIVE_CELLS)


def _child(conn, args: tuple, kwargs: dict) -> None:
    """A forked child: compute, send the pickled ``(run, error)`` to the zygote, exit without cleanup."""
    try:
        from woundflow.explorer import model

        result: tuple[Any, str | None]
        try:
            result = (model.compute(*args, **kwargs), None)
        except BaseException as exc:  # a bug, not a bad parameter: say so in the page
            result = (None, f"{type(exc).__name__}: {exc}")
        conn.send_bytes(pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL))
    finally:
        os._exit(0)


def _serve(read_fd: int, write_fd: int, warm_up: bool = True) -> None:
    """The zygote's loop: fork a child per run, kill it on cancel, forward its result."""
    import gc
    from multiprocessing.connection import Connection, Pipe, wait

    server_in = Connection(read_fd, writable=False)
    server_out = Connection(write_fd, readable=False)
    if warm_up:
        _warm_up()
    gc.collect()
    gc.freeze()  # the warm objects stay shared with the children (no copy-on-write of their headers)
    server_out.send_bytes(_message(_READY, None, None))
    children: dict[Any, tuple[int, int]] = {}  # child's connection -> (job, pid)
    by_job: dict[int, Any] = {}
    stopped: list[int] = []  # cancelled children, stopped; killed once nothing else waits (see below)

    def forget(conn) -> int:
        job, pid = children.pop(conn)
        by_job.pop(job, None)
        conn.close()
        return pid

    def kill_stopped() -> None:
        for pid in stopped:
            os.kill(pid, signal.SIGKILL)
        for pid in stopped:
            os.waitpid(pid, 0)
        stopped.clear()

    while True:
        # A cancelled child gets SIGSTOP, which halts it within milliseconds; SIGKILL's teardown of
        # its address space (a fork of this 300 MB process) costs a core for 20 to 90 ms, so it waits
        # until the next run has started or a second passed without a message: not while the page
        # redraws for the change that cancelled it.
        ready_list = wait([server_in, *children], timeout=1.0 if stopped else None)
        if not ready_list:
            kill_stopped()
        for ready in ready_list:
            if ready is server_in:
                try:
                    message = server_in.recv()
                except (EOFError, OSError):  # the server is gone
                    stopped.extend(forget(conn) for conn in list(children))
                    kill_stopped()
                    return
                if message[0] == "run":
                    _, job, args, kwargs = message
                    mine, theirs = Pipe(duplex=False)
                    pid = os.fork()
                    if pid == 0:
                        mine.close()
                        server_in.close()
                        server_out.close()
                        _child(theirs, args, kwargs)
                    theirs.close()
                    children[mine] = (job, pid)
                    by_job[job] = mine
                    kill_stopped()
                elif message[0] == "cancel" and message[1] in by_job:
                    pid = forget(by_job[message[1]])
                    os.kill(pid, signal.SIGSTOP)
                    stopped.append(pid)
            elif ready in children:
                job = children[ready][0]
                try:
                    payload = cast(Connection, ready).recv_bytes()
                except (EOFError, OSError):
                    payload = pickle.dumps((None, "the controlled run's child process died"))
                os.waitpid(forget(ready), 0)
                server_out.send_bytes(_header(job) + payload)


def _header(job: int) -> bytes:
    return job.to_bytes(_HEADER, "little", signed=True)


def _message(job: int, run: Any, error: str | None) -> bytes:
    """What the zygote sends the server: the job's number, then the pickled ``(run, error)``."""
    return _header(job) + pickle.dumps((run, error), protocol=pickle.HIGHEST_PROTOCOL)


def _main(argv: list[str]) -> None:
    """The zygote's entry point; its children die with it, whatever stops it."""
    write_fd = int(argv[1])
    try:
        _serve(int(argv[0]), write_fd, argv[2] != "0")
    except (BrokenPipeError, EOFError):  # the server died without closing the pipes
        pass
    except BaseException:  # a bug: its traceback to the server (this process has no stderr)
        import traceback
        from multiprocessing.connection import Connection

        try:
            Connection(write_fd, readable=False).send_bytes(_message(_FAILED, None, traceback.format_exc()))
        except OSError:
            pass
    finally:
        if os.getpgid(0) == os.getpid():  # its own process group (ControlledRuns starts it so): with the children
            os.killpg(0, signal.SIGKILL)


if __name__ == "__main__":
    _main(sys.argv[1:])
