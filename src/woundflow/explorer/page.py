"""The explorer's page: Bokeh widgets and plots bound to :func:`woundflow.explorer.model.compute`.

Two results per parameter change:

1. **Live redraw.** Every widget change schedules one redraw after :data:`DEBOUNCE_MS` on the
   fixed interactive mesh (:data:`~woundflow.explorer.model.INTERACTIVE_CELLS` cells);
   changes arriving in the meantime join that redraw (it reads the widgets when it runs), so a
   dragged slider redraws continuously at most every :data:`DEBOUNCE_MS` plus one simulation.
2. **Controlled run.** Once the widgets have rested for :data:`SETTLE_MS` after a live
   redraw, the run at the solver's default (the mesh controlled to ``space_tol``, as
   ``woundflow simulate`` and ``woundflow fit`` run) is computed in a forked process
   (:mod:`woundflow.explorer.worker`) and replaces the live one. A newer change kills that
   process at once, so a press made while it computes redraws as fast as any other (it
   neither waits for it nor shares the server's interpreter with it); its result is never
   drawn. Where processes cannot be forked (or with ``controlled_in="thread"``) it runs in a
   worker thread instead, which a newer change stops at its next progress report
   (:class:`~woundflow.explorer.model.Superseded`).

The status says which of the two is shown (``interactive resolution 48 cells`` or
``converged within space_tol = ...``). A failed run leaves the last good curves in place and
shows its message in the page.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from woundflow.errors import DataFileError, ParameterError
from woundflow.explorer import model, view2d
from woundflow.explorer import worker as _worker
from woundflow.explorer.model import SLIDERS, ExplorerRun, SliderSpec

__all__ = ["ExplorerPage", "View2D", "DEBOUNCE_MS", "SETTLE_MS", "TITLE", "FREEZE_ABOVE", "freeze_heap", "one_message"]

#: Delay between a widget change and the live redraw it triggers (ms). Changes made together
#: (a reset moves every slider in one callback) and those arriving while a redraw computes
#: (the event loop is busy) join one redraw whatever its length; it was 60 ms until 17 Dec 2026,
#: 30 ms of every press's latency (benchmarks/bench_explorer.py).
DEBOUNCE_MS = 30
#: Rest after a live redraw before the controlled run starts (ms).
SETTLE_MS = 250
#: Objects in the garbage collector's oldest generation above which a served page at rest
#: freezes the heap (:func:`freeze_heap`): a full collection walks every one of them (0.7 to
#: 1 s for the server's ~300 000 at load 14, inside whichever redraw set it off).
FREEZE_ABOVE = 20_000
#: Page title and header.
TITLE = "woundflow explorer"
#: Radii of the areal-rate map's image (columns): about the width of its plot in pixels.
MAP_RADII = 240

_DOWNLOAD_JS = """
const d = source.data;
if (!d.name || d.name.length === 0) { return; }
const raw = atob(d.b64[0]);
const bytes = new Uint8Array(raw.length);
for (let i = 0; i < raw.length; i++) { bytes[i] = raw.charCodeAt(i); }
const blob = new Blob([bytes], {type: d.mime[0]});
const link = document.createElement("a");
link.href = URL.createObjectURL(blob);
link.download = d.name[0];
document.body.appendChild(link);
link.click();
link.remove();
setTimeout(() => URL.revokeObjectURL(link.href), 10000);
"""

#: The served page (a Jinja template extending Bokeh's): the controls with the status under
#: them on the left, the plots on the right, the 2D view below (see ExplorerPage._roots).
_TEMPLATE = """
{% block contents %}
{% for doc in docs %}{{ embed(doc) if doc.elementid }}{% endfor %}
{{ embed(roots.wf_header) }}
<div style="display: flex; align-items: flex-start">
  <div style="flex: none">{{ embed(roots.wf_controls) }}{{ embed(roots.wf_status) }}</div>
  <div style="flex: none">{{ embed(roots.wf_plots) }}</div>
</div>
{% for root in roots %}{% if root.name not in ("wf_header", "wf_controls", "wf_status", "wf_plots") %}
{{ embed(root) }}
{% endif %}{% endfor %}
{% endblock %}
"""

_LAYER_PALETTE = (
    "#00204c",
    "#0c336f",
    "#3a476c",
    "#575c6d",
    "#6f706f",
    "#878477",
    "#a19a78",
    "#bdb070",
    "#d9c764",
    "#f6df4f",
)


def _diverging_palette(n: int = 256) -> list[str]:
    """Blue (constriction, < 0) to white to red (expansion, > 0), as matplotlib's RdBu_r."""
    import matplotlib
    from matplotlib.colors import to_hex

    return [to_hex(c) for c in matplotlib.colormaps["RdBu_r"](np.linspace(0.0, 1.0, n))]


def _rgba_table(palette) -> np.ndarray:
    """The palette as RGBA bytes, shape (len + 1, 4); the last row, transparent, is for NaN."""
    from matplotlib.colors import to_rgba_array

    table = np.zeros((len(palette) + 1, 4), dtype=np.uint8)
    table[:-1] = np.round(255 * to_rgba_array(list(palette))).astype(np.uint8)
    return table


