"""The explorer in a real browser: Playwright driving Debian's headless Chromium.

The server is ``wf.explore(...)`` on 127.0.0.1 and a free port. Every request the page makes must stay on that server
(the JavaScript comes from the installed Bokeh package, no CDN). Set
``WOUNDFLOW_SCREENSHOTS=DIR`` to keep the screenshots (default: the test's tmp folder).
"""

from __future__ import annotations

import gc
import os
import re
import shutil
import time
import tomllib
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import woundflow as wf
from woundflow.cli import main
from woundflow.fitting import synthesize
from woundflow.io.datasets import load_dataset

pytest.importorskip("bokeh", reason="the explorer needs Bokeh: pip install 'woundflow[explorer]'")
sync_api = pytest.importorskip("playwright.sync_api", reason="browser tests need Playwright: pip install playwright")

from woundflow.explorer import view2d  # noqa: E402
from woundflow.explorer.model import DT_OUTPUT, INTERACTIVE_CELLS, LIVE_DT_OUTPUT  # noqa: E402

CHROMIUM = os.environ.get("WOUNDFLOW_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"browser tests need Chromium at {CHROMIUM} (apt-get install -y chromium)", allow_module_level=True)

PARAMS_PATTERN = re.compile(r"(\w+)=([-+0-9.eE]+)")


@pytest.fixture(scope="module")
def data_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("browser") / "layers.csv"
    synthesize(wf.preset("control-fiber", beta=0.025), np.arange(0.0, 25.0, 2.0), noise=1.0, seed=5).to_csv(
        path, index=False
    )
    return path


@pytest.fixture(scope="module")
def server(data_file):
    """``wf.explore(data=...)`` served on 127.0.0.1 and a free port, and the page's HTML source.

    In a thread of this process rather than through ``woundflow explore`` in a subprocess:
    the same server, 5 s less start-up (imports and the compiled kernel are shared);
    test_explorer.py checks the command line's wiring.
    """
    app = wf.explore("control-fiber", data=data_file)
    running = app.start_in_background()
    with urllib.request.urlopen(running.url, timeout=30) as response:
        source = response.read().decode()
    yield running.url, source, app
    running.stop()


@pytest.fixture(scope="module")
def slow_server(data_file):
    """As ``server``, with a rest of 3 s before the controlled run replaces the live redraw."""
    app = wf.explore("control-fiber", data=data_file, settle_ms=3000)
    running = app.start_in_background()
    yield running.url, None, app
    running.stop()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        try:
            instance = playwright.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        except sync_api.Error as exc:
            pytest.skip(f"Chromium at {CHROMIUM} does not start: {exc}")
        yield instance
        instance.close()


@pytest.fixture
def page(browser, server):
    context = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    page = context.new_page()
    foreign = []
    host = server[0].rstrip("/")
    page.on(
        "request",
        lambda request: (
            None
            if request.url.startswith((host, host.replace("http", "ws"), "blob:", "data:"))
            else foreign.append(request.url)
        ),
    )
    page.foreign_requests = foreign
    yield page
    context.close()


def _screenshot(page, name: str, tmp_path: Path, full_page: bool = False) -> Path:
    folder = Path(os.environ.get("WOUNDFLOW_SCREENSHOTS", tmp_path))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)
    assert path.stat().st_size > 10_000
    return path


def _open(page, url: str) -> None:
    # a hang guard: the server builds the page (and computes its first controlled run) before it
    # answers, which took over Playwright's default 30 s once on the loaded 2-core machine
    page.goto(url, timeout=90_000)
    page.locator(".wf-params").wait_for(timeout=30_000)


def _shown_params(page) -> dict[str, float]:
    return {k: float(v) for k, v in PARAMS_PATTERN.findall(page.locator(".wf-params").inner_text())}


def _wait_for(page, condition, what: str, timeout: float = 30.0) -> float:
    """Seconds until ``condition(page)`` holds (polled every 10 ms)."""
    started = time.perf_counter()
    while time.perf_counter() - started < timeout:
        if condition(page):
            return time.perf_counter() - started
        time.sleep(0.01)
    raise AssertionError(f"no {what} after {timeout} s; status: {page.locator('.wf-status').inner_text()!r}")


def _resolution(page) -> str:
    return page.locator(".wf-resolution").inner_text() if page.locator(".wf-resolution").count() else ""


def _controlled_with(**expected: float):
    """A condition: the page shows the controlled run (not the live one) of these parameter values."""

    def condition(page) -> bool:
        shown = _shown_params(page)
        return not _resolution(page).startswith("interactive") and all(
            shown.get(k) == pytest.approx(v, abs=1e-12) for k, v in expected.items()
        )

    return condition


