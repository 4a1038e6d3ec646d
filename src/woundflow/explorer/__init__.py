"""Interactive explorer in the browser: move a slider, see the gap close (``woundflow explore``).

A Bokeh server application. Bokeh rather than Panel because the page needs nothing
Panel adds on top of Bokeh (sliders, a file input, buttons and four plots are Bokeh
widgets), Bokeh is one dependency where Panel brings Bokeh plus param, pyviz_comms,
markdown and more, and the Bokeh server serves BokehJS from the installed Python package
(``/static/``), so the page works offline without any CDN.

Usage::

    import woundflow as wf
    app = wf.explore(preset="control-fiber", data="layers.csv")
    app.serve(port=5006)           # blocking; opens a browser tab
    app.show()                     # or, in Jupyter (after bokeh.io.output_notebook())

The page: sliders for beta, zeta, eta, k_H, gamma and r_out (the paper's grid ranges
shaded), a preset selector and reset, R(t) with closure and onset, the 10 layer velocities
with the data and the paper's error, the areal-rate map, the sub-flows v_g, v_e, v_D at a
chosen time, and downloads of the parameters (TOML for ``woundflow simulate --config``),
the figure (PNG) and the run (NetCDF).
"""

from __future__ import annotations

import math
import socket
import webbrowser
from collections import deque
from pathlib import Path

from woundflow.errors import ParameterError
from woundflow.explorer.model import CHOICES, initial_values
from woundflow.params import PARAMETER_NAMES, PRESETS

__all__ = ["Explorer", "BackgroundServer", "explore", "free_port"]


