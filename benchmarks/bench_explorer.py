"""Redraw latency of the explorer (issue 15): server side and end to end in a browser.

Server side: the median wall time of ``ExplorerPage.redraw()`` (simulate, layers, the
paper's error when data are loaded, and every plot's data update) per preset, with and
without 130 layer observations, and of ``woundflow.simulate`` alone for comparison.

End to end: Playwright presses the right-arrow key on the beta slider of a page served by
``wf.explore`` in headless Chromium and times until the page shows the new parameters'
results (the parameters in the status text change; the status is written after every
plot's data); that includes the debounce delay (``DEBOUNCE_MS``), the
websocket round trips, the server's redraw and BokehJS's rendering. The median and the
maximum over the presses are printed.

    python benchmarks/bench_explorer.py [--repeat 15] [--presses 20] [--chromium /usr/bin/chromium]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import woundflow as wf
from woundflow.explorer import model
from woundflow.explorer.page import DEBOUNCE_MS, ExplorerPage
from woundflow.fitting import LayerObservations, synthesize


def _median_seconds(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def server_side(repeat: int, observations) -> None:
    from bokeh.document import Document

    print(f"server side, median of {repeat} (ms):")
    print(f"{'preset':<17}{'simulate':>10}{'redraw':>10}{'redraw+data':>13}")
    for name in wf.PRESETS:
        params = wf.preset(name)
        simulate = _median_seconds(
            lambda p=params: wf.simulate(p, model.DEFAULT_T_END, dt_output=model.DT_OUTPUT), repeat
        )
        bare = ExplorerPage(Document(), name)
        with_data = ExplorerPage(Document(), name, observations)
        redraw = _median_seconds(bare.redraw, repeat)
        redraw_data = _median_seconds(with_data.redraw, repeat)
        print(f"{name:<17}{1000 * simulate:>10.0f}{1000 * redraw:>10.0f}{1000 * redraw_data:>13.0f}")


def end_to_end(presses: int, chromium: str, observations_path) -> None:
    from playwright.sync_api import sync_playwright

    server = wf.explore("control-fiber", data=observations_path).start_in_background()
    latencies = []
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(server.url)
            page.locator(".wf-params").wait_for(timeout=30_000)
            handle = page.locator(".wf-slider-beta .noUi-handle")
            handle.focus()
            for i in range(presses):
                before = page.locator(".wf-params").inner_text()
                start = time.perf_counter()
                handle.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
                _wait_changed(page, before)
                latencies.append(time.perf_counter() - start)
            browser.close()
    finally:
        server.stop()
    ms = 1000 * np.array(latencies)
    print(
        f"end to end in Chromium, {presses} key presses on beta (debounce {DEBOUNCE_MS} ms included): "
        f"median {np.median(ms):.0f} ms, max {ms.max():.0f} ms"
    )


def _wait_changed(page, before: str, timeout: float = 10.0) -> None:
    """Wait until the status shows other parameters (it is rewritten after every plot's data)."""
    started = time.perf_counter()
    while page.locator(".wf-params").inner_text() == before:
        if time.perf_counter() - started > timeout:
            raise TimeoutError("the page did not redraw")
        time.sleep(0.005)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--presses", type=int, default=20)
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    import tempfile
    from pathlib import Path

    table = synthesize(wf.preset("control-fiber", beta=0.025), np.arange(0.0, 25.0, 2.0), noise=1.0, seed=5)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "layers.csv"
        table.to_csv(path, index=False)
        observations = LayerObservations.read(path)
        wf.simulate(wf.preset("reference"), 10.0)  # JIT warm-up (or cache load)
        server_side(args.repeat, observations)
        end_to_end(args.presses, args.chromium, path)


if __name__ == "__main__":
    main()
