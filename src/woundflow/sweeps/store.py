"""The embedded results store of a sweep: one SQLite database in the output folder.

Why SQLite (and not append-only CSV/JSON lines):

* Each batch of results is one transaction. A transaction is either wholly in the
  database or not at all, so a sweep killed at any instant (``kill -9``, a lost Dask
  worker, a full disk) leaves a consistent store; there is no half-written last line
  to detect and repair, as with appended text files.
* The database runs in WAL mode with ``synchronous=FULL``: a committed batch survives
  the death of the process and of the machine's power.
* Only the sweep's driver process writes (workers return their results to it), so
  there is no concurrent-writer locking; readers (a progress monitor, a test, another
  shell running ``sqlite3``) can read while it runs.
* It is in the Python standard library: nothing to install, one file to copy.

Layout: table ``meta`` (name, value) holds the sweep's specification (the point
function and its options), checked on resume; table ``results`` holds one row per
finished point: key, parameters (JSON), status (``done`` / ``failed``), message,
outcomes (JSON), elapsed seconds, finish time and attempts.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import pandas as pd

from woundflow.errors import WoundflowError

__all__ = ["ResultStore", "STORE_NAME", "SweepSpecError", "StoreError", "SweepLock"]

#: File name of the store inside a sweep's output folder.
STORE_NAME = "results.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY,
    params TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    message TEXT NOT NULL DEFAULT '',
    outcomes TEXT NOT NULL DEFAULT '{}',
    elapsed REAL,
    finished_at REAL,
    attempts INTEGER NOT NULL DEFAULT 1
);
"""


class SweepSpecError(WoundflowError, ValueError):
    """The output folder holds a sweep with another specification."""


class StoreError(WoundflowError, OSError):
    """The results store cannot be opened or written (damaged, read-only, locked)."""


def _store_error(path: Path, exc: BaseException) -> StoreError:
    text = " ".join(str(exc).split())
    if (
        isinstance(exc, sqlite3.DatabaseError)
        and not isinstance(exc, sqlite3.OperationalError)
        or "malformed" in text
        or "not a database" in text
    ):
        return StoreError(
            f"{path}: the results store is damaged ({text}); move it away (or use another --out folder) to start afresh"
        )
    return StoreError(f"{path}: cannot use the results store ({text}); is the folder writable?")


