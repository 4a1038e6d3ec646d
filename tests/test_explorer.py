"""The explorer's computations and page logic, without a browser (see test_explorer_browser.py)."""

from __future__ import annotations

import base64
import importlib.util
import json
import math
import os
import re
import signal
import tomllib

import numpy as np
import pytest

import woundflow as wf
from woundflow.cli import main
from woundflow.cli.simulate import load_config, resolve_params
from woundflow.fitting import LayerObjective, LayerObservations, synthesize
from woundflow.io.datasets import load_dataset

pytest.importorskip("bokeh", reason="the explorer needs Bokeh: pip install 'woundflow[explorer]'")

from bokeh.document import Document  # noqa: E402

from woundflow.explorer import model  # noqa: E402
from woundflow.explorer.page import ExplorerPage  # noqa: E402

#: Strong fibers without fluidity: the tissue loses ellipticity (see test_lagrangian.py).
FAILING = dict(beta=0.0, zeta=0.0, eta=80.0, k_h=0.6, gamma=0.016)


@pytest.fixture(scope="module")
def data_file(tmp_path_factory):
    truth = wf.preset("control-fiber", beta=0.025)
    path = tmp_path_factory.mktemp("explorer") / "layers.csv"
    synthesize(truth, np.arange(0.0, 25.0, 2.0), noise=1.0, seed=3).to_csv(path, index=False)
    return path


def test_toml_download_reproduces_the_run_through_simulate_config(tmp_path):
    params = wf.preset("reference", beta=0.0123, r_out=2000.0, closure_radius=30.0)
    path = tmp_path / "run.toml"
    path.write_text(model.params_toml(params, 30.0))
    config = load_config(path)
    assert resolve_params(None, config, []) == params and config["t_end"] == 30.0
    out = tmp_path / "run.nc"
    assert main(["simulate", "--config", str(path), "--out", str(out), "--no-progress"]) == 0
    assert load_dataset(out).attrs["beta"] == 0.0123


def test_areal_rate_map_interpolates_the_moving_profiles_and_blanks_the_gap():
    ds = wf.simulate(wf.preset("control-fiber"), 48.0, dt_output=2.0)
    times, radii, values = model.areal_rate_map(ds, n_r=401)
    i = times.size // 2
    r_nodes, rate = ds["r"].values[i], ds["areal_rate"].values[i]
    assert np.all(np.isnan(values[i, radii < r_nodes[0]]))
    inside = (radii >= r_nodes[0]) & (radii <= r_nodes[-1])
    assert np.all(np.isfinite(values[i, inside]))
    # Linear interpolation between nodes stays within the node values of its interval.
    j = np.searchsorted(r_nodes, radii[inside]).clip(1, r_nodes.size - 1)
    lo, hi = np.minimum(rate[j - 1], rate[j]), np.maximum(rate[j - 1], rate[j])
    assert np.all((values[i, inside] >= lo - 1e-12) & (values[i, inside] <= hi + 1e-12))


def test_subflows_add_up_to_the_inward_velocity():
    ds = wf.simulate(wf.preset("reference"), 48.0, dt_output=1.0)
    flows = model.subflows_at(ds, 10.2)
    assert flows["time"] == 10.0
    # The sub-flows are quadratures of the strain rates (woundflow.fields): measured 8.7e-5 of the
    # largest velocity apart at the default mesh, the bound of test_layers.py is 1e-3.
    total = flows["v_g"] + flows["v_e"] + flows["v_D"]
    np.testing.assert_allclose(total, flows["v"], atol=1e-3 * np.abs(flows["v"]).max())
    np.testing.assert_array_equal(flows["v"], -ds["v"].sel(time=10.0).values)


