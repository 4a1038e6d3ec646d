"""What `woundflow fit` prints: a table with standard errors and every file it wrote."""

from woundflow.cli import main


def test_fit_prints_a_table_with_standard_errors_and_lists_every_file(tmp_path, capsys):
    data = tmp_path / "data.csv"
    assert main(["synth", "--preset", "treated-fiber", "--times", "1:6:1", "--noise", "0.5", "--seed", "2",
                 "--out", str(data)]) == 0
    out = tmp_path / "fit"
    assert main(["fit", str(data), "--base", "treated-fiber", "--param", "beta=0.005:0.015:0.005",
                 "--param", "gamma=0.022:0.026:0.002", "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("parameter"))
    assert "std. error" in lines[header]
    rows = {line.split()[0]: line.split() for line in lines[header + 2: header + 4]}
    assert set(rows) == {"beta", "gamma"}
    assert all(float(rows[name][3]) > 0 for name in rows)  # a finite standard error for each
    written = next(line for line in lines if line.startswith("written: "))
    for name in ("fit.json", "grid.csv", "fit.png", "landscape.png"):
        assert str(out / name) in written and (out / name).exists()
