"""Sweep engine: value parsing, grids, resume, failures, lost workers, kill -9, CLI."""

from __future__ import annotations

import math
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from woundflow import preset
from woundflow.cli import main
from woundflow.errors import ParameterError
from woundflow.sweeps import (
    LocalExecutor,
    full_points,
    grid_table,
    parse_axes,
    parse_values,
    point_key,
    run_points,
    sweep,
)
from woundflow.testing import StandInOutcomes


# ---------------------------------------------------------------------------------- parsing
def test_range_includes_stop_and_gives_exact_decimals():
    values = parse_values("0:0.05:0.005")
    assert len(values) == 11 and values[0] == 0.0 and values[-1] == 0.05
    assert values[6] == 0.03 and values[3] == 0.015  # the presets' values, exactly
    assert parse_values("0.012:0.024:0.002") == (0.012, 0.014, 0.016, 0.018, 0.02, 0.022, 0.024)
    assert parse_values("10,20,50") == (10.0, 20.0, 50.0)
    assert parse_values("1:0:-0.5") == (1.0, 0.5, 0.0)
    assert parse_values("0:1:0.3") == (0.0, 0.3, 0.6, 0.9)  # stop not on the grid: not passed


@pytest.mark.parametrize(
    "text, message",
    [
        ("beta=0:1:0", "step must not be 0"),
        ("beta=0:1", "START:STOP:STEP"),
        ("beta=1:0:0.1", "does not go"),
        ("beta=a,b", "not a number"),
        ("nope=1,2", "unknown parameter"),
        ("beta", "expected NAME="),
        ("beta=1,1", "repeated value"),
    ],
)
def test_bad_specifications_are_clear_errors(text, message):
    with pytest.raises(ParameterError, match=message):
        parse_axes([text])


def test_grid_order_and_validation():
    axes = parse_axes(["beta=0,0.01", "eta=10,20,50"])
    table = grid_table(axes)
    assert len(table) == 6 and list(table.iloc[1]) == [0.0, 20.0]  # last axis fastest
    points = full_points(preset("reference"), table)
    assert points[4] == {**points[4], "beta": 0.01, "eta": 20.0, "zeta": 0.015, "gamma": 0.02}
    with pytest.raises(ParameterError, match=r"point 2 \(k_h=1.5\).*k_h"):
        full_points(preset("reference"), pd.DataFrame({"k_h": [0.5, 1.5]}))
    assert point_key(points[0]) == point_key(dict(reversed(list(points[0].items()))))
    assert point_key(points[0]) != point_key(points[1])


# ---------------------------------------------------------------------------------- engine
def _points(n_beta=11, n_eta=6):
    axes = {"beta": parse_values(f"0:{0.005 * (n_beta - 1):.3f}:0.005"), "eta": tuple(10.0 * (1 + np.arange(n_eta)))}
    return full_points(preset("reference"), grid_table(axes))


def _expected(points, function):
    return [function(dict(p)) for p in points]


def test_serial_and_local_processes_agree_with_direct_calls(tmp_path):
    points = _points()
    function = StandInOutcomes()
    serial = run_points(points, tmp_path / "a", function, workers=1, progress=False)
    local = run_points(points, tmp_path / "b", function, workers=2, chunk_size=5, progress=False)
    pd.testing.assert_frame_equal(serial.table, local.table)
    direct = pd.DataFrame(_expected(points, function))
    np.testing.assert_array_equal(local.table[direct.columns].to_numpy(), direct.to_numpy())
    assert (local.table["status"] == "done").all() and local.n_computed == len(points)
    written = pd.read_csv(tmp_path / "b" / "results.csv", keep_default_na=False, na_values=[""])
    np.testing.assert_array_equal(written["closure_time"], local.table["closure_time"])


def test_resume_computes_only_the_missing_points(tmp_path):
    points = _points()
    function = StandInOutcomes()
    first = run_points(points[:25], tmp_path, function, workers=1, progress=False)
    assert first.n_computed == 25
    seen = []
    second = run_points(
        points,
        tmp_path,
        function,
        workers=1,
        progress=False,
        on_records=lambda recs: seen.extend(r["key"] for r in recs),
    )
    assert second.n_cached == 25 and second.n_computed == len(points) - 25
    assert set(seen) == {point_key(p) for p in points[25:]}
    fresh = run_points(points, tmp_path / "fresh", function, workers=1, progress=False)
    pd.testing.assert_frame_equal(second.table, fresh.table)