def test_the_live_layers_and_subflows_are_those_of_woundflow_layers_and_ds_sel():
    ds = wf.simulate(wf.preset("control-fiber"), 48.0, dt_output=model.LIVE_DT_OUTPUT, n_cells=48)
    table = wf.layers(ds)
    velocity = model.layer_velocities(ds)
    assert velocity.shape == (10, ds.sizes["time"])
    for layer in range(1, 11):
        np.testing.assert_array_equal(velocity[layer - 1], table.loc[table["layer"] == layer, "velocity"].to_numpy())
    times = ds["time"].values
    # every frame, between frames, exact ties (slider steps of 0.25 h between 0.5 h frames), outside
    for time in [*times, *(times[:-1] + 0.25), *(times[:-1] + 0.1), -1.0, 99.0]:
        flows = model.subflows_at(ds, float(time))
        frame = ds.sel(time=float(time), method="nearest")
        assert flows["time"] == float(frame["time"]), time
        np.testing.assert_array_equal(flows["v_D"], -frame["v_D"].values)
    # layers beyond r_out: the same message as woundflow.layers
    small = model.compute({**wf.PRESETS["control-fiber"], "r_out": 1200.0}, 48.0, n_cells=48)
    with pytest.raises(wf.ParameterError) as direct:
        wf.layers(wf.simulate(wf.preset("control-fiber", r_out=1200.0), 48.0, n_cells=48))
    assert small.message == f"ParameterError: {direct.value}"


def test_compute_keeps_failures_as_messages():
    bad = model.compute({**wf.PRESETS["reference"], "k_h": 1.5})
    assert not bad.ok and bad.message.startswith("ParameterError: k_h")
    failed = model.compute(FAILING)
    with pytest.raises(wf.SolverError) as direct:
        wf.simulate(wf.Params(**FAILING), 48.0, dt_output=model.DT_OUTPUT)
    assert not failed.ok and failed.message == f"SolverError: {direct.value}"
    assert "lost ellipticity" in failed.message


