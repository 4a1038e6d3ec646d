"""What `woundflow fit` prints: a table with standard errors and every file it wrote."""

from woundflow.cli import main


def test_fit_prints_a_table_with_standard_errors_and_lists_every_file(tmp_path, capsys):
    data = tmp_path / "data.csv"
    assert (
        main(
            [
                "synth",
                "--preset",
                "treated-fiber",
                "--times",
                "1:6:1",
                "--noise",
                "0.5",
                "--seed",
                "2",
                "--out",
                str(data),
            ]
        )
        == 0
    )
    out = tmp_path / "fit"
    assert (
        main(
            [
                "fit",
                str(data),
                "--base",
                "treated-fiber",
                "--param",
                "beta=0.005:0.015:0.005",
                "--param",
                "gamma=0.022:0.026:0.002",
                "--workers",
                "1",
                "--no-progress",
                "--exhaustive",
                "--out",
                str(out),
            ]
        )
        == 0
    )  # --exhaustive: landscape.png needs every error
    text = capsys.readouterr().out
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("parameter"))
    assert "std. error" in lines[header]
    rows = {line.split()[0]: line.split() for line in lines[header + 2 : header + 4]}
    assert set(rows) == {"beta", "gamma"}
    assert all(float(rows[name][3]) > 0 for name in rows)  # a finite standard error for each
    written = next(line for line in lines if line.startswith("written: "))
    for name in ("fit.json", "grid.csv", "fit.png", "landscape.png"):
        assert str(out / name) in written and (out / name).exists()


def test_one_vocabulary_for_layers_with_the_old_names_kept(tmp_path):
    import pandas as pd

    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    assert (
        main(
            [
                "synth",
                "--preset",
                "reference",
                "--times",
                "1:3:1",
                "--n-layers",
                "4",
                "--layer-width",
                "40",
                "--out",
                str(new),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "synth",
                "--preset",
                "reference",
                "--times",
                "1:3:1",
                "--layers",
                "4",
                "--layer-thickness",
                "40",
                "--out",
                str(old),
            ]
        )
        == 0
    )
    pd.testing.assert_frame_equal(pd.read_csv(new), pd.read_csv(old))
    assert sorted(pd.read_csv(new)["layer"].unique()) == [1, 2, 3, 4]


def test_default_end_times_say_what_kind_of_job_they_belong_to(capsys):
    from woundflow.cli.app import RECORDING_T_END, RUN_T_END, STUDY_T_END

    assert (RUN_T_END, STUDY_T_END, RECORDING_T_END) == (48.0, 120.0, 24.0)
    for command, default in (
        ("simulate", None),
        ("figures", "48"),
        ("sweep", "120"),
        ("map", "120"),
        ("synth-tracks", "24"),
    ):
        assert main([command, "--help"]) == 0
        text = capsys.readouterr().out
        if default is not None:
            assert f"[default: {default}" in text.replace("\n", " ")