def _press(page, slider: str, key: str, times: int = 1) -> None:
    handle = page.locator(f".wf-slider-{slider} .noUi-handle")
    handle.focus()
    for _ in range(times):
        handle.press(key)


def test_page_is_woundflow_and_served_offline(server, page, tmp_path):
    url, source, _ = server
    scripts = re.findall(r"<script[^>]+src=\"([^\"]+)\"", source)
    assert scripts and all(s.startswith("/static/") for s in scripts), scripts
    assert "cdn." not in source
    _open(page, url)
    assert page.title() == "woundflow explorer"
    assert "woundflow" in page.locator(".wf-title").inner_text()
    assert page.locator("canvas").count() >= 4
    assert page.foreign_requests == []


def test_moving_a_slider_shows_the_live_run_then_the_closure_time_of_simulate(slow_server, page, tmp_path):
    # A rest of 3 s before the controlled run: time to read the live redraw on the interactive
    # mesh. No clock here: how fast the page redraws is benchmarks/bench_explorer.py's question;
    # this test asks what it shows (on a loaded machine the waits below just take longer).
    _open(page, slow_server[0])
    assert _resolution(page).startswith("converged within space_tol")
    _press(page, "beta", "ArrowRight", 2)
    # the two presses may fall into one debounce window or two: wait for the live redraw of both
    _wait_for(
        page,
        lambda p: _shown_params(p)["beta"] == pytest.approx(0.032, abs=1e-12) and _resolution(p).startswith("inter"),
        "live redraw of beta = 0.032",
    )
    shown = _shown_params(page)
    assert _resolution(page) == f"interactive resolution {INTERACTIVE_CELLS} cells"
    live = wf.simulate(wf.Params(**shown), 48.0, dt_output=LIVE_DT_OUTPUT, n_cells=INTERACTIVE_CELLS)
    assert page.locator(".wf-closure").inner_text() == f"{live.attrs['closure_time']:.2f}"
    assert page.locator(".wf-onset").inner_text() == f"{live.attrs['onset_time']:.2f}"
    _screenshot(page, "explorer-live", tmp_path)

    _wait_for(page, _controlled_with(beta=0.032), "controlled run")
    ds = wf.simulate(wf.Params(**_shown_params(page)), 48.0, dt_output=DT_OUTPUT)
    assert _resolution(page) == f"converged within space_tol = {ds.attrs['space_tol']:g} ({ds.attrs['n_cells']} cells)"
    assert page.locator(".wf-closure").inner_text() == f"{ds.attrs['closure_time']:.2f}"
    assert page.locator(".wf-onset").inner_text() == f"{ds.attrs['onset_time']:.2f}"
    _screenshot(page, "explorer", tmp_path)


def test_a_press_during_a_controlled_run_redraws_and_ends_with_the_controlled_run(server, page):
    # The controlled run of a change computes in a forked process (woundflow.explorer.worker); a
    # press made meanwhile kills it: it is never drawn, the press gets its live redraw, and the
    # page ends with the controlled run of the last values, equal to wf.simulate's.
    _open(page, server[0])
    session = server[2].pages[-1]
    drawn: list[tuple[float, bool]] = []
    show = session._show
    session._show = lambda run: (drawn.append((run.values["beta"], run.interactive)), show(run))[1]
    beta = _shown_params(page)["beta"]
    _press(page, "beta", "ArrowRight")
    _wait_for(page, lambda p: session._job is not None, "controlled run started")
    first = session._job
    _press(page, "beta", "ArrowRight")  # during the controlled run of beta + 0.001
    _wait_for(page, lambda p: session._job != first, "controlled run killed")
    _wait_for(page, _controlled_with(beta=round(beta + 0.002, 12)), "controlled run of the last press")
    assert (round(beta + 0.001, 12), False) not in drawn  # the killed run never reached the page
    assert (round(beta + 0.002, 12), True) in drawn  # the live redraw of the press came first
    assert drawn[-1] == (round(beta + 0.002, 12), False)
    # a served page freezes the server's heap (at start and at rest): no full collection walks it
    assert session.freeze_heap and gc.get_freeze_count() > 10_000
    ds = wf.simulate(wf.Params(**_shown_params(page)), 48.0, dt_output=DT_OUTPUT)
    assert _resolution(page) == f"converged within space_tol = {ds.attrs['space_tol']:g} ({ds.attrs['n_cells']} cells)"
    assert page.locator(".wf-closure").inner_text() == f"{ds.attrs['closure_time']:.2f}"
    assert page.locator(".wf-onset").inner_text() == f"{ds.attrs['onset_time']:.2f}"


