"""Property-based fuzzing (hypothesis) of the CLI's numeric options and of the table readers.

The property of issue 16: whatever a user gives, the answer is exit 0 with finite results, or
exit 2 with one line (a WoundflowError from the API), never a traceback, never a hang. The
default suite runs a few dozen examples per test with a deadline (derandomized, so it is
reproducible); ``WOUNDFLOW_FUZZ_EXAMPLES=500`` runs that many random table examples instead.
"""

from __future__ import annotations

import math
import os
import time
import warnings

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from woundflow.cli import main
from woundflow.errors import WoundflowError

#: Numbers a user might type: typos, limits, non-numbers and sensible values.
_NUMBERS = [
    "0",
    "-1",
    "-0.5",
    "1e-9",
    "1e-300",
    "0.5",
    "2",
    "6",
    "1e6",
    "1e9",
    "1e300",
    "nan",
    "inf",
    "-inf",
    "abc",
    "",
    "1,5",
    "0x10",
    "True",
]
_PARAMETERS = ["beta", "zeta", "eta", "k_h", "gamma", "mu", "r0", "r_out", "closure_radius"]

#: Examples per table-reader test; the environment variable asks for a longer, random run.
_TABLE_EXAMPLES = int(os.environ.get("WOUNDFLOW_FUZZ_EXAMPLES", "40"))
_RANDOM = "WOUNDFLOW_FUZZ_EXAMPLES" in os.environ

_FAST = settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture], derandomize=True
)


def _check_cli(capsys, code: int, elapsed: float) -> tuple[str, str]:
    captured = capsys.readouterr()
    err_lines = [line for line in captured.err.splitlines() if line.strip()]
    assert "Traceback" not in captured.err
    assert elapsed < 60, "a bad number must not make a run take minutes"
    if code == 0:
        return captured.out, captured.err
    assert code == 2, captured.err
    errors = [line for line in err_lines if line.startswith("woundflow: error:")]
    assert len(errors) == 1, err_lines
    return captured.out, captured.err


