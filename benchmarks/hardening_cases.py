"""Reproduce the bad-input cases of issue 16 and classify how woundflow answers each.

Every case runs in a fresh ``python -m woundflow ...`` (or ``python -c`` for the Python API)
subprocess with a time limit, and is classified:

* ``clear``: the expected refusal (exit 2 with one line on stderr that matches the case's
  pattern), or the expected warning on exit 0;
* ``fine``: a legitimate input accepted (exit 0);
* ``unclear``: refused, but not with one line that names the problem;
* ``traceback``: a Python traceback was printed;
* ``silent``: exit 0 although the input should have been refused or warned about;
* ``hang``: it ran past the case's time limit.

Usage: ``python benchmarks/hardening_cases.py [--only SUBSTRING] [--verbose]``; prints one
line per case and the count per class (issue 16's before/after table, in the developers' notes, was made with it).
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import socket
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

#: Python wrapper for API cases: a WoundflowError is one line and exit 2, anything else a traceback.
_API = (
    "import sys, woundflow as wf\n"
    "from woundflow.errors import WoundflowError\n"
    "try:\n"
    "    exec(sys.argv[1])\n"
    "except WoundflowError as exc:\n"
    "    print(f'error: {exc}', file=sys.stderr); sys.exit(2)\n"
)


class Case(NamedTuple):
    name: str
    args: list[str]  # CLI arguments, or ["-api", code]
    expect: str  # "error", "warn" or "ok"
    pattern: str = ""  # regex the one line must match (case-insensitive)
    timeout: float = 60.0
    setup: Callable[[Path], None] | None = None  # run before, in the work folder
    check: Callable[[Path], str | None] | None = None  # after exit 0: a complaint if the result is wrong


def _run(args: list[str], cwd: Path, timeout: float) -> tuple[int | None, str, str]:
    if args and args[0] == "-api":
        command = [sys.executable, "-c", _API, args[1]]
    else:
        command = [sys.executable, "-m", "woundflow", *args]
    env = dict(os.environ)
    try:
        proc = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired as exc:
        return None, (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else (exc.stdout or ""), ""
    return proc.returncode, proc.stdout, proc.stderr


def classify(case: Case, rc: int | None, out: str, err: str, work: Path) -> tuple[str, str]:
    """(class, the line shown) of one finished case."""
    if rc is None:
        return "hang", f"> {case.timeout:g} s"
    if "Traceback (most recent call last)" in err:
        return "traceback", err.strip().splitlines()[-1][:160]
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error" in ln.lower()]
    warnings_ = [ln for ln in lines if "warning" in ln.lower()]
    match = re.compile(case.pattern, re.IGNORECASE) if case.pattern else None
    if rc == 0:
        if case.expect == "warn" and any(match is None or match.search(ln) for ln in warnings_):
            return "clear", next(ln for ln in warnings_ if match is None or match.search(ln))[:160]
        complaint = case.check(work) if case.check else None
        if case.expect == "ok" and complaint is None:
            return "fine", (out.strip().splitlines() or [""])[-1][:160]
        return "silent", complaint or (out.strip().splitlines() or [""])[-1][:160]
    if rc == 2 and len(errors) == 1 and (match is None or match.search(errors[0])):
        return ("clear" if case.expect != "ok" else "unclear"), errors[0][:160]
    return "unclear", f"rc={rc}: " + " | ".join(lines[-3:])[:160]


# -- fixtures ------------------------------------------------------------------------------
def _write(name: str, text: str, encoding: str = "utf-8") -> Callable[[Path], None]:
    def setup(work: Path) -> None:
        (work / name).write_text(text, encoding=encoding)

    return setup


def _edit(source: str, name: str, edit: Callable[[str], str]) -> Callable[[Path], None]:
    def setup(work: Path) -> None:
        (work / name).write_text(edit((work / source).read_text()))

    return setup


def _layers_edit(fn: Callable[[list[str]], list[str]], name: str = "bad.csv") -> Callable[[Path], None]:
    def setup(work: Path) -> None:
        lines = (work / "layers.csv").read_text().splitlines()
        (work / name).write_text("\n".join(fn(lines)) + "\n")

    return setup


def _scale_column(lines: list[str], column: int, factor: float) -> list[str]:
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        cells[column] = repr(float(cells[column]) * factor)
        out.append(",".join(cells))
    return out


def _prepare(work: Path) -> None:
    """Data every case may use: synthetic layers, tracks and PIV of the reference preset."""
    steps = [
        ["synth", "--preset", "reference", "--times", "0:24:1", "--out", "layers.csv", "--n-cells", "32"],
        ["synth-tracks", "--preset", "reference", "--t-end", "12", "--n-cells", "300", "--out", "tracks.csv"],
        [
            "synth-piv",
            "--preset",
            "reference",
            "--t-end",
            "8",
            "--dt-output",
            "4",
            "--spacing",
            "100",
            "--out",
            "piv.csv",
        ],
        [
            "synth-piv",
            "--preset",
            "reference",
            "--t-end",
            "8",
            "--dt-output",
            "4",
            "--spacing",
            "100",
            "--format",
            "pivlab",
            "--out",
            "pivlab",
        ],
    ]
    for args in steps:
        rc, out, err = _run(args, work, 600)
        if rc != 0:
            raise SystemExit(f"preparing {args[0]} failed: {err.strip()[-400:]}")
    (work / "gamma.csv").write_text("gamma\n0.02\n0.021\n")


_FIT = ["--param", "gamma=0.018,0.02", "--no-refine", "--no-figures", "--n-cells", "16", "-j", "1", "--no-progress"]
_SWEEP = ["--param", "gamma=0.02,0.021", "--t-end", "12", "--n-cells", "16", "-j", "1", "--no-progress"]
_TRACKS = ["--center", "1700,1700", "--radius", "850", "--out", "tl.csv"]


def _tracks_x(value: str) -> Callable[[Path], None]:
    def edit(text: str) -> str:
        lines = text.splitlines()
        cells = lines[1].split(",")
        cells[3] = value
        lines[1] = ",".join(cells)
        return "\n".join(lines) + "\n"

    return _edit("tracks.csv", "bad_tracks.csv", edit)


def _piv_cell(row: int, column: int, value: str) -> Callable[[Path], None]:
    def edit(text: str) -> str:
        lines = text.splitlines()
        cells = lines[row].split(",")
        cells[column] = value
        lines[row] = ",".join(cells)
        return "\n".join(lines) + "\n"

    return _edit("piv.csv", "bad_piv.csv", edit)


def _piv_duplicate(text: str) -> str:
    lines = text.splitlines()
    cells = lines[1].split(",")
    cells[3] = "5.0"
    return "\n".join(lines[:2] + [",".join(cells)] + lines[2:]) + "\n"


def _two_steps(first: list[str]) -> Callable[[Path], None]:
    def setup(work: Path) -> None:
        rc, _, err = _run(first, work, 300)
        if rc != 0:
            raise RuntimeError(f"first run failed: {err.strip()[-300:]}")

    return setup


def _damaged_store(kind: str) -> Callable[[Path], None]:
    def setup(work: Path) -> None:
        folder = work / f"store_{kind}"
        folder.mkdir(exist_ok=True)
        if kind == "garbage":
            (folder / "results.sqlite").write_bytes(b"this is not a database\n" * 100)
        else:
            _run(["sweep", "--out", str(folder), *_SWEEP], work, 300)
            path = folder / "results.sqlite"
            with sqlite3.connect(path) as db:
                db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            data = path.read_bytes()
            path.write_bytes(data[: len(data) // 3])
            for extra in ("results.sqlite-wal", "results.sqlite-shm"):
                (folder / extra).unlink(missing_ok=True)

    return setup


_LISTENERS: list[socket.socket] = []


def _silent_listener(port_file: str) -> Callable[[Path], None]:
    """A TCP listener on 127.0.0.1 that accepts and never answers."""

    def setup(work: Path) -> None:
        server = socket.socket()
        server.bind(("127.0.0.1", 0))
        server.listen(16)
        _LISTENERS.append(server)
        held: list[socket.socket] = []

        def accept() -> None:
            while True:
                try:
                    conn, _ = server.accept()
                except OSError:
                    return
                held.append(conn)

        threading.Thread(target=accept, daemon=True).start()
        (work / port_file).write_text(str(server.getsockname()[1]))

    return setup


def _rows(path: str, minimum: int) -> Callable[[Path], str | None]:
    def check(work: Path) -> str | None:
        lines = (work / path).read_text().splitlines() if (work / path).exists() else []
        return None if len(lines) - 1 >= minimum else f"{path} has {len(lines) - 1} rows"

    return check


def _cases(work: Path) -> list[Case]:
    return [
        # -- silent wrong results
        Case(
            "simulate gamma=-0.5 (collapse)",
            ["simulate", "-p", "reference", "--set", "gamma=-0.5", "--t-end", "24", "--no-progress"],
            "error",
            r"collap|degenerate|when|t =",
        ),
        Case(
            "Params(beta=True)", ["-api", "wf.Params(beta=True, zeta=0, eta=0, k_h=0.5, gamma=0.02)"], "error", "beta"
        ),
        Case(
            "fit: outward sign",
            ["fit", "neg.csv", "--out", "f_neg", *_FIT],
            "warn",
            "sign|negative|outward",
            setup=_layers_edit(lambda ls: _scale_column(ls, 2, -1.0), "neg.csv"),
        ),
        Case(
            "fit: times in minutes",
            ["fit", "min.csv", "--out", "f_min", *_FIT],
            "warn",
            "minute|closure",
            setup=_layers_edit(lambda ls: _scale_column(ls, 1, 60.0), "min.csv"),
        ),
        Case(
            "fit: velocities in nm/h",
            ["fit", "nm.csv", "--out", "f_nm", *_FIT],
            "warn",
            "nm|unit|magnitude",
            setup=_layers_edit(lambda ls: _scale_column(ls, 2, 1000.0), "nm.csv"),
        ),
        Case(
            "tracks: x = 1e300",
            ["tracks", "bad_tracks.csv", *_TRACKS],
            "error",
            r"x|1e\+?300|magnitude",
            setup=_tracks_x("1e300"),
        ),
        Case("tracks: --window 999", ["tracks", "tracks.csv", *_TRACKS, "--window", "999"], "error", "window"),
        Case(
            "piv: u = 1e300",
            ["piv", "bad_piv.csv", "--out", "p1"],
            "error",
            r"\bu\b|1e\+?300|magnitude",
            setup=_piv_cell(1, 3, "1e300"),
        ),
        Case(
            "piv: u = fast",
            ["piv", "bad_piv.csv", "--out", "p2"],
            "error",
            "fast|number",
            setup=_piv_cell(1, 3, "fast"),
        ),
        Case(
            "piv: duplicated grid point",
            ["piv", "dup_piv.csv", "--out", "p3"],
            "error",
            "duplicate|more than once",
            setup=_edit("piv.csv", "dup_piv.csv", _piv_duplicate),
        ),
        Case(
            "piv: --frame-interval 0",
            ["piv", "pivlab/PIVlab_0001.txt", "--frame-interval", "0", "--out", "p4"],
            "error",
            "frame.interval",
        ),
        Case(
            "piv: --frame-interval -1",
            ["piv", "pivlab/PIVlab_0001.txt", "--frame-interval", "-1", "--out", "p5"],
            "error",
            "frame.interval",
        ),
        Case(
            "piv: files out of order",
            [
                "piv",
                "pivlab/PIVlab_0002.txt",
                "pivlab/PIVlab_0001.txt",
                "pivlab/PIVlab_0003.txt",
                "--frame-interval",
                "1",
                "--out",
                "p6",
            ],
            "error",
            "order|FRAME: 1",
        ),
        Case(
            "sweep --points header only",
            ["sweep", "--out", "s_empty", "--points", "empty_points.csv", "--t-end", "4", "-j", "1", "--no-progress"],
            "error",
            "no rows|empty|no points",
            setup=_write("empty_points.csv", "gamma\n"),
        ),
        Case(
            "sweep --points duplicate rows",
            [
                "sweep",
                "--out",
                "s_dup",
                "--points",
                "dup_points.csv",
                "--t-end",
                "4",
                "--n-cells",
                "16",
                "-j",
                "1",
                "--no-progress",
            ],
            "warn",
            "duplicate",
            setup=_write("dup_points.csv", "gamma\n0.02\n0.02\n"),
        ),
        Case(
            "sweep resume --set eta=30",
            ["sweep", "--out", "s_res1", *_SWEEP, "--set", "eta=30"],
            "error",
            "other|differ|eta",
            timeout=300,
            setup=_two_steps(["sweep", "--out", "s_res1", *_SWEEP]),
        ),
        Case(
            "sweep resume --base control-fiber",
            ["sweep", "--out", "s_res2", *_SWEEP, "--base", "control-fiber"],
            "error",
            "other|differ|base|beta",
            timeout=300,
            setup=_two_steps(["sweep", "--out", "s_res2", *_SWEEP]),
        ),
        Case(
            "fit resume --set gamma=0.02",
            [
                "fit",
                "layers.csv",
                "--out",
                "f_res",
                *_FIT[:-1],
                "--param",
                "beta=0.01",
                "--no-progress",
                "--set",
                "zeta=0.02",
            ],
            "error",
            "other|differ|zeta",
            timeout=300,
            setup=_two_steps(
                ["fit", "layers.csv", "--out", "f_res", *_FIT[:-1], "--param", "beta=0.01", "--no-progress"]
            ),
        ),
        # -- tracebacks
        Case(
            "simulate gamma=1e6",
            ["simulate", "-p", "reference", "--set", "gamma=1e6", "--no-progress"],
            "error",
            "gamma|step|failed",
        ),
        Case(
            "sweep gamma=1e6 reason",
            ["sweep", "--out", "s_g", "--param", "gamma=1e6", "--t-end", "4", "-j", "1", "--no-progress"],
            "error",
            "failed.*ZeroDivisionError in the solver kernel",
        ),
        Case(
            "simulate --dt-output 1e-9",
            ["simulate", "-p", "reference", "--dt-output", "1e-9", "--no-progress"],
            "error",
            "dt.output|output",
        ),
        Case(
            "simulate --t-end 1e9",
            ["simulate", "-p", "reference", "--t-end", "1e9", "--no-progress"],
            "error",
            "t.end|output",
            timeout=60,
        ),
        Case(
            "piv --dr 1e-6",
            ["piv", "piv.csv", "--center", "1700,1700", "--dr", "1e-6", "--out", "p7"],
            "error",
            r"\bdr\b|ring",
            timeout=60,
        ),
        Case(
            "fit layers beyond r_out",
            ["fit", "deep.csv", "--out", "f_deep", *_FIT],
            "error",
            "layer|r_out",
            setup=_layers_edit(
                lambda ls: [ls[0]] + [ln.replace("1,", "25,", 1) if ln.startswith("1,") else ln for ln in ls[1:]],
                "deep.csv",
            ),
        ),
        Case(
            "fit --layer-thickness 0",
            ["fit", "layers.csv", "--out", "f_t0", *_FIT, "--layer-thickness", "0"],
            "error",
            "thickness",
        ),
        Case(
            "fit --layer-thickness -50",
            ["fit", "layers.csv", "--out", "f_t1", *_FIT, "--layer-thickness", "-50"],
            "error",
            "thickness",
        ),
        # as root, chmod does not make a folder read-only: /proc refuses new folders to everyone
        Case("sweep read-only --out", ["sweep", "--out", "/proc/woundflow-sweep", *_SWEEP], "error", "woundflow-sweep"),
        Case(
            "sweep garbage results.sqlite",
            ["sweep", "--out", "store_garbage", *_SWEEP],
            "error",
            "results.sqlite",
            setup=_damaged_store("garbage"),
        ),
        Case(
            "sweep truncated results.sqlite",
            ["sweep", "--out", "store_trunc", *_SWEEP],
            "error",
            "results.sqlite",
            timeout=300,
            setup=_damaged_store("trunc"),
        ),
        Case(
            "sweep --scheduler silent TCP",
            ["sweep", "--out", "s_sched", *_SWEEP, "--scheduler", "PORT"],
            "error",
            "scheduler",
            timeout=45,
            setup=_silent_listener("port"),
        ),
        # -- unclear messages
        Case(
            "TOML t_end = long",
            ["simulate", "-c", "a.toml", "--no-progress"],
            "error",
            "t_end",
            setup=_write("a.toml", 'preset = "reference"\nt_end = "long"\n'),
        ),
        Case(
            "TOML n_cells = many",
            ["simulate", "-c", "b.toml", "--no-progress"],
            "error",
            "n_cells",
            setup=_write("b.toml", 'preset = "reference"\n[solver]\nn_cells = "many"\n'),
        ),
        Case(
            "TOML newton_iter = 0",
            ["simulate", "-c", "c.toml", "--no-progress"],
            "error",
            "newton_iter",
            setup=_write("c.toml", 'preset = "reference"\n[solver]\nnewton_iter = 0\n'),
        ),
        Case("API simulate(t_end='5')", ["-api", "wf.simulate(wf.preset('reference'), t_end='5')"], "error", "t_end"),
        Case(
            "API dt_output=None",
            ["-api", "wf.simulate(wf.preset('reference'), t_end=5, dt_output=None)"],
            "error",
            "dt_output",
        ),
        Case(
            "fit velocity 1e300",
            ["fit", "huge.csv", "--out", "f_huge", *_FIT],
            "error",
            r"velocity|1e\+?300",
            setup=_layers_edit(lambda ls: ls[:1] + ["1,0.0,1e300,875.0"] + ls[2:], "huge.csv"),
        ),
        Case(
            "fit semicolon file",
            ["fit", "semi.csv", "--out", "f_semi", *_FIT],
            "ok",
            setup=_layers_edit(lambda ls: [ln.replace(",", ";") for ln in ls], "semi.csv"),
        ),
        Case(
            "tracks UTF-8 BOM",
            ["tracks", "bom.csv", *_TRACKS],
            "ok",
            setup=lambda w: (w / "bom.csv").write_text((w / "tracks.csv").read_text(), encoding="utf-8-sig"),
            check=_rows("tl.csv", 10),
        ),
        Case(
            "tracks --center nan,1700",
            ["tracks", "tracks.csv", "--center", "nan,1700", "--radius", "850", "--out", "tl.csv"],
            "error",
            "center",
        ),
        Case(
            "tracks --max-start-delay -3",
            ["tracks", "tracks.csv", *_TRACKS, "--max-start-delay", "-3"],
            "error",
            "max.start.delay",
        ),
        Case(
            "piv empty CSV",
            ["piv", "empty.csv", "--out", "p8"],
            "error",
            "empty.csv: empty",
            setup=_write("empty.csv", ""),
        ),
        Case(
            "piv truncated PIVlab",
            ["piv", "trunc.txt", "--out", "p9"],
            "error",
            "trunc.txt",
            setup=_edit("pivlab/PIVlab_0001.txt", "trunc.txt", lambda t: "\n".join(t.splitlines()[:3]) + "\n"),
        ),
        Case(
            "piv tabs under comma header",
            ["piv", "tabs.csv", "--out", "p10"],
            "error",
            "tabs.csv.*delimiter",
            setup=_edit(
                "piv.csv",
                "tabs.csv",
                lambda t: "\n".join([t.splitlines()[0]] + [ln.replace(",", "\t") for ln in t.splitlines()[1:]]) + "\n",
            ),
        ),
        Case("piv --out is a file", ["piv", "piv.csv", "--out", "piv.csv"], "error", "piv.csv.*folder"),
        Case("sweep --max-steps 0", ["sweep", "--out", "s_ms", *_SWEEP, "--max-steps", "0"], "error", "max.steps"),
        Case(
            "sweep --n-cells 2",
            ["sweep", "--out", "s_nc", *_SWEEP[:-5], "--n-cells", "2", "-j", "1", "--no-progress"],
            "error",
            "n.cells",
        ),
        Case("sweep --tol nan", ["sweep", "--out", "s_tol", *_SWEEP, "--tol", "nan"], "error", "tol"),
        Case(
            "sweep --points non-numeric",
            ["sweep", "--out", "s_nn", "--points", "nn_points.csv", "--t-end", "4", "-j", "1", "--no-progress"],
            "error",
            "nn_points.csv.*row|row.*nn_points.csv",
            setup=_write("nn_points.csv", "gamma\n0.02\nfast\n"),
        ),
        Case("synth --seed -1", ["synth", "--preset", "reference", "--seed", "-1", "--out", "x.csv"], "error", "seed"),
        Case(
            "API validate_layer_table(dict)",
            [
                "-api",
                "from woundflow.io.layers import validate_layer_table\n"
                "validate_layer_table({'layer': [1], 'time': [0], 'velocity': [1]})",
            ],
            "ok",
        ),
        Case("API wf.layers(Params)", ["-api", "wf.layers(wf.preset('reference'))"], "error", "Dataset|simulat"),
        # -- legitimate inputs stay accepted
        Case("simulate reference (ok)", ["simulate", "-p", "reference", "--t-end", "6", "--no-progress"], "ok"),
        Case("tracks plain (ok)", ["tracks", "tracks.csv", *_TRACKS], "ok", check=_rows("tl.csv", 10)),
        Case("piv csv (ok)", ["piv", "piv.csv", "--center", "1700,1700", "--out", "p_ok"], "ok"),
        Case("fit layers (ok)", ["fit", "layers.csv", "--out", "f_ok", *_FIT], "ok"),
        Case(
            "sweep --points (ok)",
            [
                "sweep",
                "--out",
                "s_ok",
                "--points",
                "gamma.csv",
                "--t-end",
                "4",
                "--n-cells",
                "16",
                "-j",
                "1",
                "--no-progress",
            ],
            "ok",
        ),
    ]


def _lock_case(work: Path) -> tuple[str, str]:
    """Two identical sweeps started at once on one folder: count the points computed in all."""
    args = [
        "sweep",
        "--out",
        "s_lock",
        "--param",
        "gamma=0.02,0.021,0.022,0.023",
        "--t-end",
        "24",
        "-j",
        "1",
        "--no-progress",
    ]
    command = [sys.executable, "-m", "woundflow", *args]
    procs = [
        subprocess.Popen(command, cwd=work, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outputs = [p.communicate(timeout=600) for p in procs]
    computed = []
    for out, err in outputs:
        if "Traceback" in err:
            return "traceback", err.strip().splitlines()[-1]
        found = re.search(r"(\d+) computed", out)
        computed.append(int(found.group(1)) if found else 0)
    line = f"computed {computed[0]} + {computed[1]} of 4 points; exits {[p.returncode for p in procs]}"
    return ("clear" if sum(computed) == 4 else "silent"), line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="Run the cases whose name contains this.")
    parser.add_argument("--verbose", action="store_true")
    opts = parser.parse_args()
    counts: collections.Counter[str] = collections.Counter()
    with tempfile.TemporaryDirectory(prefix="woundflow-cases-") as tmp:
        work = Path(tmp)
        start = time.perf_counter()
        _prepare(work)
        print(f"prepared data in {time.perf_counter() - start:.0f} s", flush=True)
        for case in _cases(work):
            if opts.only not in case.name:
                continue
            tic = time.perf_counter()
            try:
                if case.setup:
                    case.setup(work)
                args = [f"tcp://127.0.0.1:{(work / 'port').read_text()}" if a == "PORT" else a for a in case.args]
                rc, out, err = _run(args, work, case.timeout)
                kind, line = classify(case, rc, out, err, work)
            except Exception as exc:  # noqa: BLE001 - a broken setup is reported, the rest goes on
                kind, line = "unclear", f"setup failed: {exc}"
            counts[kind] += 1
            print(f"{kind:<10} {time.perf_counter() - tic:6.1f} s  {case.name:<34} {line}", flush=True)
            if opts.verbose and kind not in ("clear", "fine"):
                print("    " + err.strip().replace("\n", "\n    ")[-1500:])
        if opts.only in "two sweeps at once (lock)":
            tic = time.perf_counter()
            kind, line = _lock_case(work)
            counts[kind] += 1
            print(f"{kind:<10} {time.perf_counter() - tic:6.1f} s  {'two sweeps at once (lock)':<34} {line}")
        for server in _LISTENERS:
            server.close()
    print(
        "counts: " + ", ".join(f"{k} {counts[k]}" for k in ("clear", "fine", "unclear", "traceback", "silent", "hang"))
    )


if __name__ == "__main__":
    main()
