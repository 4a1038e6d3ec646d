"""The SQLite results store: round trip, resume bookkeeping, spec check, atomic batches."""

from __future__ import annotations

import math
import os
import signal
import sqlite3
import subprocess
import sys

import pytest

from woundflow.sweeps.store import STORE_NAME, ResultStore, SweepSpecError


def _record(i: int, status: str = "done") -> dict:
    return {
        "key": f"k{i}",
        "params": {"beta": i / 1000, "eta": 10.0 * i},
        "status": status,
        "message": "" if status == "done" else f"boom {i}",
        "outcomes": {"closure_time": 1.0 / 3.0 + i, "onset_time": math.nan},
        "elapsed": 0.1,
    }


def test_round_trip_is_exact(tmp_path):
    with ResultStore(tmp_path / STORE_NAME, spec={"function": "f", "t_end": 24.0}) as store:
        store.record([_record(i) for i in range(5)] + [_record(5, "failed")])
        records = store.records()
        assert store.count() == {"done": 5, "failed": 1}
    assert records["k3"]["outcomes"]["closure_time"] == 1.0 / 3.0 + 3  # exact float round trip
    assert math.isnan(records["k3"]["outcomes"]["onset_time"])
    assert records["k5"]["status"] == "failed" and records["k5"]["message"] == "boom 5"
    assert list(records["k1"]["outcomes"]) == ["closure_time", "onset_time"]  # order kept


def test_reopen_resumes_and_rewrites_count_attempts(tmp_path):
    path = tmp_path / STORE_NAME
    with ResultStore(path, spec={"function": "f"}) as store:
        store.record([_record(i) for i in range(3)])
    with ResultStore(path, spec={"function": "f"}) as store:
        assert store.finished_keys() == {"k0", "k1", "k2"}
        store.record([_record(1, "failed")])
        assert store.finished_keys(include_failed=False) == {"k0", "k2"}
        assert store.records(["k1"])["k1"]["attempts"] == 2


def test_other_spec_is_refused(tmp_path):
    path = tmp_path / STORE_NAME
    ResultStore(path, spec={"function": "f", "t_end": 24.0}).close()
    with pytest.raises(SweepSpecError, match="t_end: stored 24.0, now 48.0"):
        ResultStore(path, spec={"function": "f", "t_end": 48.0})


_WRITER = """
import sys
from woundflow.sweeps.store import ResultStore
store = ResultStore(sys.argv[1], spec={"function": "writer"})
batch = 0
while True:
    store.record([{"key": f"b{batch}-{j}", "params": {"j": j}, "status": "done",
                   "outcomes": {"x": float(j)}} for j in range(50)])
    batch += 1
    print(batch, flush=True)
"""


def test_kill_9_while_writing_leaves_whole_batches(tmp_path):
    """A writer killed mid-stream leaves a readable store holding only complete batches."""
    path = tmp_path / STORE_NAME
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        for _ in range(20):  # let it commit some batches
            proc.stdout.readline()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    with ResultStore(path) as store:
        n = sum(store.count().values())
    assert n >= 20 * 50 and n % 50 == 0
    assert sqlite3.connect(path).execute("PRAGMA integrity_check").fetchone()[0] == "ok"
