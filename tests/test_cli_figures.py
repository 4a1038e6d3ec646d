"""``woundflow figures``: the figure set of one run and of the paper, and its errors."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import woundflow as wf  # noqa: E402
from woundflow.cli import main  # noqa: E402
from woundflow.plots import paper  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def assert_index_matches_files(out):
    index = pd.read_csv(out / "index.csv")
    written = {p.name for p in out.iterdir()} - {"index.csv"}
    assert set(index["file"]) == written
    for name in index["file"]:
        assert (out / name).stat().st_size > 0
    return index


def test_figures_for_one_preset(tmp_path, capsys):
    out = tmp_path / "figs"
    code = main(["figures", "--preset", "treated-fiber", "--out", str(out), "--format", "png", "--no-progress"])
    assert code == 0
    index = assert_index_matches_files(out)
    figures = index[~index["figure"].isin(["table", "dataset"])]
    assert len(figures) == len(paper.SINGLE_RUN_FIGURES)
    assert set(figures["paper_figure"]) >= {"Fig1 c", "Fig3", "Fig3S", "Fig4 / Fig5", "Fig4S / FigS5"}
    for name in figures["file"]:
        assert name.startswith("treated-fiber-") and (out / name).read_bytes()[:8] == PNG
    layers = wf.io.layers.read_layer_table(out / "layers-treated-fiber.csv")
    assert set(layers["layer"]) == set(range(1, 11))
    decay = pd.read_csv(out / "decay-distances-treated-fiber.csv")
    assert set(decay["fraction_label"]) == {"1/2", "1/3", "1/4"}
    assert "wrote 9 figure files, 2 tables and the 1 run Dataset(s)" in capsys.readouterr().out
    # the data behind every figure load without re-simulating
    run = wf.io.load_dataset(out / "run-treated-fiber.nc")
    assert run.attrs["eta"] == 20.0 and run.attrs["Conventions"].startswith("CF-")


def test_figures_with_overrides_and_measured_data(tmp_path, monkeypatch):
    # the figures that take measured data (the whole set is drawn in the test above)
    monkeypatch.setattr(paper, "SINGLE_RUN_FIGURES", tuple(f for f in paper.SINGLE_RUN_FIGURES if f[2]))
    ds = wf.simulate(wf.preset("reference", beta=0.02), t_end=48.0)
    measured = wf.layers(ds).iloc[::4][["layer", "time", "velocity", "radius"]]
    data_path = tmp_path / "measured.csv"
    measured.to_csv(data_path, index=False)
    out = tmp_path / "figs"
    code = main(
        [
            "figures",
            "--preset",
            "reference",
            "--set",
            "beta=0.02",
            "--out",
            str(out),
            "--format",
            "pdf",
            "--data",
            str(data_path),
            "--no-progress",
        ]
    )
    assert code == 0
    index = assert_index_matches_files(out)
    stems = {name.rsplit(".", 1)[0] for name in index["file"]}
    assert "reference_beta-0.02-decay-distances" in stems  # dots in the label kept
    assert all(name.endswith((".pdf", ".csv", ".nc")) for name in index["file"])
    assert len(index[~index["figure"].isin(["table", "dataset"])]) == 3


def test_paper_set_with_a_subset_of_figures(tmp_path, monkeypatch, capsys):
    # All 11 paper runs, two of the figures (the full set is the slow test below).
    chosen = tuple(spec for spec in paper.PAPER_FIGURES if spec.name in ("Fig1c-decay-distances", "Fig7-kH"))
    monkeypatch.setattr(paper, "PAPER_FIGURES", chosen)
    data_path = tmp_path / "control.csv"
    wf.layers(wf.simulate(wf.preset("control-fiber"), t_end=48.0)).iloc[::5].to_csv(data_path, index=False)
    out = tmp_path / "paper"
    code = main(["figures", "--paper", "--out", str(out), "--format", "png", "--data", f"control={data_path}"])
    assert code == 0
    index = assert_index_matches_files(out)
    assert set(index.loc[~index["figure"].isin(["table", "dataset"]), "file"]) == {
        "Fig1c-decay-distances.png",
        "Fig7-kH.png",
    }
    assert len(index[index["figure"] == "table"]) == 2 * len(paper.PAPER_RUNS)
    assert len(index[index["figure"] == "dataset"]) == len(paper.PAPER_RUNS)
    err = capsys.readouterr().err
    assert "figures" in err and "100%" in err  # the progress bar ran to the end


@pytest.mark.parametrize(
    "args, message",
    [
        (["figures", "--out", "OUT"], "exactly one of --preset NAME or --paper"),
        (["figures", "--paper", "--preset", "reference", "--out", "OUT"], "exactly one of"),
        (["figures", "--preset", "nonsense", "--out", "OUT"], "unknown preset 'nonsense'"),
        (["figures", "--preset", "reference", "--set", "beta=-1", "--out", "OUT"], "beta"),
        (["figures", "--preset", "reference", "--format", "jpeg", "--out", "OUT"], "jpeg"),
        (["figures", "--paper", "--set", "beta=0.1", "--out", "OUT"], "--set applies to --preset only"),
        (["figures", "--paper", "--data", "mutant=x.csv", "--out", "OUT"], "CONDITION one of control, treated"),
        (["figures", "--preset", "reference", "--data", "missing.csv", "--out", "OUT"], "missing.csv: no such file"),
    ],
)
def test_bad_input_is_one_clear_error(tmp_path, capsys, args, message):
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    assert main(args + ["--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("woundflow: error:") and message in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_bad_data_file_names_file_row_and_column(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("layer,time,velocity,radius\n1,0,10,900\n2,-1,8,950\n")
    code = main(["figures", "--preset", "reference", "--out", str(tmp_path / "o"), "--data", str(bad), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err and "row 2" in err and "'time'" in err


@pytest.mark.slow
def test_full_paper_set(tmp_path):
    out = tmp_path / "paper"
    assert main(["figures", "--paper", "--out", str(out), "--no-progress"]) == 0
    index = assert_index_matches_files(out)
    figures = index[~index["figure"].isin(["table", "dataset"])]
    assert set(figures["paper_figure"]) == {spec.paper for spec in paper.PAPER_FIGURES}
    assert len(figures) == 2 * len(paper.PAPER_FIGURES)  # pdf and png