def test_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    points = _points()
    result = run_points(points, tmp_path, StandInOutcomes(fail_beta=0.02), workers=2, progress=False)
    failed = result.table[result.table["status"] == "failed"]
    assert len(failed) == 6 and (failed["beta"] == 0.02).all() and result.n_failed == 6
    assert failed["message"].str.contains("SolverError: stand-in solver failure at beta=0.02").all()
    assert failed["closure_time"].isna().all()
    assert (result.table.loc[result.table["beta"] != 0.02, "status"] == "done").all()
    again = run_points(points, tmp_path, StandInOutcomes(fail_beta=0.02), workers=1, progress=False)
    assert again.n_computed == 0  # failed points are results too
    retried = run_points(
        points, tmp_path, StandInOutcomes(fail_beta=0.02), workers=1, progress=False, retry_failed=True
    )
    assert retried.n_computed == 6


def test_worker_process_death_is_survived(tmp_path):
    """Points that kill their worker are failed after two losses; all others complete."""
    points = _points(n_beta=6, n_eta=4)
    result = run_points(
        points, tmp_path, StandInOutcomes(crash_beta=0.01), executor=LocalExecutor(2), chunk_size=3, progress=False
    )
    table = result.table
    crashed = table["beta"] == 0.01
    assert (table.loc[crashed, "status"] == "failed").all()
    assert table.loc[crashed, "message"].str.contains("worker process died").all()
    expected = pd.DataFrame(_expected([p for p, c in zip(points, crashed, strict=False) if not c], StandInOutcomes()))
    np.testing.assert_array_equal(table.loc[~crashed, expected.columns].to_numpy(), expected.to_numpy())


def test_real_solver_sweep_matches_direct_runs_and_marks_solver_failures(tmp_path):
    from woundflow.solvers.lagrangian import run

    base = preset("reference")
    result = sweep(
        base,
        tmp_path,
        axes={"zeta": (0.0, 0.015, 20.0), "beta": (0.0, 0.03)},
        t_end=60.0,
        max_steps=300,
        workers=1,
        progress=False,
    )
    table = result.table
    bad = table["zeta"] == 20.0
    assert (table.loc[bad, "status"] == "failed").all()
    assert table.loc[bad, "message"].str.contains("SolverError").all()
    assert table.loc[bad, "message"].str.contains("maximum number of time steps").all()
    for _, row in table[~bad].iterrows():
        raw = run(base.replace(zeta=row["zeta"], beta=row["beta"]), 60.0, output_times=[], max_steps=300)
        assert row["status"] == "done"
        np.testing.assert_equal([row["closure_time"], row["onset_time"]], [raw.closure_time, raw.onset_time])
        if math.isfinite(raw.closure_time):
            assert row["onset_ratio"] == raw.onset_time / raw.closure_time


# ---------------------------------------------------------------------------------- CLI
def test_cli_sweep_and_clear_errors(tmp_path, capsys):
    out = tmp_path / "s"
    common = [
        "sweep",
        "--base",
        "reference",
        "--param",
        "beta=0:0.02:0.01",
        "--param",
        "eta=10,50",
        "--workers",
        "1",
        "--no-progress",
        "--out",
        str(out),
    ]
    args = [*common, "--t-end", "60"]
    assert main(args) == 0
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 6 and {"beta", "eta", "closure_time", "onset_time", "onset_ratio", "status"} <= set(table)
    assert "6 computed" in capsys.readouterr().out
    assert main(args) == 0
    assert "6 from the store, 0 computed" in capsys.readouterr().out
    assert main([*common, "--t-end", "30"]) == 2
    assert "other options (t_end: stored 60.0, now 30.0)" in capsys.readouterr().err
    assert main(["sweep", "--param", "k_h=0:1.5:0.5", "--out", str(tmp_path / "x")]) == 2
    assert "k_h (fiber dispersion k_H) must be in [0, 1]" in capsys.readouterr().err


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-c", "from woundflow.cli import main; main()", *args]