@_FAST
@given(
    t_end=st.sampled_from(_NUMBERS[:13] + ["abc"]),
    dt_output=st.sampled_from(_NUMBERS[:13]),
    name=st.sampled_from(_PARAMETERS),
    value=st.sampled_from(_NUMBERS),
)
def test_simulate_numeric_options(t_end, dt_output, name, value, tmp_path, capsys):
    config = tmp_path / "fast.toml"
    config.write_text('preset = "reference"\n[solver]\nn_cells = 16\ntol = 1e-4\nmax_steps = 5000\n')
    out = tmp_path / "run.nc"
    out.unlink(missing_ok=True)
    start = time.perf_counter()
    code = main(
        [
            "simulate",
            "-c",
            str(config),
            "--t-end",
            t_end,
            "--dt-output",
            dt_output,
            "--set",
            f"{name}={value}",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    _check_cli(capsys, code, time.perf_counter() - start)
    if code == 0:
        from woundflow.io import load_dataset

        ds = load_dataset(out)
        for variable in ("R", "r", "v", "f_er", "f_eth", "sigma_rr"):
            assert np.all(np.isfinite(ds[variable].values)), variable


@_FAST
@given(
    option=st.sampled_from(["--n-cells", "--tol", "--max-steps", "--t-end", "--chunk-size", "--workers"]),
    value=st.sampled_from(_NUMBERS),
)
def test_sweep_numeric_options(option, value, tmp_path, capsys):
    out = tmp_path / f"s{abs(hash((option, value)))}"
    base = [
        "sweep",
        "--out",
        str(out),
        "--param",
        "gamma=0.02",
        "--t-end",
        "6",
        "--n-cells",
        "16",
        "-j",
        "1",
        "--no-progress",
    ]
    args = list(base)
    if option in args:  # replace the default value
        args[args.index(option) + 1] = value
    else:
        args += [option, value]
    start = time.perf_counter()
    code = main(args)
    output, _ = _check_cli(capsys, code, time.perf_counter() - start)
    if code == 0:
        table = pd.read_csv(out / "results.csv")
        assert (table["status"] == "done").all() and np.isfinite(table["closure_time"].fillna(0)).all()


# --------------------------------------------------------------------------- table readers
_CELLS = ["", "nan", "NaN", "1e300", "-1e300", "fast", "-1", "0", "1", "2.5", "12", "850", "1700", "inf", '"3"']


def _table_text(header: list[str], rows: list[list[str]], delimiter: str, bom: bool) -> str:
    lines = [delimiter.join(header)] + [delimiter.join(row) for row in rows]
    return ("\ufeff" if bom else "") + "\n".join(lines) + "\n"


def _tables(columns: list[str]):
    cell = st.sampled_from(_CELLS)
    header = st.one_of(
        st.just(columns),
        st.permutations(columns),
        st.lists(st.sampled_from(columns + ["extra"]), max_size=len(columns) + 1, unique=True),
    )

    @st.composite
    def build(draw):
        names = draw(header)
        rows = draw(st.lists(st.lists(cell, min_size=len(names), max_size=len(names)), min_size=0, max_size=6))
        return _table_text(names, rows, draw(st.sampled_from([",", ";", "\t"])), draw(st.booleans()))

    return build()


def _read_or_refuse(reader, path):
    """Call a reader: it returns a table of finite numbers, or raises a one-line WoundflowError."""
    try:
        result = reader(path)
    except WoundflowError as exc:
        assert str(exc) and "\n" not in str(exc).strip(), repr(exc)
        return None
    return result


@settings(
    max_examples=_TABLE_EXAMPLES,
    deadline=2000,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    derandomize=not _RANDOM,
)
@given(text=_tables(["layer", "time", "velocity", "radius"]))
def test_layer_table_reader(text, tmp_path):
    from woundflow.io.layers import read_layer_table

    path = tmp_path / "layers.csv"
    path.write_text(text, encoding="utf-8")
    table = _read_or_refuse(read_layer_table, path)
    if table is not None:
        values = table[[c for c in ("layer", "time", "velocity", "radius") if c in table.columns]].to_numpy(float)
        assert np.all(np.isfinite(values)) and np.all(np.abs(values) <= 1e9)


@settings(
    max_examples=_TABLE_EXAMPLES,
    deadline=2000,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    derandomize=not _RANDOM,
)
@given(text=_tables(["track_id", "t", "x", "y"]))
def test_track_reader(text, tmp_path):
    from woundflow.experiments.tracks import read_tracks, validate_tracks

    path = tmp_path / "tracks.csv"
    path.write_text(text, encoding="utf-8")
    table = _read_or_refuse(lambda p: validate_tracks(read_tracks(p, "csv")), path)
    if table is not None:
        assert np.all(np.isfinite(table[["t", "x", "y"]].to_numpy(float)))


@settings(
    max_examples=_TABLE_EXAMPLES,
    deadline=2000,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    derandomize=not _RANDOM,
)
@given(text=_tables(["time", "x", "y", "u", "v"]))
def test_piv_reader(text, tmp_path):
    from woundflow.experiments.piv import read_piv

    path = tmp_path / "piv.csv"
    path.write_text(text, encoding="utf-8")
    ds = _read_or_refuse(lambda p: read_piv(p, "csv"), path)
    if ds is not None:
        for name in ds.data_vars:
            values = ds[name].values
            assert np.all(np.abs(values[np.isfinite(values)]) <= 1e9)
        assert np.all(np.isfinite(ds["x"].values)) and np.all(np.isfinite(ds["y"].values))


@settings(
    max_examples=_TABLE_EXAMPLES,
    deadline=2000,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    derandomize=not _RANDOM,
)
@given(text=_tables(["gamma", "beta", "eta"]))
def test_points_reader(text, tmp_path):
    import woundflow as wf
    from woundflow.io.files import read_csv_file
    from woundflow.sweeps.grid import check_points_table, full_points

    path = tmp_path / "points.csv"
    path.write_text(text, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # duplicate rows warn: an allowed answer
        points = _read_or_refuse(
            lambda p: full_points(wf.preset("reference"), check_points_table(read_csv_file(p))), path
        )
    if points is not None:
        assert all(math.isfinite(v) for point in points for v in point.values())