def _rgba_image(values: np.ndarray, limit: float, table: np.ndarray) -> np.ndarray:
    """``values`` coloured as a ``LinearColorMapper`` from -limit to limit colours them (BokehJS).

    The bins are BokehJS's: n equal bins over [low, high], values below and above in the end
    colours; NaN is transparent. Returns what ``image_rgba`` draws: uint32, one RGBA pixel each.
    """
    n = table.shape[0] - 1
    finite = np.isfinite(values)
    scaled = np.where(finite, (values + limit) * (n / (2.0 * limit)), 0.0)
    index = np.clip(np.floor(scaled), 0, n - 1).astype(np.intp)
    index[~finite] = n
    return np.ascontiguousarray(table[index]).view(np.uint32)[..., 0]


def _grid_band_css(spec: SliderSpec) -> str:
    """CSS shading the part of a slider's track that the paper's grid covers."""
    if spec.grid is None:
        return ""
    span = spec.end - spec.start
    lo = 100.0 * (spec.grid[0] - spec.start) / span
    hi = 100.0 * (spec.grid[1] - spec.start) / span
    return (
        ".noUi-target { background: linear-gradient(to right, #e8e8e8 0%, #e8e8e8 "
        f"{lo:.2f}%, #9ecae1 {lo:.2f}%, #9ecae1 {hi:.2f}%, #e8e8e8 {hi:.2f}%, #e8e8e8 100%); }}"
    )


def _number_format(step: float) -> str:
    """Numbro format showing as many decimals as the slider step has."""
    decimals = max(0, -int(math.floor(math.log10(step) + 1e-9)))
    return "0." + "0" * decimals if decimals else "0"


def _slider_title(spec: SliderSpec) -> str:
    grid = f"; paper grid {spec.grid[0]:g}–{spec.grid[1]:g} (blue)" if spec.grid else ""
    return f"{spec.label} ({spec.unit}{grid})"


def _hours(value: float, t_end: float, css_class: str) -> str:
    if math.isfinite(value):
        return f"<span class='{css_class}'>{value:.2f}</span> h"
    return f"<span class='{css_class}'>not reached</span> by {t_end:g} h"


@contextmanager
def one_message(doc) -> Iterator[None]:
    """Send the Document changes made inside the block to the browser as one Bokeh message.

    A Bokeh server session sends every property change as its own ``PATCH-DOC`` message
    (three websocket frames, plus two per binary array), and BokehJS applies each message in
    its own task, so that a plot may paint between two of them. A ``PATCH-DOC`` message
    carries a list of changes: inside the block the session's sending is held back, and at its
    end the changes go to every connection together, in their order, as one message that
    BokehJS applies in one task and paints in one frame. Everything else a change does in
    Python (``on_change`` callbacks, other listeners of the Document) happens as usual. Where
    the Document has no server session (a bare Document, a notebook) or the session is not
    inside a locked callback, the changes go one by one as usual.

    Args:
        doc: The page's Bokeh Document.
    """
    context = getattr(doc, "session_context", None)
    session: Any = getattr(context, "session", None)
    # What ServerSession._document_patched uses (Bokeh 3.x); without it, send as Bokeh does.
    if (
        session is None
        or getattr(session, "_pending_writes", None) is None
        or not hasattr(session, "_subscribed_connections")
        or "_document_patched" in vars(session)  # a block inside a block: the outer one sends
    ):
        yield
        return
    held: list[Any] = []
    send_now = session._document_patched  # the bound method, as Bokeh has it

    def hold(event) -> None:
        if getattr(event, "setter", None) is session:  # a browser's own change (not made here)
            send_now(event)
        else:
            held.append(event)

    session._document_patched = hold  # the Document dispatches to this attribute
    try:
        yield
    finally:
        del session._document_patched
        if held:
            for connection in list(session._subscribed_connections):
                message = connection.protocol.create("PATCH-DOC", held)
                session._pending_writes.append(connection._socket.send_message(message))


def freeze_heap(above: int = 0) -> bool:
    """Collect the process's garbage, then put every surviving object out of the collector's way.

    Python's full collection walks every object the collector tracks: in the explorer's server
    (Bokeh, tornado, numba's compiled kernels, xarray, the pages) about 300 000, 0.7 to 1 s at
    load 14, and it runs whenever allocations set it off, i.e. mostly inside a live redraw.
    ``gc.freeze()`` moves the long-lived objects into a generation that no collection walks
    (they are still freed by reference counting), so later collections walk only what was made
    since. Done once when a server starts (:meth:`woundflow.explorer.Explorer.server`) and
    again when a page is at rest and the collector's oldest generation has grown past ``above``
    objects (the kernels compiled by the first runs, new pages). The cost: should objects
    frozen here later become unreachable reference cycles, no collection frees them (reference
    counting still frees the rest); the heap is frozen again only once it has grown by ``above``.

    Returns:
        True when it collected and froze; False when the oldest generation held ``above``
        objects or fewer.
    """
    import gc

    if above > 0 and len(gc.get_objects(generation=2)) <= above:
        return False
    gc.collect()
    gc.freeze()
    return True


