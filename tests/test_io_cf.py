"""Files a user loads follow the CF conventions (checked by the CF checker, offline tables)."""

import ctypes.util
import re
import subprocess
import sys
from pathlib import Path

import matplotlib
import pytest

import woundflow as wf
from woundflow.cli import main
from woundflow.io import load_dataset, save_dataset

matplotlib.use("Agg")

TABLES = Path(__file__).parent / "data" / "cf"

cf_checker = pytest.mark.skipif(
    ctypes.util.find_library("udunits2") is None,
    reason="the CF checker needs the UDUNITS-2 library (Debian: apt-get install libudunits2-0; .ci/run installs it)",
)


def cf_check(path: Path) -> tuple[int, list[str]]:
    """(number of errors, warning lines) of the CF checker on a file."""
    pytest.importorskip("cfchecker", reason="pip install cfchecker (in the test extra)")
    code = "import sys; from cfchecker.cfchecks import main; sys.argv = ['cfchecks'] + sys.argv[1:]; main()"
    args = ["-s", TABLES / "standard-names.xml", "-a", TABLES / "area-types.xml", "-r", TABLES / "region-names.xml"]
    proc = subprocess.run(
        [sys.executable, "-c", code, *map(str, args), str(path)], capture_output=True, text=True, timeout=120
    )
    found = re.search(r"ERRORS detected: (\d+)", proc.stdout)
    assert found, proc.stdout + proc.stderr
    return int(found.group(1)), [line for line in proc.stdout.splitlines() if line.startswith("WARN:")]


@pytest.fixture(scope="module")
def run():
    return wf.simulate(wf.preset("reference"), t_end=4.0, n_cells=32)


def test_saved_simulation_has_cf_attributes(run, tmp_path):
    path = save_dataset(run, tmp_path / "run.nc", command="woundflow simulate -p reference")
    ds = load_dataset(path)
    assert ds.attrs["Conventions"].startswith("CF-")
    assert "woundflow simulate -p reference" in ds.attrs["history"] and wf.__version__ in ds.attrs["history"]
    assert ds["sigma_rr"].attrs["units"] == "1" and "/ mu" in ds["sigma_rr"].attrs["long_name"]
    # saving again appends to the history rather than replacing it
    again = load_dataset(save_dataset(ds, tmp_path / "again.nc", command="second"))
    assert again.attrs["history"].count("\n") == 1 and again.attrs["history"].endswith("second")


def test_r_is_a_coordinate_fields_plot_against(run):
    import matplotlib.pyplot as plt

    assert "r" in run.coords and "r" not in run.indexes
    fig, ax = plt.subplots()
    run.areal_rate.plot(x="r", y="time", ax=ax)
    low, high = ax.get_xlim()
    plt.close(fig)
    # the cells are drawn at the current radii (edges half a cell beyond the outermost nodes)
    assert low <= float(run.r.min()) and high >= float(run.r.max())
    assert high - low < 1.1 * float(run.r.max() - run.r.min())


@cf_checker
def test_simulation_file_passes_the_cf_checker(run, tmp_path):
    errors, warnings = cf_check(save_dataset(run, tmp_path / "run.nc"))
    assert errors == 0
    # CONVENTIONS.md names both R (gap radius) and r (radius of each point): the one warning allowed
    assert all("variable clash" in line for line in warnings), warnings


@cf_checker
def test_map_file_passes_the_cf_checker(tmp_path):
    assert (
        main(
            [
                "map",
                "--base",
                "reference",
                "--x",
                "beta=0.01,0.02",
                "--y",
                "eta=20,30",
                "--t-end",
                "4",
                "--workers",
                "1",
                "--no-progress",
                "--out",
                str(tmp_path / "m"),
            ]
        )
        == 0
    )
    path = tmp_path / "m" / "map.nc"
    ds = load_dataset(path)
    for name in ("beta", "eta"):
        assert ds[name].attrs["long_name"] and "units" in ds[name].attrs
        assert name not in ds.attrs  # a swept parameter is a coordinate, not a global value
    assert cf_check(path)[0] == 0


@cf_checker
def test_strain_rate_file_passes_the_cf_checker(tmp_path):
    sim = tmp_path / "sim.nc"
    assert main(["simulate", "-p", "reference", "--t-end", "2", "--out", str(sim), "--no-progress"]) == 0
    piv = tmp_path / "piv.csv"
    assert main(["synth-piv", str(sim), "--out", str(piv), "--noise", "0", "--spacing", "100"]) == 0
    out = tmp_path / "piv"
    assert main(["piv", str(piv), "--center", "1700,1700", "--out", str(out)]) == 0
    ds = load_dataset(out / "strain_rates.nc")
    assert {"vx", "vy"} <= set(ds.data_vars) and "v" not in ds.data_vars
    assert (ds.attrs["center_x"], ds.attrs["center_y"]) == (1700.0, 1700.0)
    assert cf_check(out / "strain_rates.nc")[0] == 0


def test_piv_with_a_bad_center_writes_nothing(tmp_path, capsys):
    sim = tmp_path / "sim.nc"
    assert main(["simulate", "-p", "reference", "--t-end", "2", "--out", str(sim), "--no-progress"]) == 0
    piv = tmp_path / "piv.csv"
    assert main(["synth-piv", str(sim), "--out", str(piv), "--noise", "0", "--spacing", "100"]) == 0
    out = tmp_path / "piv"
    assert main(["piv", str(piv), "--center", "9000,1700", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "outside" in err and "--mask" not in err
    assert not (out / "strain_rates.nc").exists()