def test_error_shown_is_the_error_of_woundflow_fit(data_file, tmp_path):
    values = wf.preset("control-fiber", beta=0.027).model_dump()
    run = model.compute(values, 48.0, LayerObservations.read(data_file))
    out = tmp_path / "fit"
    code = main(
        [
            "fit",
            str(data_file),
            "--base",
            "control-fiber",
            "--param",
            "beta=0.027",
            "--no-refine",
            "--no-figures",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    fitted = json.loads((out / "fit.json").read_text())["grid_best"]
    assert fitted["params"]["beta"] == 0.027
    assert run.fit["error"] == pytest.approx(fitted["error"], rel=1e-12)


def test_page_redraws_and_downloads_without_a_browser(data_file, tmp_path):
    doc = Document()
    page = ExplorerPage(doc, "control-fiber", LayerObservations.read(data_file), {"gamma": 0.018})
    assert doc.title == "woundflow explorer"
    assert page.sliders["gamma"].value == 0.018 and page.sliders["beta"].value == 0.03
    page.sliders["beta"].value = 0.02
    run = page.redraw()
    expected = wf.simulate(wf.preset("control-fiber", beta=0.02, gamma=0.018), 48.0, dt_output=model.DT_OUTPUT)
    assert run.closure_time == expected.attrs["closure_time"]
    assert f"{expected.attrs['closure_time']:.2f}</span> h" in page.status.text
    assert len(page.layer_source.data["xs"]) == 10 and len(page.data_source.data["time"]) > 0
    assert page.closure_span.location == run.closure_time and page.onset_span.location == run.onset_time
    contents = {}
    for kind in ("toml", "png", "nc"):
        page.download(kind)
        data = page.download_source.data
        contents[kind] = (data["name"][0], base64.b64decode(data["b64"][0]))
    assert tomllib.loads(contents["toml"][1].decode())["params"]["beta"] == 0.02
    assert contents["png"][1][:8] == b"\x89PNG\r\n\x1a\n"
    nc = tmp_path / contents["nc"][0]
    nc.write_bytes(contents["nc"][1])
    assert load_dataset(nc).attrs["closure_time"] == run.closure_time

    for name, value in FAILING.items():
        page.sliders[name].value = value
    failed = page.redraw()
    assert not failed.ok and "lost ellipticity" in page.message.text
    assert len(page.r_source.data["time"]) == len(run.ds["time"])  # the last good curves stay
    page.preset.value = "treated-nofiber"  # reset to another preset
    assert page.sliders["beta"].value == 0.0 and page.sliders["gamma"].value == 0.03
    assert math.isfinite(page.redraw().closure_time) and page.message.text == ""


def test_live_redraw_on_the_interactive_mesh_then_the_controlled_run(data_file):
    observations = LayerObservations.read(data_file)
    page = ExplorerPage(Document(), "control-fiber", observations, threaded=False)
    assert page.run is not None and not page.run.interactive  # the first page shows the controlled run
    assert "converged within space_tol = 0.0025" in page.status.text
    page.sliders["beta"].value = 0.02
    page._fire()  # the debounce timeout: the live redraw
    values = page.values()
    live = wf.simulate(wf.Params(**values), 48.0, dt_output=model.LIVE_DT_OUTPUT, n_cells=model.INTERACTIVE_CELLS)
    assert page.run.interactive and page.run.closure_time == live.attrs["closure_time"]
    assert page.run.onset_time == live.attrs["onset_time"]
    assert len(page.r_source.data["time"]) == live.sizes["time"]
    assert f"interactive resolution {model.INTERACTIVE_CELLS} cells" in page.status.text
    assert f"{live.attrs['closure_time']:.2f}</span> h" in page.status.text
    fit_live = LayerObjective(observations, n_cells=model.INTERACTIVE_CELLS)(values)["error"]
    assert page.run.fit["error"] == pytest.approx(fit_live, rel=1e-12)
    # A change before the controlled run is drawn: that run is dropped, the next one shows.
    stale = model.compute(values, 48.0, observations)
    generation = page.generation
    page.sliders["beta"].value = 0.021
    page._controlled(generation, stale)
    assert page.run.interactive and page.run.values["beta"] == 0.02
    page._fire()
    page._settle()  # the rest timeout: the controlled run replaces the live one
    controlled = wf.simulate(wf.Params(**page.values()), 48.0, dt_output=model.DT_OUTPUT)
    assert not page.run.interactive and page.run.closure_time == controlled.attrs["closure_time"]
    assert f"converged within space_tol = {controlled.attrs['space_tol']:g}" in page.status.text
    assert page.run.fit["error"] == pytest.approx(LayerObjective(observations)(page.values())["error"], rel=1e-12)


def test_a_live_redraw_updates_the_plots_in_place_and_sends_only_what_changed(data_file):
    page = ExplorerPage(Document(), "control-fiber", LayerObservations.read(data_file), threaded=False)
    renderers = {id(r) for fig in (page.fig_r, page.fig_layers, page.fig_map, page.fig_sub) for r in fig.renderers}
    events = []
    page.doc.on_change(lambda event: events.append(event) if hasattr(event, "model") else None)  # model changes
    page.sliders["beta"].value = 0.02
    events.clear()
    page._fire()
    changed = [(type(e.model).__name__, getattr(e, "attr", "data")) for e in events]
    # the same renderers and sources, new data in them; the layer data (unchanged) are not resent
    after = {id(r) for fig in (page.fig_r, page.fig_layers, page.fig_map, page.fig_sub) for r in fig.renderers}
    assert after == renderers and page.data_source not in {e.model for e in events}
    assert {page.r_source, page.layer_source, page.map_source, page.sub_source} <= {e.model for e in events}
    # one change per source, of float32 arrays (binary buffers, half the bytes of float64)
    assert all(sum(e.model is s for e in events) == 1 for s in (page.r_source, page.layer_source, page.sub_source))
    for values in (*page.r_source.data.values(), *page.layer_source.data["ys"], *page.sub_source.data.values()):
        assert values.dtype == np.float32
    assert np.array_equal(page.layer_source.data["ys"][2], page.run.layer_velocity[2].astype(np.float32))
    assert np.array_equal(page.r_source.data["R"], page.run.ds["R"].values.astype(np.float32))
    # nothing that makes BokehJS lay out the plots again: no title, no slider range
    assert not [c for c in changed if c[0] in ("Title", "Slider")], changed
    assert page.resolution_label.text == f"interactive resolution {model.INTERACTIVE_CELLS} cells"
    # the plots with several changes hold their rendering from the first change to the last
    holds = [(e.model, e.new) for e in events if getattr(e, "attr", None) == "hold_render"]
    assert holds == [(page.fig_r, True), (page.fig_map, True), (page.fig_r, False), (page.fig_map, False)]
    first_data = min(i for i, e in enumerate(events) if e.model in (page.r_source, page.map_source))
    assert first_data > next(i for i, e in enumerate(events) if getattr(e, "attr", None) == "hold_render")
    last_data = max(i for i, e in enumerate(events) if e.model in (page.r_source, page.map_source, page.sub_source))
    assert last_data < next(i for i, e in enumerate(events) if getattr(e, "attr", None) == "hold_render" and not e.new)
    assert len(page.layer_source.data["xs"][0]) == page.run.ds.sizes["time"]  # frames every LIVE_DT_OUTPUT h
    assert page.run.ds.sizes["time"] == pytest.approx(page.run.closure_time / model.LIVE_DT_OUTPUT, abs=2)
    # a new data file is sent once
    page.observations = LayerObservations.read(data_file)
    events.clear()
    page._fire()
    assert page.data_source in {e.model for e in events}


def test_a_served_redraw_reaches_the_browser_as_one_message(data_file, monkeypatch):
    """Through a Bokeh ServerSession: the live redraw is one PATCH-DOC message with every change in order."""
    import asyncio
    import weakref

    from bokeh.protocol import Protocol
    from bokeh.server.connection import ServerConnection
    from bokeh.server.session import ServerSession
    from tornado.ioloop import IOLoop

    from woundflow.explorer import page as page_module

    doc = Document()
    page = ExplorerPage(doc, "control-fiber", LayerObservations.read(data_file), threaded=False)
    loop = asyncio.new_event_loop()
    session = ServerSession("test-session", doc, io_loop=loop.run_until_complete(_current_loop(IOLoop)))

    class Context:  # what the server gives a Document (doc.session_context.session)
        def __init__(self, session) -> None:
            self.session = session

    context = Context(session)
    doc._session_context = weakref.ref(context)  # as bokeh.server.contexts does
    sent: list = []

    class Socket:
        async def send_message(self, message) -> None:
            sent.append(message)

    ServerConnection(Protocol(), Socket(), None, session)  # subscribes itself; its socket records
    events: list = []
    doc.on_change(lambda event: events.append(event) if hasattr(event, "model") else None)
    browser = Document.from_json(doc.to_json())  # what the browser holds before the change

    def press(beta: float) -> None:
        page.sliders["beta"].value = beta
        page._fire()

    sent.clear()
    loop.run_until_complete(session.with_document_locked(press, 0.02))
    redraw = [m for m in sent if m.msgtype == "PATCH-DOC"]
    assert len(redraw) == 2  # the slider's own change, then the whole redraw
    assert len(redraw[1].content["events"]) == len(events) - 1 > 10
    # binary buffers, not JSON lists: the map, time and R, 10 x (time, layer velocity), 5 sub-flows
    assert len(redraw[1].buffers) == 1 + 2 + 20 + 5
    for message in redraw:
        message.apply_to_document(browser)
    for source in (page.r_source, page.sub_source, page.map_source):
        for column, values in source.data.items():
            assert np.array_equal(browser.get_model_by_id(source.id).data[column], values)
    assert browser.get_model_by_id(page.status.id).text == page.status.text
    assert browser.get_model_by_id(page.closure_span.id).location == page.closure_span.location

    # without it (Bokeh's default) the same redraw is one message per change
    monkeypatch.setattr(page_module, "one_message", lambda doc: __import__("contextlib").nullcontext())
    events.clear()
    sent.clear()
    loop.run_until_complete(session.with_document_locked(press, 0.021))
    assert len([m for m in sent if m.msgtype == "PATCH-DOC"]) == len(events) > 10
    session.destroy()
    loop.close()


async def _current_loop(io_loop_class):
    return io_loop_class.current()


def test_freeze_heap_puts_the_survivors_out_of_the_collectors_way():
    import gc

    from woundflow.explorer.page import freeze_heap

    kept = [[i] for i in range(30_000)]  # tracked containers that outlive the collections
    gc.collect()  # now in the oldest generation
    assert freeze_heap(above=len(gc.get_objects(generation=2)) + 1) is False  # not grown enough: nothing
    frozen = gc.get_freeze_count()
    try:
        assert freeze_heap(above=20_000) is True
        assert gc.get_freeze_count() >= frozen + len(kept) and len(gc.get_objects(generation=2)) == 0
    finally:
        gc.unfreeze()  # back in the oldest generation: this test process collects as before


def test_the_map_is_coloured_as_bokehjs_colours_it():
    """image_rgba pixels: LinearColorMapper's bins from -limit to limit, the end colours beyond, NaN clear."""
    from matplotlib.colors import to_rgba

    from woundflow.explorer.page import _diverging_palette, _rgba_image, _rgba_table

    palette = _diverging_palette()
    table = _rgba_table(palette)
    limit = 0.02
    values = np.array([[-1.0, -limit, -limit + 1e-9, 0.0, limit - 1e-9, limit, 1.0, np.nan]])
    pixels = _rgba_image(values, limit, table).view(np.uint8).reshape(-1, 4)
    n = len(palette)
    # BokehJS: floor((v - low) / (high - low) * n), clamped; v = high is the last colour
    expected = [palette[0], palette[0], palette[0], palette[n // 2], palette[-1], palette[-1], palette[-1]]
    for pixel, colour in zip(pixels[:-1], expected, strict=True):
        assert tuple(pixel) == tuple(round(255 * c) for c in to_rgba(colour))
    assert pixels[-1][3] == 0  # NaN (the gap) is transparent
    assert pixels.shape == (values.size, 4) and _rgba_image(values, limit, table).dtype == np.uint32


def test_the_served_page_places_each_root_and_lays_out_alone():
    page = ExplorerPage(Document(), "reference", threaded=False)
    names = [root.name for root in page.doc.roots]
    assert names[:4] == ["wf_header", "wf_controls", "wf_status", "wf_plots"]
    assert page.status in page.doc.get_model_by_name("wf_status").children
    from bokeh.embed.elements import html_page_for_render_items
    from bokeh.embed.util import standalone_docs_json_and_render_items

    docs_json, items = standalone_docs_json_and_render_items(page.doc.roots)
    template = page.doc.template
    html = html_page_for_render_items(("", ""), docs_json, items, "t", template=template)
    roots_in_html = re.findall(r'data-root-id="([^"]+)"', html)
    assert roots_in_html[:4] == [root.id for root in page.doc.roots[:4]]
    assert len(set(roots_in_html)) == len(page.doc.roots)  # every root placed once


def test_a_superseded_run_stops_at_its_next_output_interval():
    calls = []

    def cancelled():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(model.Superseded):
        model.compute(wf.PRESETS["reference"], 48.0, cancelled=cancelled)
    assert len(calls) == 4


def _poll(condition, timeout: float) -> float:
    """Seconds until ``condition()`` holds (every 10 ms); AssertionError after ``timeout``."""
    import time

    started = time.perf_counter()
    while not condition():
        if time.perf_counter() - started > timeout:
            raise AssertionError(f"not within {timeout} s")
        time.sleep(0.01)
    return time.perf_counter() - started


def _process_state(pid: int) -> str:
    """The state letter of a process in Linux's /proc (R running, T stopped, Z zombie), '-' if gone."""
    try:
        with open(f"/proc/{pid}/stat") as file:
            return file.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return "-"


def test_a_newer_change_stops_the_forked_controlled_run_at_once(monkeypatch):
    # What is drawn in the end (the forked run of the last values, equal to wf.simulate's):
    # test_explorer_browser.py::test_a_press_during_a_controlled_run_..., with a real server.
    from woundflow.explorer import worker

    if not worker.AVAILABLE or not os.path.exists("/proc/self/task"):
        pytest.skip("forked controlled runs need os.fork; the check of the children Linux's /proc")
    runs = worker.ControlledRuns(warm_up=False)  # the page's zygote, without its warm-up run
    try:
        monkeypatch.setattr(worker, "shared", lambda: runs)
        page = ExplorerPage(Document(), "reference", t_end=6.0)  # a served page's background runs
        delivered: list = []
        monkeypatch.setattr(page.doc, "add_next_tick_callback", delivered.append)
        # a run of many seconds (no growth, no closure, 3000 h), killed by the next change
        page.sliders["gamma"].value = 0.0
        monkeypatch.setattr(page, "_t_end", lambda: 3000.0)
        page._settle()
        assert page._job is not None
        _poll(lambda: len(runs.children()) == 1, 60.0)
        (child,) = runs.children()
        page.sliders["gamma"].value = 0.02  # a newer change
        assert page._job is None
        _poll(lambda: _process_state(child) in "TtZX-", 1.0)  # stopped at once (then killed)
        _poll(lambda: runs.children() == [], 5.0)  # and gone within about a second
        assert delivered == []  # nothing of the killed run reaches the page
        # the zygote itself dies (it never should): the page says so instead of waiting forever
        page._settle()
        _poll(lambda: len(runs.children()) == 1, 60.0)
        os.killpg(runs.process.pid, signal.SIGKILL)
        _poll(lambda: len(delivered) == 1, 10.0)
        delivered[0]()
        assert "the controlled-run process stopped (exit status -9)" in page.message.text
    finally:
        runs.close()
    assert runs.process.poll() is not None  # the zygote is gone with the page's server


def test_explore_command_names_a_bad_preset_and_data_file(tmp_path, capsys):
    assert main(["explore", "--preset", "nope", "--no-browser"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
    missing = tmp_path / "missing.csv"
    assert main(["explore", "--data", str(missing), "--no-browser"]) == 2
    assert "missing.csv" in capsys.readouterr().err


def test_explore_command_serves_the_page(data_file):
    """``woundflow explore --no-browser`` as a user starts it; the first request builds a session."""
    import subprocess
    import sys
    import time
    import urllib.request

    from woundflow.explorer import free_port

    port = free_port()
    process = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from woundflow.cli import main; main()",
            "explore",
            "--no-browser",
            "--port",
            str(port),
            "--data",
            str(data_file),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/?preset=reference", timeout=5) as response:
                    source = response.read().decode()
                break
            except OSError:
                assert process.poll() is None and time.monotonic() < deadline, process.stdout.read()
                time.sleep(0.2)
        assert "<title>woundflow explorer</title>" in source
        scripts = [line for line in source.splitlines() if "<script src=" in line]
        assert scripts and all('src="/static/' in line for line in scripts)
    finally:
        process.terminate()
        out, _ = process.communicate(timeout=10)
    assert f"woundflow explorer at http://127.0.0.1:{port}/" in out


@pytest.mark.skipif(
    "fiber_law" not in wf.Params.model_fields or "border_tension" not in wf.Params.model_fields,
    reason="this Params has no fiber_law / border_tension (issue 18)",
)
def test_fiber_law_and_border_tension_controls(tmp_path):
    page = ExplorerPage(Document(), "reference")
    page.choices["fiber_law"].value = "tension-only"
    page.sliders["border_tension"].value = 20.0
    run = page.redraw()
    params = wf.preset("reference", fiber_law="tension-only", border_tension=20.0)
    assert run.params == params
    expected = wf.simulate(params, 48.0, dt_output=model.DT_OUTPUT)
    np.testing.assert_array_equal(run.ds["R"].values, expected["R"].values)
    path = tmp_path / "run.toml"
    path.write_text(model.params_toml(run.params))
    assert resolve_params(None, load_config(path), []) == params
    page.reset()
    assert page.choices["fiber_law"].value == "paper" and page.sliders["border_tension"].value == 0.0


def _coarse_2d(values, t_end, gap=None):
    from woundflow.explorer import view2d

    return view2d.simulate_view(values, gap or view2d.DEFAULT_GAP, t_end, view2d.RESOLUTIONS["coarse (80 μm)"])


@pytest.mark.skipif(not importlib.util.find_spec("skfem"), reason="the 2D view needs the 2d extra")
def test_2d_view_draws_the_run_of_simulate2d():
    from woundflow.explorer import view2d

    page = ExplorerPage(Document(), "control-nofiber", overrides=None, t_end=2.0)
    page.view2d.start(threaded=False)
    run = page.view2d.run
    expected = wf.simulate2d(
        wf.preset("control-nofiber"), view2d.DEFAULT_GAP, t_end=2.0, resolution=80.0, on_breakdown="truncate"
    )
    np.testing.assert_array_equal(run.ds["equivalent_radius"].values, expected["equivalent_radius"].values)
    assert f"{expected['equivalent_radius'].values[-1]:.1f}</span> μm" in page.view2d.progress.text
    cells = view2d.cells_at(run.ds, page.view2d.time.value)
    i = int(np.abs(run.ds["time"].values - cells["time"]).argmin())
    first = run.ds["face_nodes"].values[0]
    np.testing.assert_array_equal(cells["xs"][0], run.ds["x"].values[i][first])
    assert len(page.view2d.cell_source.data["xs"]) == run.ds.sizes["cell"]
    lines = view2d.borders(run.ds)
    assert lines["time"][0] == 0.0 and lines["time"][-1] == 2.0
    assert all(x[0] == x[-1] for x in lines["xs"])  # closed curves
    page.sliders["beta"].value = 0.02
    page.redraw()
    assert "parameters changed since" in page.view2d.progress.text
    bad = _coarse_2d(wf.PRESETS["reference"], 2.0, gap="ellipse:a=-3")
    assert bad.ds is None and bad.message.startswith("ParameterError: ellipse")


@pytest.mark.slow
@pytest.mark.skipif(not importlib.util.find_spec("skfem"), reason="the 2D view needs the 2d extra")
def test_2d_breakdown_keeps_the_frames_and_says_why():
    run = _coarse_2d(wf.preset("control-fiber").model_dump(), 48.0)  # ~9 s: the border loses stability
    assert run.ds is not None and run.ds.sizes["time"] > 2
    assert run.message == f"SolverError: {run.ds.attrs['breakdown']}" and "border" in run.message


def test_jupyter_display_serves_the_page_from_the_kernel():
    # wf.explore(...) displayed in a notebook (through nbclient and a real ipykernel): Bokeh
    # embeds a script that loads the page from a server in the kernel; fetching it, as the
    # notebook's browser would, builds a page there that shows the controlled run.
    import re
    import urllib.request

    nbformat = pytest.importorskip("nbformat", reason="pip install -e '.[test]' installs nbformat")
    nbclient = pytest.importorskip("nbclient", reason="pip install -e '.[test]' installs nbclient")
    cells = [
        "import woundflow as wf\nfrom bokeh.io import output_notebook\noutput_notebook(hide_banner=True)",
        "app = wf.explore('reference')\nprint(type(app).__name__)\napp",
        "page = app.pages[-1]\nprint(len(app.pages), repr(page.run.closure_time), page.run.resolution)",
    ]
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    client = nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3")
    with client.setup_kernel():
        client.execute_cell(notebook.cells[0], 0)
        client.execute_cell(notebook.cells[1], 1)
        outputs = notebook.cells[1].outputs
        assert outputs[0]["text"] == "Explorer\n"
        html = outputs[-1]["data"]["text/html"]
        assert "application/vnd.bokehjs_exec.v0+json" in outputs[-1]["data"]
        url = re.search(r'"(http://localhost:\d+/autoload\.js[^"]*)"', html).group(1)
        with urllib.request.urlopen(url, timeout=120) as response:
            assert response.status == 200 and "Bokeh" in response.read().decode()
        client.execute_cell(notebook.cells[2], 2)
    count, closure, resolution = notebook.cells[2].outputs[0]["text"].split(" ", 2)
    expected = wf.simulate(wf.preset("reference"), 48.0, dt_output=model.DT_OUTPUT)
    assert count == "1" and float(closure) == expected.attrs["closure_time"]
    assert resolution.startswith("converged within space_tol")