class ExplorerPage:
    """One browser session's page (built on a Bokeh Document).

    Args:
        doc: The Bokeh Document of the session.
        preset_name: Preset the sliders start from (and reset to).
        observations: Layer data shown over the model layers, or None.
        overrides: Parameter values replacing the preset's at start (e.g. from the URL).
        t_end: Final time (h).
        settle_ms: Rest before the controlled run replaces a live redraw (ms).
        threaded: Compute the controlled run in the background (a served page); False
            computes it on the event loop when its timeout fires.
        controlled_in: Where a background controlled run computes: ``"process"`` (a fork of
            :func:`woundflow.explorer.worker.shared`'s zygote, killed by a newer change; a
            thread where forking is not available) or ``"thread"``.
        freeze_heap: Once a controlled run is drawn (the page at rest), collect the process's
            garbage and freeze what survives (:func:`freeze_heap`) when the collector's oldest
            generation has grown past :data:`FREEZE_ABOVE` objects. A served page (``woundflow
            explore``, :meth:`~woundflow.explorer.Explorer.server`) does; a notebook's does not
            (it would freeze the kernel's other objects too).
    """

    def __init__(
        self,
        doc,
        preset_name: str = "control-fiber",
        observations=None,
        overrides: dict[str, Any] | None = None,
        t_end: float = model.DEFAULT_T_END,
        settle_ms: float = SETTLE_MS,
        threaded: bool = True,
        controlled_in: str = "process",
        freeze_heap: bool = False,
    ) -> None:
        self.doc = doc
        self.preset_name = preset_name
        self.observations = observations
        self.pending = None
        self._drawn_observations: Any = False  # what data_source holds (False: nothing yet)
        self.settle_ms = float(settle_ms)
        self.threaded = threaded
        if controlled_in not in ("process", "thread"):
            raise ParameterError(f"controlled_in must be 'process' or 'thread', got {controlled_in!r}")
        self.controlled_in = controlled_in
        self.freeze_heap = freeze_heap
        #: The forked controlled run under way (its zygote and job number), or None.
        self._job: tuple[_worker.ControlledRuns, int] | None = None
        #: Counts parameter changes; a controlled run computed for an older count is dropped.
        self.generation = 0
        self.settling = None
        self.last: ExplorerRun | None = None
        self.run: ExplorerRun | None = None
        self._build_widgets(model.initial_values(preset_name, overrides), t_end)
        self._build_plots()
        self.view2d = View2D(self) if view2d.AVAILABLE else None
        doc.title = TITLE
        for root in self._roots():
            doc.add_root(root)
        doc.add_root(self.download_source)  # no plot shows it, yet the browser must have it
        doc.template = _TEMPLATE
        if threaded and controlled_in == "process":
            _worker.shared()  # the zygote warms up (seconds, once per server) while the page draws
            doc.on_session_destroyed(lambda session_context: self._cancel_job())  # a closed tab's run stops
        self.redraw()

    # ------------------------------------------------------------------ widgets
    def _build_widgets(self, values: dict[str, Any], t_end: float) -> None:
        from bokeh.models import (
            Button,
            ColumnDataSource,
            CustomJS,
            Div,
            FileInput,
            InlineStyleSheet,
            Select,
            Slider,
            Spinner,
        )

        self.header = Div(
            text=f"<h1 class='wf-title' style='margin:0'>{TITLE}</h1><div>fluidized "
            "growth-elasticity model of gap closure: move a slider and the gap closes again</div>"
        )
        self.preset = Select(title="preset", value=self.preset_name, options=list(model.PRESET_NAMES), name="preset")
        self.sliders: dict[str, Slider] = {}
        for spec in SLIDERS:
            slider = Slider(
                start=spec.start,
                end=spec.end,
                step=spec.step,
                value=float(values[spec.name]),
                title=_slider_title(spec),
                name=spec.name,
                format=_number_format(spec.step),
                css_classes=[f"wf-slider-{spec.name}"],
                width=330,
                stylesheets=[InlineStyleSheet(css=_grid_band_css(spec))],
            )
            slider.on_change("value", self._changed)
            self.sliders[spec.name] = slider
        self.choices: dict[str, Select] = {}
        for name, options in model.CHOICES.items():
            select = Select(
                title=name.replace("_", " "), value=str(values[name]), options=list(options), name=name, width=160
            )
            select.on_change("value", self._changed)
            self.choices[name] = select
        self.fixed = {k: v for k, v in values.items() if k not in self.sliders and k not in self.choices}
        self.t_end = Spinner(
            title="t_end (h)", low=1.0, high=500.0, step=1.0, value=float(t_end), width=120, name="t_end"
        )
        self.t_end.on_change("value", self._changed)
        self.time = Slider(
            start=0.0, end=1.0, step=model.DT_OUTPUT, value=0.0, title="sub-flows at time (h)", name="time", width=330
        )
        self.time.on_change("value", lambda attr, old, new: self._draw_subflows())
        self.preset.on_change("value", lambda attr, old, new: self.reset())
        self.reset_button = Button(label="reset to preset", name="reset", width=160)
        self.reset_button.on_click(self.reset)
        self.upload = FileInput(accept=".csv", name="upload", title="layer data (CSV)")
        self.upload.on_change("value", self._uploaded)
        self.status = Div(text="", css_classes=["wf-status"], width=360)
        self.message = Div(text="", css_classes=["wf-message"], width=360)
        self.download_source = ColumnDataSource(data=dict(name=[], mime=[], b64=[], nonce=[]))
        self.download_source.js_on_change("data", CustomJS(args=dict(source=self.download_source), code=_DOWNLOAD_JS))
        self.downloads = {}
        for kind, label in (("toml", "params TOML"), ("png", "figure PNG"), ("nc", "run NetCDF")):
            button = Button(label=label, name=f"download-{kind}", width=105)
            button.on_click(lambda event, kind=kind: self.download(kind))
            self.downloads[kind] = button

    # ------------------------------------------------------------------ plots
    def _build_plots(self) -> None:
        from bokeh.models import ColorBar, ColumnDataSource, Label, LinearColorMapper, Span
        from bokeh.plotting import figure

        size = dict(width=470, height=300, tools="pan,wheel_zoom,box_zoom,reset,save")
        self.r_source = ColumnDataSource(data=dict(time=[], R=[]))
        self.fig_r = figure(title="gap radius R(t)", x_axis_label="time (h)", y_axis_label="R (μm)", **size)
        self.fig_r.line("time", "R", source=self.r_source, line_width=2, color="black")
        self.closure_span = Span(dimension="height", line_color="firebrick", line_width=2, visible=False)
        self.onset_span = Span(
            dimension="height", line_color="darkorange", line_dash="dashed", line_width=2, visible=False
        )
        self.closure_label = Label(
            x=0,
            y=200,
            x_units="data",
            y_units="screen",
            text="",
            text_font_size="10pt",
            text_color="firebrick",
            text_align="right",
        )
        self.onset_label = Label(
            x=0, y=10, x_units="data", y_units="screen", text="", text_font_size="10pt", text_color="darkorange"
        )
        #: Which result the plots show (run.resolution); the status line says it too.
        self.resolution_label = Label(
            x=330,  # screen units from the frame's lower left: under the closure label
            y=180,
            x_units="screen",
            y_units="screen",
            text="",
            text_font_size="9pt",
            text_color="#444",
            text_align="right",
            name="resolution",
        )
        for item in (self.closure_span, self.onset_span, self.closure_label, self.onset_label, self.resolution_label):
            self.fig_r.add_layout(item)

        self.layer_source = ColumnDataSource(data=dict(xs=[], ys=[], color=[], layer=[]))
        self.data_source = ColumnDataSource(data=dict(time=[], velocity=[], color=[], layer=[]))
        self.fig_layers = figure(
            title="layer velocities (lines: model, circles: data)",
            x_axis_label="time (h)",
            y_axis_label="inward velocity (μm/h)",
            **size,
        )
        # one renderer for the ten lines: BokehJS sets up every renderer's styles on every paint
        self.fig_layers.multi_line("xs", "ys", color="color", source=self.layer_source, line_width=1.6)
        self.fig_layers.scatter("time", "velocity", color="color", source=self.data_source, size=5, fill_alpha=0.25)
        self.fig_layers.x_range.range_padding = 0.02

        self.map_source = ColumnDataSource(data=dict(image=[], x=[], y=[], dw=[], dh=[]))
        #: The map's colours: coloured here (_rgba_image), so that BokehJS only copies the
        #: pixels; the mapper gives the colour bar its range.
        self.mapper = LinearColorMapper(palette=_diverging_palette(), low=-0.05, high=0.05)
        self._map_colours = _rgba_table(self.mapper.palette)
        self.fig_map = figure(
            title="areal rate dv/dr + v/r (1/h; red: expansion, blue: constriction)",
            x_axis_label="radius r (μm)",
            y_axis_label="time (h)",
            **size,
        )
        self.fig_map.image_rgba("image", x="x", y="y", dw="dw", dh="dh", source=self.map_source)
        self.fig_map.line("R", "time", source=self.r_source, color="black", line_width=1.5)
        self.fig_map.add_layout(ColorBar(color_mapper=self.mapper, width=10), "right")

        self.sub_source = ColumnDataSource(data=dict(r=[], v=[], v_g=[], v_e=[], v_D=[]))
        self.fig_sub = figure(
            title="sub-flows v = v_g + v_e + v_D (inward)",
            x_axis_label="radius r (μm)",
            y_axis_label="inward velocity (μm/h)",
            **size,
        )
        for name, color, dash in (
            ("v", "black", "solid"),
            ("v_g", "seagreen", "dashed"),
            ("v_e", "royalblue", "dotdash"),
            ("v_D", "firebrick", "dotted"),
        ):
            self.fig_sub.line(
                "r", name, source=self.sub_source, color=color, line_dash=dash, line_width=2, legend_label=name
            )
        self.fig_sub.legend.location = "top_right"

    def _roots(self) -> list:
        """The page's parts, each its own Bokeh root, placed by :data:`_TEMPLATE`.

        Separate roots because BokehJS lays out a whole root again whenever a text or widget
        in it changes: the status line, rewritten by every redraw, and the sliders, moved in
        the browser, would otherwise make it re-measure the four plots (their axes and tick
        labels) every time, which was most of the browser's share of a redraw. Without the
        template (a Jupyter notebook) the roots follow each other in this order.
        """
        from bokeh.layouts import column, gridplot, row

        controls = column(
            self.preset,
            *self.sliders.values(),
            *self.choices.values(),
            row(self.t_end, self.reset_button),
            self.time,
            self.upload,
            row(*self.downloads.values()),
            name="wf_controls",
        )
        status = column(self.status, self.message, name="wf_status")
        plots = gridplot([[self.fig_r, self.fig_layers], [self.fig_map, self.fig_sub]], toolbar_location="right")
        plots.name = "wf_plots"
        self.header.name = "wf_header"
        roots = [self.header, controls, status, plots]
        if self.view2d is not None:
            view = self.view2d.layout()
            view.name = "wf_2d"
            roots.append(view)
        return roots

    # ------------------------------------------------------------------ events
    def _changed(self, attr: str, old: Any, new: Any) -> None:
        self.generation += 1  # a controlled run under way for the old values stops
        self._cancel_job()
        if self.settling is not None:
            self.doc.remove_timeout_callback(self.settling)
            self.settling = None
        if self.pending is None:
            self.pending = self.doc.add_timeout_callback(self._fire, DEBOUNCE_MS)

    def _fire(self) -> None:
        self.pending = None
        self.redraw(interactive=True)
        self.settling = self.doc.add_timeout_callback(self._settle, self.settle_ms)

    def _settle(self) -> None:
        """Start the controlled run of the values shown (the sliders have rested)."""
        self.settling = None
        generation = self.generation
        values, t_end, observations = self.values(), self._t_end(), self.observations
        if not self.threaded:
            self._controlled(generation, model.compute(values, t_end, observations))
            return
        from functools import partial

        runs = _worker.shared() if self.controlled_in == "process" else None
        if runs is not None:
            self._cancel_job()

            def done(run: ExplorerRun | None, error: str | None) -> None:  # on the zygote's reader thread
                self.doc.add_next_tick_callback(partial(self._controlled_or_failed, generation, run, error))

            self._job = (runs, runs.submit(done, values, t_end, observations))
            return
        import threading

        def work() -> None:
            try:
                run = model.compute(values, t_end, observations, cancelled=lambda: self.generation != generation)
            except model.Superseded:
                return
            self.doc.add_next_tick_callback(partial(self._controlled, generation, run))

        threading.Thread(target=work, name="woundflow-explorer-controlled", daemon=True).start()

    def _controlled(self, generation: int, run: ExplorerRun) -> None:
        if generation == self.generation:  # else the sliders moved on while it ran
            self._show(run)
            self._at_rest()

    def _at_rest(self) -> None:
        """The converged run is drawn: tidy the server's heap now, not during a later redraw."""
        if self.freeze_heap:  # after this callback has sent the run to the browser
            self.doc.add_next_tick_callback(lambda: freeze_heap(FREEZE_ABOVE))

    def _controlled_or_failed(self, generation: int, run: ExplorerRun | None, error: str | None) -> None:
        if generation != self.generation:
            return
        self._job = None
        if run is not None:
            self._show(run)
            self._at_rest()
        else:
            self._show_message(f"the controlled run failed: {error}")

    def _cancel_job(self) -> None:
        """Kill the forked controlled run under way, if any (the parameters moved on)."""
        if self._job is not None:
            runs, job = self._job
            runs.cancel(job)
            self._job = None

    def _t_end(self) -> float:
        return float(self.t_end.value or model.DEFAULT_T_END)

    def values(self) -> dict[str, Any]:
        """The parameter values the widgets show now."""
        return {
            **self.fixed,
            # 12 digits: the float noise of arrow-key steps goes (0.03 - 2 x 0.001 = 0.028, not
            # 0.028000000000000004), any value typed in a URL stays
            **{name: round(float(s.value), 12) for name, s in self.sliders.items()},
            **{name: s.value for name, s in self.choices.items()},
        }

    def reset(self, event: Any = None) -> None:
        """Set every slider to the chosen preset's values (one redraw)."""
        values = model.initial_values(self.preset.value)
        self.fixed = {k: v for k, v in values.items() if k not in self.sliders and k not in self.choices}
        for name, slider in self.sliders.items():
            slider.value = float(values[name])
        for name, select in self.choices.items():
            select.value = str(values[name])
        self._changed("value", None, None)

    def _uploaded(self, attr: str, old: Any, new: Any) -> None:
        # The browser sends the file's contents before its name: read both on the next tick.
        self.doc.add_next_tick_callback(self._read_upload)

    def _read_upload(self) -> None:
        import base64

        from bokeh.core.property.descriptors import UnsetValueError

        try:
            name = self.upload.filename or "uploaded file"
        except UnsetValueError:
            name = "uploaded file"
        try:
            self.observations = model.read_observations(base64.b64decode(self.upload.value), name)
        except (DataFileError, ParameterError) as exc:
            self._show_message(f"{type(exc).__name__}: {exc}")
            return
        self._changed("value", None, None)

    # ------------------------------------------------------------------ drawing
    def redraw(self, interactive: bool = False) -> ExplorerRun:
        """Compute the current parameters and update every plot and text.

        Args:
            interactive: The live redraw on :data:`~woundflow.explorer.model.INTERACTIVE_CELLS`
                cells; False: the solver's default run (mesh controlled to ``space_tol``).
        """
        if interactive:  # fixed mesh, frames every LIVE_DT_OUTPUT h
            run = model.compute(
                self.values(),
                self._t_end(),
                self.observations,
                n_cells=model.INTERACTIVE_CELLS,
                dt_output=model.LIVE_DT_OUTPUT,
            )
        else:
            run = model.compute(self.values(), self._t_end(), self.observations)
        return self._show(run)

    def _show(self, run: ExplorerRun) -> ExplorerRun:
        with one_message(self.doc):  # the whole redraw reaches the browser as one message
            self.run = run
            if run.ok:
                self.last = run
                self._draw(run)
            self._draw_status(run)
            if self.view2d is not None:
                self.view2d.mark_stale(run.values)
        return run

    def _draw(self, run: ExplorerRun) -> None:
        """Move a successful run into the plots: new data in the existing sources, nothing rebuilt.

        Served, the whole redraw reaches the browser as one message (:func:`one_message`,
        from :meth:`_show`), which BokehJS applies in one go and paints in one frame. The update
        is kept to what changed and to few, compact arrays: R(t) and the ten layer lines are one
        source of float32 columns on one time column (one data change, one binary buffer per
        column), the map goes as RGBA pixels coloured here (BokehJS only copies them), the
        layer data are sent only when they change (upload), the sub-flow time slider's range
        only with ``t_end``, and the resolution shown goes into a label inside the R(t) plot,
        not into its title (a title or widget change makes BokehJS lay out its whole root
        again). Where the changes go one message each (a notebook), the plots that get several
        (R(t) and its marks, the map, its colour range and its border line) hold their
        rendering until the last is in.
        """
        ds = run.ds
        assert ds is not None  # _show draws only a run that succeeded (run.ok)
        plots = (self.fig_r, self.fig_map)  # several changes each; the other two get one source
        for plot in plots:
            plot.hold_render = True
        try:
            self._draw_data(run, ds)
        finally:
            for plot in plots:
                plot.hold_render = False

    def _draw_data(self, run: ExplorerRun, ds) -> None:
        from bokeh.core.property.validation import validate

        with validate(False):  # our own arrays of known types: no need for Bokeh to check them
            self._draw_sources(run, ds)

    def _mark_times(self, run: ExplorerRun) -> None:
        """Closure and onset lines and labels on R(t); hidden where the run has none."""
        for span, label, value, name in (
            (self.closure_span, self.closure_label, run.closure_time, "closure"),
            (self.onset_span, self.onset_label, run.onset_time, "onset"),
        ):
            span.visible = math.isfinite(value)
            span.location = value if math.isfinite(value) else 0.0
            label.x = value if math.isfinite(value) else 0.0
            label.text = f" {name} {value:.2f} h " if math.isfinite(value) else ""

    def _draw_sources(self, run: ExplorerRun, ds) -> None:
        self.resolution_label.text = run.resolution
        t = np.asarray(ds["time"].values, dtype=float)
        velocity = run.layer_velocity
        assert velocity is not None  # compute samples the layers right after the Dataset
        # float32: half the bytes, and plenty for a curve on the screen
        t32 = t.astype(np.float32)
        self.r_source.data = dict(time=t32, R=np.asarray(ds["R"].values, dtype=np.float32))
        self._mark_times(run)
        layers = range(1, velocity.shape[0] + 1)
        self.layer_source.data = dict(
            xs=[t32] * velocity.shape[0],  # one array, sent once per line (Bokeh has no sharing)
            ys=list(velocity.astype(np.float32)),
            color=[_LAYER_PALETTE[(k - 1) % 10] for k in layers],
            layer=list(layers),
        )
        obs = self.observations
        if obs is not self._drawn_observations:  # the data change only with an upload
            self._drawn_observations = obs
            if obs is None:
                self.data_source.data = dict(time=[], velocity=[], color=[], layer=[])
            else:
                self.data_source.data = dict(
                    time=obs.time,
                    velocity=obs.velocity,
                    layer=obs.layer,
                    color=[_LAYER_PALETTE[(k - 1) % 10] for k in obs.layer],
                )
        times, radii, values = model.areal_rate_map(ds, MAP_RADII)
        finite = values[np.isfinite(values)]
        limit = max(float(np.quantile(np.abs(finite), 0.98)) if finite.size else 1.0, 1e-6)
        self.mapper.update(low=-limit, high=limit)
        self.map_source.data = dict(
            image=[_rgba_image(values, limit, self._map_colours)],
            x=[0.0],
            y=[times[0]],
            dw=[radii[-1]],
            dh=[max(times[-1] - times[0], 1e-6)],
        )
        end = max(run.t_end, model.DT_OUTPUT)
        if self.time.end != end:  # the sub-flow time runs to t_end (the last frame after closure)
            first = self.time.end == 1.0 and self.time.value == 0.0
            self.time.end = end
            if first:  # start the sub-flow panel mid-run, where all three sub-flows are at work
                self.time.value = model.DT_OUTPUT * round(0.5 * float(t[-1]) / model.DT_OUTPUT)
        if self.time.value > end:
            self.time.value = end
        self._draw_subflows()

    def _draw_subflows(self) -> None:
        if self.last is None:
            return
        ds = self.last.ds
        assert ds is not None  # self.last is only ever a run that succeeded (_show)
        flows = model.subflows_at(ds, float(self.time.value))
        self.sub_source.data = {k: flows[k].astype(np.float32) for k in ("r", "v", "v_g", "v_e", "v_D")}
        self.fig_sub.title.text = f"sub-flows v = v_g + v_e + v_D (inward) at t = {flows['time']:.2f} h"

    def _draw_status(self, run: ExplorerRun) -> None:
        shown = " ".join(f"{k}={v!r}" for k, v in run.values.items() if v is not None)
        lines = [f"<b>parameters</b> <code class='wf-params'>{html.escape(shown)}</code>"]
        if run.ok:
            lines.append(f"<b>closure time</b> {_hours(run.closure_time, run.t_end, 'wf-closure')}")
            lines.append(f"<b>constriction onset</b> {_hours(run.onset_time, run.t_end, 'wf-onset')}")
        if run.fit is not None:
            lines.append(
                f"<b>paper's error E</b> <span class='wf-error'>{run.fit['error']:.6g}</span> μm/h "
                f"({len(self.observations)} data points, {run.fit['n_after_closure']:.0f} after closure)"
            )
        follows = " (the converged run follows)" if run.interactive else ""
        lines.append(
            f"<b>shown</b> <span class='wf-resolution'>{html.escape(run.resolution)}</span>{follows}; "
            f"<span class='wf-timing'>computed in {1000 * run.seconds:.0f} ms</span>"
        )
        self.status.text = "<br>".join(lines)
        self._show_message(run.message)

    def _show_message(self, message: str | None) -> None:
        if message:
            kept = (
                "<div style='color:#555'>The plots show the last parameters that ran.</div>"
                if self.last is not None
                else ""
            )
            self.message.text = (
                f"<div class='wf-failure' style='color:#a00;border:1px solid #a00;padding:4px'>"
                f"{html.escape(message)}</div>{kept}"
            )
        else:
            self.message.text = ""

    # ------------------------------------------------------------------ downloads
    def download(self, kind: str) -> None:
        """Send the current parameters (TOML), figure (PNG) or run (NetCDF) to the browser."""
        run = self.last
        if run is None:
            self._show_message("nothing to download: no simulation has succeeded yet")
            return
        if run.interactive and kind != "toml":  # the file holds the controlled run, never the live one
            controlled = model.compute(run.values, run.t_end)
            run = controlled if controlled.ok else run
        content: str | bytes
        if kind == "toml":  # the parameters shown, even when their run failed
            current = self.run if self.run is not None and self.run.params is not None else run
            assert current.params is not None  # else `run`, which succeeded, so its parameters were valid
            name, mime, content = (
                "woundflow-params.toml",
                "application/toml",
                model.params_toml(current.params, current.t_end),
            )
        elif kind == "png":
            from woundflow.explorer.figure import figure_png

            name, mime, content = (
                "woundflow-explorer.png",
                "image/png",
                figure_png(run, self.observations, float(self.time.value)),
            )
        else:
            assert run.ds is not None  # self.last, or its controlled rerun when that succeeded
            name, mime, content = "woundflow-run.nc", "application/x-netcdf", model.netcdf_bytes(run.ds)
        nonce = (self.download_source.data.get("nonce") or [0])[0] + 1
        self.download_source.data = dict(name=[name], mime=[mime], b64=[model.encode(content)], nonce=[nonce])