class SweepLock:
    """An exclusive lock on a sweep's output folder, held while one process computes its points.

    A second process that tries to run the same folder at once gets a :class:`StoreError` saying
    which process holds it (rerun after it finishes: the store resumes). The lock is an
    ``fcntl.flock`` on ``results.sqlite.lock``, released by the kernel when the holder dies, so
    a ``kill -9`` leaves no stale lock.
    """

    def __init__(self, store_path: str | Path) -> None:
        self.path = Path(f"{store_path}.lock")
        self._handle: IO[str] | None = None

    def acquire(self) -> SweepLock:
        """Take the lock or raise StoreError at once (never waits)."""
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock (the store stays consistent, points may run twice)
            return self
        try:
            handle = open(self.path, "a+")
        except OSError as exc:
            raise _store_error(self.path, exc) from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise StoreError(
                f"{self.path.parent}: another woundflow run ({holder}) is computing this folder "
                "now; wait for it to finish and rerun to resume, or use another --out"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on {socket.gethostname()}")
        handle.flush()
        self._handle = handle
        return self

    def release(self) -> None:
        """Release the lock (closing the file releases the flock)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> SweepLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _dumps(value: Any, sort_keys: bool = True) -> str:
    # json writes floats with repr (exact round trip) and NaN as NaN.
    return json.dumps(value, sort_keys=sort_keys, separators=(",", ":"))


class ResultStore:
    """Results of one sweep, kept in ``DIR/results.sqlite``.

    Args:
        path: The database file (created with its folder if missing).
        spec: What the results depend on besides the point (point function and its
            options, e.g. ``t_end``). A new store records it; an existing one must hold
            the same, or :class:`SweepSpecError` is raised (a resume with other options
            would silently mix results).
    """

    def __init__(self, path: str | Path, spec: Mapping[str, Any] | None = None) -> None:
        self.path = Path(path)
        if self.path.parent.exists() and not self.path.parent.is_dir():
            raise StoreError(f"{self.path.parent}: is a file, not a folder; give --out a folder")
        existed = self.path.exists()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
            if existed:
                problem = self._db.execute("PRAGMA quick_check").fetchone()[0]
                if problem != "ok":
                    raise sqlite3.DatabaseError(f"integrity check: {problem}")
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(_SCHEMA)
            if spec is not None:
                self._check_spec(dict(spec))
        except (sqlite3.Error, OSError) as exc:
            raise _store_error(self.path, exc) from None

    # -- specification -------------------------------------------------------------
    def _check_spec(self, spec: dict[str, Any]) -> None:
        text = _dumps(spec)
        row = self._db.execute("SELECT value FROM meta WHERE name = 'spec'").fetchone()
        if row is None:
            self._db.execute("INSERT INTO meta (name, value) VALUES ('spec', ?)", (text,))
        elif row[0] != text:
            old = json.loads(row[0])
            changed = sorted(k for k in set(old) | set(spec) if old.get(k) != spec.get(k))
            details = "; ".join(f"{k}: stored {old.get(k)!r}, now {spec.get(k)!r}" for k in changed)
            raise SweepSpecError(
                f"{self.path}: this folder holds a sweep with other options ({details}); "
                "use another output folder or the same options to resume"
            )

    @property
    def spec(self) -> dict[str, Any]:
        """The stored specification ({} if none)."""
        row = self._db.execute("SELECT value FROM meta WHERE name = 'spec'").fetchone()
        return {} if row is None else json.loads(row[0])

    # -- results -------------------------------------------------------------------
    def finished_keys(self, include_failed: bool = True) -> set[str]:
        """Keys of the points with a stored result (``done``, and ``failed`` if asked)."""
        query = "SELECT key FROM results" + ("" if include_failed else " WHERE status = 'done'")
        return {row[0] for row in self._db.execute(query)}

    def record(self, records: Iterable[Mapping[str, Any]]) -> int:
        """Write finished points in one transaction; returns how many were written.

        Each record has ``key``, ``params`` (dict), ``status``, and optionally
        ``message``, ``outcomes`` (dict), ``elapsed`` (s).
        """
        now = time.time()
        rows = [
            (
                r["key"],
                _dumps(r["params"]),
                r["status"],
                str(r.get("message", "")),
                _dumps(r.get("outcomes", {}), sort_keys=False),
                r.get("elapsed"),
                now,
            )
            for r in records
        ]
        if not rows:
            return 0
        try:
            self._db.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as exc:
            raise _store_error(self.path, exc) from None
        try:
            self._db.executemany(
                "INSERT INTO results (key, params, status, message, outcomes, elapsed, finished_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT(key) DO UPDATE SET "
                "params=excluded.params, status=excluded.status, message=excluded.message, "
                "outcomes=excluded.outcomes, elapsed=excluded.elapsed, "
                "finished_at=excluded.finished_at, attempts=results.attempts + 1",
                rows,
            )
            self._db.execute("COMMIT")
        except BaseException as exc:
            self._db.execute("ROLLBACK")
            if isinstance(exc, sqlite3.Error):
                raise _store_error(self.path, exc) from None
            raise
        return len(rows)

    def count(self) -> dict[str, int]:
        """Number of stored points by status."""
        counts = {"done": 0, "failed": 0}
        for status, n in self._db.execute("SELECT status, COUNT(*) FROM results GROUP BY status"):
            counts[status] = n
        return counts

    def records(self, keys: Sequence[str] | None = None) -> dict[str, dict[str, Any]]:
        """Stored rows as ``{key: {params, status, message, outcomes, elapsed, attempts}}``."""
        cursor = self._db.execute("SELECT key, params, status, message, outcomes, elapsed, attempts FROM results")
        wanted = None if keys is None else set(keys)
        out = {}
        for key, params, status, message, outcomes, elapsed, attempts in cursor:
            if wanted is not None and key not in wanted:
                continue
            out[key] = {
                "params": json.loads(params),
                "status": status,
                "message": message,
                "outcomes": json.loads(outcomes),
                "elapsed": elapsed,
                "attempts": attempts,
            }
        return out

    def frame(self) -> pd.DataFrame:
        """Every stored row as a flat table (parameters and outcomes as columns)."""
        rows = []
        for key, rec in self.records().items():
            rows.append(
                {
                    "key": key,
                    **rec["params"],
                    **rec["outcomes"],
                    "status": rec["status"],
                    "message": rec["message"],
                    "elapsed_s": rec["elapsed"],
                    "attempts": rec["attempts"],
                }
            )
        return pd.DataFrame(rows)

    def close(self) -> None:
        """Close the database connection."""
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