def test_error_shown_is_woundflow_fit_error(server, page, data_file, tmp_path):
    _open(page, server[0])
    error = float(page.locator(".wf-error").inner_text())
    shown = _shown_params(page)
    fixed = [f"--set={k}={shown[k]!r}" for k in ("zeta", "eta", "k_h", "gamma", "r_out")]
    out = tmp_path / "fit"
    assert (
        main(
            [
                "fit",
                str(data_file),
                "--base",
                "control-fiber",
                f"--param=beta={shown['beta']!r}",
                *fixed,
                "--no-refine",
                "--no-figures",
                "--workers",
                "1",
                "--no-progress",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    import json

    fitted = json.loads((out / "fit.json").read_text())["grid_best"]["error"]
    assert error == pytest.approx(fitted, rel=1e-5)  # shown with 6 significant digits

    # A file uploaded in the page replaces the data; a bad one shows why.
    bad = tmp_path / "bad.csv"
    bad.write_text("layer,time\n1,0\n")
    page.locator("input[type=file]").set_input_files(str(bad))
    page.locator(".wf-failure").wait_for(timeout=10_000)
    assert "bad.csv" in page.locator(".wf-failure").inner_text()
    assert "velocity" in page.locator(".wf-failure").inner_text()


def test_failing_parameters_show_the_solver_message(server, page, tmp_path):
    # k_h 0.56 -> 0.58 with strong fibers and no fluidity: the tissue loses ellipticity.
    _open(page, server[0] + "?beta=0&zeta=0&eta=80&k_h=0.56&gamma=0.016")
    assert page.locator(".wf-failure").count() == 0
    _press(page, "k_h", "ArrowRight", 2)
    _wait_for(page, _controlled_with(k_h=0.58), "controlled run at k_h = 0.58")
    page.locator(".wf-failure").wait_for(timeout=10_000)
    message = page.locator(".wf-failure").inner_text()
    shown = _shown_params(page)
    with pytest.raises(wf.SolverError) as direct:
        wf.simulate(wf.Params(**shown), 48.0, dt_output=DT_OUTPUT)
    assert message == f"SolverError: {direct.value}"
    assert page.locator("canvas").count() >= 4  # the last good plots stay
    _screenshot(page, "explorer-failure", tmp_path)


def test_downloads(server, page, tmp_path):
    _open(page, server[0] + "?preset=reference&beta=0.02")
    closure = float(page.locator(".wf-closure").inner_text())
    files = {}
    for kind in ("toml", "nc"):  # the PNG's contents: test_explorer.py
        with page.expect_download(timeout=20_000) as info:
            page.locator(f".bk-btn:text-is('{_LABELS[kind]}')").click()
        files[kind] = tmp_path / info.value.suggested_filename
        info.value.save_as(files[kind])
    config = tomllib.loads(files["toml"].read_text())  # `simulate --config` reads it: test_explorer.py
    assert config["params"]["beta"] == 0.02 and config["params"]["eta"] == wf.PRESETS["reference"]["eta"]
    assert f"{load_dataset(files['nc']).attrs['closure_time']:.2f}" == f"{closure:.2f}"


@pytest.mark.skipif(not view2d.AVAILABLE, reason="the 2D view needs the 2d extra: pip install 'woundflow[2d]'")
def test_2d_view_on_demand_with_progress(server, page, tmp_path):
    # The page's run is the run of simulate2d: test_explorer.py. Here: it is computed on demand,
    # its progress shows, and the page shows its result.
    _open(page, server[0] + "?preset=control-nofiber&t_end=2")
    session = server[2].pages[-1]
    assert session.view2d.run is None
    page.locator(".bk-btn:text-is('compute 2D view')").click()
    page.locator(".wf-progress-2d").wait_for(timeout=10_000)  # the progress indicator
    page.locator(".wf-done-2d").wait_for(timeout=120_000)
    shown = float(page.locator(".wf-radius-2d").inner_text())
    ds = session.view2d.run.ds
    assert ds["time"].values[-1] == 2.0
    assert f"{ds['equivalent_radius'].values[-1]:.1f}" == f"{shown:.1f}"
    _screenshot(page, "explorer-2d", tmp_path, full_page=True)


_LABELS = {"toml": "params TOML", "nc": "run NetCDF"}