class View2D:
    """The page's on-demand 2D section: gap shape, resolution, a compute button, progress, the plot.

    The run goes to a thread; its progress and result come back through
    ``Document.add_next_tick_callback`` (the only safe way to change a served Document from
    another thread). Without a server (``threaded=False``) it runs in the caller.
    """

    def __init__(self, page: ExplorerPage) -> None:
        from bokeh.models import Button, ColumnDataSource, Div, LinearColorMapper, Select, Slider, TextInput
        from bokeh.plotting import figure

        self.page = page
        self.values: dict[str, Any] | None = None  # the parameters of the last 2D run
        self.done_text = ""
        self.run: view2d.Run2D | None = None
        self.busy = False
        self.gap = TextInput(
            title="2D gap shape (as simulate2d --gap)", value=view2d.DEFAULT_GAP, name="gap", width=330
        )
        self.resolution = Select(
            title="2D resolution at the border",
            value=next(iter(view2d.RESOLUTIONS)),
            options=list(view2d.RESOLUTIONS),
            name="resolution",
            width=330,
        )
        self.button = Button(label="compute 2D view", name="compute-2d", button_type="primary", width=160)
        self.button.on_click(lambda event: self.start())
        self.progress = Div(text="2D: not computed (press the button; it takes seconds to minutes)", width=330)
        self.time = Slider(start=0.0, end=1.0, step=0.5, value=0.0, title="2D time (h)", name="time-2d", width=330)
        self.time.on_change("value", lambda attr, old, new: self._draw_cells())
        self.cell_source = ColumnDataSource(data=dict(xs=[], ys=[], areal_rate=[]))
        self.border_source = ColumnDataSource(data=dict(xs=[], ys=[], time=[], color=[]))
        self.mapper = LinearColorMapper(palette=_diverging_palette(), low=-0.05, high=0.05)
        self.figure = figure(
            title="2D: areal rate div v (1/h) and the gap border at six times",
            width=560,
            height=500,
            match_aspect=True,
            x_axis_label="x (μm)",
            y_axis_label="y (μm)",
            tools="pan,wheel_zoom,box_zoom,reset,save",
        )
        colour = {"field": "areal_rate", "transform": self.mapper}
        # outlines in the fill colour: no light seams between neighbouring triangles
        self.figure.patches("xs", "ys", source=self.cell_source, fill_color=colour, line_color=colour, line_width=0.6)
        self.figure.multi_line("xs", "ys", source=self.border_source, color="color", line_width=1.5)

    def layout(self):
        from bokeh.layouts import column, row

        return row(column(self.gap, self.resolution, self.button, self.progress, self.time), self.figure)

    def start(self, threaded: bool = True) -> None:
        """Compute the 2D run for the current parameters (in a thread when served)."""
        if self.busy:
            return
        self.busy = True
        self.button.disabled = True
        values, t_end = self.page.values(), float(self.page.t_end.value or model.DEFAULT_T_END)
        self.values = values
        gap, resolution = self.gap.value.strip(), view2d.RESOLUTIONS[self.resolution.value]
        self.progress.text = f"<span class='wf-progress-2d'>2D: meshing {html.escape(gap)} ...</span>"
        if not threaded:
            self._finish(view2d.simulate_view(values, gap, t_end, resolution))
            return
        import threading
        import time
        from functools import partial

        doc = self.page.doc
        shown = [0.0]

        def report(t: float, radius: float) -> None:
            if time.monotonic() - shown[0] > 0.25:  # a few updates a second are enough to watch
                shown[0] = time.monotonic()
                doc.add_next_tick_callback(partial(self._report, t, radius, t_end))

        def work() -> None:
            result = view2d.simulate_view(values, gap, t_end, resolution, report)
            doc.add_next_tick_callback(partial(self._finish, result))

        threading.Thread(target=work, name="woundflow-explorer-2d", daemon=True).start()

    def _report(self, t: float, radius: float, t_end: float) -> None:
        self.progress.text = (
            f"<progress max='{t_end:g}' value='{t:g}'></progress> "
            f"<span class='wf-progress-2d'>2D: t = {t:.1f} of {t_end:g} h, equivalent radius "
            f"{radius:.0f} μm</span>"
        )

    def _finish(self, run: view2d.Run2D) -> None:
        self.busy = False
        self.button.disabled = False
        self.run = run
        if run.ds is None:
            assert run.message is not None  # simulate_view keeps the error's text whenever ds is None
            self.progress.text = f"<div class='wf-failure-2d' style='color:#a00'>{html.escape(run.message)}</div>"
            return
        ds = run.ds
        closure = run.closure_time
        last = (float(ds["time"].values[-1]), float(ds["equivalent_radius"].values[-1]))
        done = (
            f"closed at <span class='wf-closure-2d'>{closure:.2f}</span> h"
            if math.isfinite(closure)
            else f"not closed; equivalent radius <span class='wf-radius-2d'>{last[1]:.1f}</span> μm at {last[0]:.2f} h"
        )
        note = f"<div class='wf-failure-2d' style='color:#a00'>{html.escape(run.message)}</div>" if run.message else ""
        self.done_text = f"<span class='wf-done-2d'>2D ({html.escape(run.gap)}): {done}</span>{note}"
        self.progress.text = self.done_text
        self.mark_stale(self.page.values())
        lines = view2d.borders(ds)
        colors = _LAYER_PALETTE[:: max(1, len(_LAYER_PALETTE) // max(len(lines["time"]), 1))]
        self.border_source.data = dict(lines, color=[colors[i % len(colors)] for i in range(len(lines["time"]))])
        times = np.asarray(ds["time"].values, dtype=float)
        self.time.update(
            start=float(times[0]),
            end=float(max(times[-1], times[0] + 1e-6)),
            step=float(np.min(np.diff(times))) if times.size > 1 else 0.5,
            value=float(times[-1] / 2),
        )
        self._draw_cells()

    def mark_stale(self, values: dict[str, Any]) -> None:
        """Say so when the sliders no longer show the parameters of the 2D run."""
        if self.run is None or self.run.ds is None or self.busy:
            return
        stale = values != self.values
        self.progress.text = self.done_text + (
            "<div style='color:#555'>The parameters changed since: press the button for a new 2D run.</div>"
            if stale
            else ""
        )

    def _draw_cells(self) -> None:
        if self.run is None or self.run.ds is None:
            return
        cells = view2d.cells_at(self.run.ds, float(self.time.value))
        rate = cells["areal_rate"]
        limit = float(np.quantile(np.abs(rate[np.isfinite(rate)]), 0.98)) if np.isfinite(rate).any() else 1.0
        self.mapper.update(low=-max(limit, 1e-6), high=max(limit, 1e-6))
        self.cell_source.data = dict(xs=cells["xs"], ys=cells["ys"], areal_rate=rate)
        self.figure.title.text = f"2D: areal rate div v (1/h) at t = {cells['time']:.2f} h; gap border at six times"