def free_port(address: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``address`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((address, 0))
        return int(sock.getsockname()[1])


def _url_overrides(arguments: dict[str, list[bytes]]) -> tuple[str | None, dict[str, float | str], float | None]:
    """Preset, parameter values and t_end given in the page's URL (``?preset=reference&beta=0.02&t_end=24``)."""
    preset_name = None
    t_end = None
    values: dict[str, float | str] = {}
    for key, raw in arguments.items():
        text = raw[-1].decode(errors="replace")
        if key == "preset":
            preset_name = text
        elif key in CHOICES:
            values[key] = text
        elif key == "t_end":
            t_end = _number(key, text)
        elif key in PARAMETER_NAMES:
            values[key] = _number(key, text)
    return preset_name, values, t_end


def _number(key: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(f"URL argument {key}={text!r} is not a number") from None


class Explorer:
    """The explorer application: one page per browser session.

    Args:
        preset: Preset the sliders start from.
        data: Layer CSV (CONVENTIONS.md) to overlay, or None (data can also be uploaded in
            the page).
        t_end: Final time (h).
        condition: Condition to keep when the data have several.
        settle_ms: Rest of the sliders (ms) after which the controlled run replaces the live
            redraw on the interactive mesh (:mod:`woundflow.explorer.page`).

    Raises:
        ParameterError: Unknown preset.
        DataFileError: Invalid data file.
    """

    def __init__(
        self,
        preset: str = "control-fiber",
        data: str | Path | None = None,
        t_end: float = 48.0,
        condition: str | None = None,
        settle_ms: float | None = None,
    ) -> None:
        from woundflow.fitting import LayerObservations

        if preset not in PRESETS:
            raise ParameterError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
        if not (math.isfinite(t_end) and t_end > 0):
            raise ParameterError(f"t_end must be a finite time > 0 h, got {t_end!r}")
        self.preset = preset
        self.t_end = float(t_end)
        self.settle_ms = settle_ms
        self.observations = LayerObservations.read(data, condition) if data is not None else None
        #: The most recent pages (sessions), newest last: for inspection from a notebook or a test.
        self.pages: deque = deque(maxlen=8)
        #: True once :meth:`server` made the server: its pages freeze the heap at rest.
        self.served = False

    def modify_doc(self, doc) -> None:
        """Build a page on a Bokeh Document (the Bokeh ``FunctionHandler`` entry point)."""
        from woundflow.explorer.page import SETTLE_MS, ExplorerPage

        context = getattr(doc, "session_context", None)
        request = getattr(context, "request", None)
        problem = None
        try:
            preset_name, overrides, t_end = _url_overrides(getattr(request, "arguments", None) or {})
            preset_name = preset_name or self.preset
            initial_values(preset_name, overrides)  # a bad URL gets the default page and says why
        except ParameterError as exc:
            preset_name, overrides, t_end, problem = self.preset, {}, None, f"ParameterError in the URL: {exc}"
        settle = SETTLE_MS if self.settle_ms is None else self.settle_ms
        t_end = self.t_end if t_end is None else t_end
        page = ExplorerPage(
            doc, preset_name, self.observations, overrides, t_end, settle_ms=settle, freeze_heap=self.served
        )
        if problem:
            page._show_message(problem)
        self.pages.append(page)

    @property
    def application(self):
        """The Bokeh ``Application`` (for ``bokeh.io.show`` or a Bokeh ``Server``)."""
        from bokeh.application import Application
        from bokeh.application.handlers import FunctionHandler

        return Application(FunctionHandler(self.modify_doc))

    def server(self, port: int = 5006, address: str = "127.0.0.1"):
        """A Bokeh ``Server`` for the page at ``http://address:port/`` (not started)."""
        from bokeh.server.server import Server

        from woundflow.explorer import worker
        from woundflow.explorer.page import freeze_heap

        worker.shared()  # the controlled runs' zygote warms up (seconds) while the browser opens the page
        self.served = True
        freeze_heap()  # the imports' objects: no later collection walks them (inside a redraw)
        origins = [f"{address}:{port}", f"localhost:{port}", f"127.0.0.1:{port}"]
        return Server({"/": self.application}, port=port, address=address, allow_websocket_origin=origins, num_procs=1)

    def serve(self, port: int = 5006, address: str = "127.0.0.1", open_browser: bool = True, announce=print) -> None:
        """Serve the page until interrupted (Ctrl-C); optionally open it in a browser."""
        server = self.server(port, address)
        server.start()
        url = f"http://{address}:{port}/"
        announce(f"woundflow explorer at {url} (Ctrl-C stops it)")
        if open_browser:
            server.io_loop.add_callback(webbrowser.open_new_tab, url)
        try:
            server.io_loop.start()
        except KeyboardInterrupt:
            pass
        finally:
            server.stop()

    def start_in_background(self, port: int | None = None, address: str = "127.0.0.1") -> BackgroundServer:
        """Serve the page from a daemon thread of this process (scripts, tests, benchmarks).

        Returns:
            A :class:`BackgroundServer`; its ``url`` is ready when this returns, ``stop()`` ends it.
        """
        return BackgroundServer(self, free_port(address) if port is None else port, address)

    def show(self, notebook_url: str = "localhost:8888") -> None:
        """Show the page in a Jupyter notebook (call ``bokeh.io.output_notebook()`` first)."""
        from bokeh.io import show

        show(self.application, notebook_url=notebook_url)

    def _ipython_display_(self) -> None:  # Jupyter: the object displays as the page
        self.show()


class BackgroundServer:
    """A Bokeh server of an :class:`Explorer` running on its own event loop in a daemon thread."""

    def __init__(self, explorer: Explorer, port: int, address: str = "127.0.0.1") -> None:
        import asyncio
        import threading

        self.url = f"http://{address}:{port}/"
        started = threading.Event()
        failure: list[BaseException] = []

        def run() -> None:
            asyncio.set_event_loop(asyncio.new_event_loop())
            try:
                self.server = explorer.server(port, address)
                self.server.start()
            except BaseException as exc:  # reported to the caller below
                failure.append(exc)
                started.set()
                return
            started.set()
            self.server.io_loop.start()

        self.thread = threading.Thread(target=run, name=f"woundflow-explorer-{port}", daemon=True)
        self.thread.start()
        started.wait(60)
        if failure:
            raise failure[0]

    def stop(self) -> None:
        """Stop the server and its thread."""
        loop = self.server.io_loop

        def halt() -> None:
            self.server.stop()
            loop.stop()

        loop.add_callback(halt)
        self.thread.join(10)


def explore(
    preset: str = "control-fiber",
    data: str | Path | None = None,
    t_end: float = 48.0,
    condition: str | None = None,
    settle_ms: float | None = None,
) -> Explorer:
    """The interactive explorer as an application object (see :class:`Explorer`).

    Args:
        preset: Preset the sliders start from (CONVENTIONS.md).
        data: Layer CSV to overlay, with the paper's error (`Sec.Fitting`) shown.
        t_end: Final time of the runs (h).
        condition: Condition to keep when the data have several.
        settle_ms: Rest of the sliders (ms) before the controlled run replaces the live redraw
            on :data:`~woundflow.explorer.model.INTERACTIVE_CELLS` cells (default 250).

    Returns:
        An :class:`Explorer`: ``.serve(port)`` in a script, ``.show()`` or plain display in
        Jupyter, ``.application`` for a Bokeh server of your own.
    """
    return Explorer(preset, data, t_end, condition, settle_ms)