def _stored(path) -> int:
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def _group_gone(pgid: int, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    os.killpg(pgid, signal.SIGKILL)  # do not leave them running
    return False


def test_kill_9_mid_sweep_then_resume_gives_the_uninterrupted_table(tmp_path):
    """kill -9 a real local sweep (CLI, 2 processes) mid-run; the same command resumes."""
    grid = ["--param", "beta=0:0.05:0.005", "--param", "eta=0:100:10", "--param", "gamma=0.016,0.022"]
    n_points = 11 * 11 * 2
    out = tmp_path / "killed"
    args = [
        "sweep",
        "--base",
        "reference",
        *grid,
        "--t-end",
        "48",
        "--workers",
        "2",
        "--chunk-size",
        "4",
        "--no-progress",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(_cli(*args), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _stored(out / "results.sqlite") < 40 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert _group_gone(proc.pid), "worker processes outlived the killed sweep"
    kept = _stored(out / "results.sqlite")
    assert 40 <= kept < n_points
    resumed = subprocess.run(_cli(*args), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{n_points} points: {kept} from the store, {n_points - kept} computed, 0 failed" in resumed.stdout
    with sqlite3.connect(out / "results.sqlite") as db:
        assert db.execute("SELECT MAX(attempts) FROM results").fetchone()[0] == 1  # nothing done twice
    fresh = tmp_path / "fresh"
    assert main([*args[:-1], str(fresh)]) == 0  # the same command, uninterrupted
    pd.testing.assert_frame_equal(pd.read_csv(out / "results.csv"), pd.read_csv(fresh / "results.csv"))


def test_cli_points_file_and_progress_bar(tmp_path, capsys):
    points = tmp_path / "points.csv"
    pd.DataFrame({"beta": [0.0, 0.03], "eta": [25.0, 50.0]}).to_csv(points, index=False)
    out = tmp_path / "p"
    assert (
        main(
            [
                "sweep",
                "--points",
                str(points),
                "--base",
                "reference",
                "--t-end",
                "60",
                "--workers",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    bar = capsys.readouterr().err
    assert "2/2" in bar and "failed=0" in bar and "<00:00" in bar  # done/total, failed, time left
    table = pd.read_csv(out / "results.csv")
    assert list(table["beta"]) == [0.0, 0.03] and list(table["eta"]) == [25.0, 50.0]
    assert (table["zeta"] == 0.015).all() and (table["status"] == "done").all()
    assert main(["sweep", "--points", str(points), "--param", "beta=0,1", "--out", str(out)]) == 2
    assert "one of the two" in capsys.readouterr().err


def test_progress_counts_failures(capsys):
    from woundflow.sweeps.progress import SweepProgress

    bar = SweepProgress(10, already=4, failed=1)
    bar.update(3, 2)
    bar.close()
    text = capsys.readouterr().err
    assert "7/10" in text and "failed=3" in text and bar.failed == 3


def test_full_points_of_a_grid_checks_each_value_once_and_equals_the_row_by_row_check(monkeypatch):
    """A grid over per-field-checked parameters is validated value by value: the same dicts (values and key
    order) as validating every row, and an invalid value is still reported with its row."""
    from woundflow.sweeps import grid as grid_module

    table = grid_module.grid_table({"beta": (0.0, 0.01, 0.02), "eta": (10.0, 50.0), "gamma": (0.012, 0.02)})
    base = preset("control-fiber", border_tension=0.5)
    fast = grid_module.full_points(base, table)
    monkeypatch.setattr(grid_module, "_FIELD_CHECKED", ())
    slow = grid_module.full_points(base, table)
    assert fast == slow and [list(p) for p in fast] == [list(p) for p in slow] and fast[0]["border_tension"] == 0.5
    monkeypatch.undo()
    bad = pd.DataFrame({"beta": [0.01, -0.01], "gamma": [0.01, 0.02]})
    with pytest.raises(ParameterError, match=r"point 2 \(beta=-0.01"):
        grid_module.full_points(base, bad)
