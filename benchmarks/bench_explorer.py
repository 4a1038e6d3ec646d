"""Redraw latency of the explorer (issue 15): end to end in a browser, and the server's split.

A parameter change is drawn twice (:mod:`woundflow.explorer.page`): a live redraw on the
fixed interactive mesh (``INTERACTIVE_CELLS`` cells, frames every ``LIVE_DT_OUTPUT`` h) after
the debounce, then the run at the solver's default (mesh controlled to ``space_tol``) once the
sliders rest for ``SETTLE_MS``.

**End to end** (the issue's "a parameter change redraws within 0.5 s"): Playwright presses the
arrow keys on the beta slider of a page served by ``wf.explore`` (with 130 data points) in
headless Chromium. The page itself keeps the clock (``performance.now()``): a keydown
listener, a MutationObserver on the status line and two animation frames after it, so that
the figure is the time from the key press to the second animation frame after the status shows
the live redraw of the new parameters (the status is written after every plot's data, and
BokehJS paints in the next frame). Playwright only polls a boolean the page computes, every
50 ms, outside the measured interval (the server runs in a thread of this process: the poll
must take little of its interpreter). Includes the debounce (``DEBOUNCE_MS``), the websocket,
the server's redraw and BokehJS's update and paint. Every second press comes 290 ms after the previous
live redraw, i.e. while that change's controlled run computes (in its forked process, or in
its thread for the "thread" path: the live redraw's worst case); the others after it has been
drawn. Also: key press to the controlled
run shown, the websocket frames and bytes the browser received for a live redraw, and the
split of each change on one clock (the page's ``performance.timeOrigin + now()`` and the
server's ``time.time()``, same machine): key press to the server hearing the change, the
debounce, the live redraw callback (and its compute: simulation, layers, error E), from its
end to the status shown in the browser (the messages written, sent, parsed and applied), and
to the paint.

**Server side**, per preset, median/max over ``--repeat`` calls (ms) with the data loaded:
the live redraw with its messages serialized (as the server does within the callback) and its
split (the 48-cell simulation with frames every 0.5 h, the layer velocities
``model.layer_velocities``, the paper's error ``LayerObjective``, the page update), the
messages, websocket frames and bytes it sends, and the controlled redraw.

**Ratios against the earlier pages**, in the same process (:func:`page_classes`; ``--paths``
picks them, default ``new,before,new,before``, a path named twice is measured in two blocks
and pooled, against the load's drift): "before" is the page at :data:`BEFORE` (``git show``
of this checkout), one message per property change, the layer lines in a ``multi_line``
source of their own and the map colour-mapped by BokehJS; "thread" is that page with its
controlled run in a thread of the server (main at cf781a9, before the forked process of
:mod:`woundflow.explorer.worker`); "old" is :func:`legacy_page_class`, the page of main at
3f963dd: frames every 0.25 h for the live run too, every plot's source and the layer data
resent, the resolution written into the R(t) title and the time slider's range into the
slider, one Bokeh root for the whole page, the controlled run in a thread (``--no-legacy``
leaves it out). The server-side table compares "new" with "before" and "old".

The load average is printed before and after: quote numbers with it. On a quiet machine:

    flock /tmp/woundflow-bench.lock python benchmarks/bench_explorer.py --presses 20

(``--presses 20 --repeat 5`` by default: 40 presses per path in two blocks; 5 to 10 minutes
on the loaded 2-core machine.)
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import woundflow as wf
from woundflow.explorer import model
from woundflow.explorer import page as page_module
from woundflow.explorer.page import _LAYER_PALETTE, DEBOUNCE_MS, SETTLE_MS, ExplorerPage
from woundflow.fitting import LayerObjective, LayerObservations, synthesize


class _GCClock:
    """Total time (ms) the interpreter has spent in garbage collections since :meth:`install`."""

    total = 0.0
    _started = 0.0

    @classmethod
    def install(cls) -> None:
        import gc

        if cls._callback not in gc.callbacks:
            gc.callbacks.append(cls._callback)

    @classmethod
    def _callback(cls, phase: str, info: dict) -> None:
        if phase == "start":
            cls._started = time.perf_counter()
        else:
            cls.total += 1000 * (time.perf_counter() - cls._started)


class _Timed:
    """Records, on the epoch clock the page's ``performance.timeOrigin + now()`` also keeps (ms),
    when the server heard of each change and when each live redraw callback started and ended,
    with its compute (``run.seconds``) and the garbage collections within it (any thread's)."""

    changes: list[float]
    fires: list[tuple[float, float, float, float]]

    def _changed(self, attr, old, new) -> None:
        self.changes.append(1000 * time.time())
        super()._changed(attr, old, new)  # type: ignore[misc]

    def _fire(self) -> None:
        _GCClock.install()
        started, collected = 1000 * time.time(), _GCClock.total
        super()._fire()  # type: ignore[misc]
        run = self.run  # type: ignore[attr-defined]
        self.fires.append((started, 1000 * time.time(), 1000 * run.seconds, _GCClock.total - collected))


#: The commit whose page is the "before" path: main before the one-message redraw (page.py
#: as of 0295998, unchanged up to 2ac247a).
BEFORE = "0295998"


def page_module_at(commit: str):
    """``woundflow.explorer.page`` as it was at ``commit`` (``git show``), imported beside this one.

    It runs on today's ``model``, ``view2d`` and ``worker`` modules, which it imports by name.

    Raises:
        RuntimeError: No git checkout here, or the commit has no explorer page.
    """
    import importlib.util
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    shown = subprocess.run(
        ["git", "-C", str(root), "show", f"{commit}:src/woundflow/explorer/page.py"], capture_output=True, text=True
    )
    if shown.returncode != 0:
        raise RuntimeError(f"the page at {commit} is not available: {shown.stderr.strip()}")
    path = Path(tempfile.mkdtemp()) / f"page_{commit}.py"
    path.write_text(shown.stdout)
    name = f"woundflow.explorer._page_{commit}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def legacy_page_class(before):
    """The page of main at 3f963dd, rebuilt on the "before" page module (its plots and sources)."""

    class LegacyPage(before.ExplorerPage):
        """The page as it was before the benchmark's first change (main at 3f963dd), for ratios."""

        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            from bokeh.core.templates import FILE

            self.doc.template = FILE  # one root, laid out by Bokeh alone

        def _roots(self) -> list:
            from bokeh.layouts import column, gridplot, row

            controls = column(
                self.preset,
                *self.sliders.values(),
                *self.choices.values(),
                row(self.t_end, self.reset_button),
                self.time,
                self.upload,
                row(*self.downloads.values()),
                self.status,
                self.message,
            )
            plots = gridplot([[self.fig_r, self.fig_layers], [self.fig_map, self.fig_sub]], toolbar_location="right")
            parts = [self.header, row(controls, plots)]
            if self.view2d is not None:
                parts.append(self.view2d.layout())
            return [column(*parts)]

        def redraw(self, interactive: bool = False):
            cells = model.INTERACTIVE_CELLS if interactive else None
            return self._show(model.compute(self.values(), self._t_end(), self.observations, n_cells=cells))

        def _draw(self, run) -> None:
            ds = run.ds
            self.fig_r.title.text = f"gap radius R(t); {run.resolution}"
            t = np.asarray(ds["time"].values, dtype=float)
            self.r_source.data = dict(time=t, R=np.asarray(ds["R"].values, dtype=float))
            self._mark_times(run)
            groups = [(int(k), g) for k, g in run.layers.groupby("layer")]
            self.layer_source.data = dict(
                xs=[g["time"].to_numpy() for _, g in groups],
                ys=[g["velocity"].to_numpy() for _, g in groups],
                color=[_LAYER_PALETTE[(k - 1) % 10] for k, _ in groups],
                layer=[k for k, _ in groups],
            )
            obs = self.observations
            if obs is None:
                self.data_source.data = dict(time=[], velocity=[], color=[], layer=[])
            else:
                self.data_source.data = dict(
                    time=obs.time,
                    velocity=obs.velocity,
                    layer=obs.layer,
                    color=[_LAYER_PALETTE[(k - 1) % 10] for k in obs.layer],
                )
            times, radii, values = model.areal_rate_map(ds)
            finite = values[np.isfinite(values)]
            limit = float(np.quantile(np.abs(finite), 0.98)) if finite.size else 1.0
            self.mapper.update(low=-max(limit, 1e-6), high=max(limit, 1e-6))
            self.map_source.data = dict(
                image=[values.astype(np.float32)],
                x=[0.0],
                y=[times[0]],
                dw=[radii[-1]],
                dh=[max(times[-1] - times[0], 1e-6)],
            )
            first = self.time.end == 1.0 and self.time.value == 0.0
            self.time.update(end=max(float(t[-1]), model.DT_OUTPUT))
            if first:
                self.time.value = model.DT_OUTPUT * round(0.5 * float(t[-1]) / model.DT_OUTPUT)
            elif self.time.value > t[-1]:
                self.time.value = float(t[-1])
            self._draw_subflows()

    return LegacyPage


def _timed(name: str, base, **fixed):
    """``base`` with the _Timed clock (and fixed keyword arguments, e.g. controlled_in)."""

    import inspect

    accepted = inspect.signature(base.__init__).parameters

    def __init__(self, *args, **kwargs) -> None:  # an older page leaves out the arguments it lacks
        base.__init__(self, *args, **{k: v for k, v in {**kwargs, **fixed}.items() if k in accepted})

    return type(name, (_Timed, base), {"changes": [], "fires": [], "__init__": __init__})


def page_classes(before_commit: str) -> dict[str, type]:
    """The code paths measured end to end (keys of ``--paths``), each a page class with the clock.

    - ``new``: this page (one message per redraw, the controlled run in a forked process);
    - ``before``: the page at ``before_commit`` (default :data:`BEFORE`: a message per property
      change, the layer lines in their own multi_line source, the map coloured by BokehJS);
    - ``thread``: the "before" page with its controlled run in a thread of the server (main at
      cf781a9);
    - ``old``: the page of main at 3f963dd (:func:`legacy_page_class`, with the thread).

    The last three need the git history of this checkout; without it, only ``new``.
    """
    classes: dict[str, type] = {"new": _timed("TimedPage", ExplorerPage)}
    try:
        before = page_module_at(before_commit)
    except (RuntimeError, OSError) as exc:
        print(f"  (paths before, thread and old left out: {exc})")
        return classes
    classes["before"] = _timed("TimedBeforePage", before.ExplorerPage)
    classes["thread"] = _timed("TimedThreadPage", before.ExplorerPage, controlled_in="thread")
    classes["old"] = _timed("TimedLegacyPage", legacy_page_class(before), controlled_in="thread")
    return classes


def _times(function, repeat: int) -> np.ndarray:
    out = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        out.append(time.perf_counter() - start)
    return 1000 * np.array(out)


def _cell(ms) -> str:
    ms = np.asarray(ms)
    return f"{np.median(ms):.0f}/{ms.max():.0f}"


def _messages(page, change, combined: bool) -> tuple[int, int, int]:
    """What a change of the page sends to a browser: messages, websocket frames and bytes.

    Serialized as a Bokeh server session does: one ``PATCH-DOC`` message per property change,
    or (``combined``: this page's :func:`~woundflow.explorer.page.one_message`) one for all of
    them; a message is three websocket frames (header, metadata, content) plus two per binary
    buffer.
    """
    from bokeh.protocol import Protocol

    events: list = []

    def record(event) -> None:
        if hasattr(event, "model"):  # a model change, not a callback added
            events.append(event)

    page.doc.on_change(record)
    change()
    page.doc.remove_on_change(record)
    protocol, frames, size = Protocol(), 0, 0
    for group in [events] if combined else [[event] for event in events]:
        message = protocol.create("PATCH-DOC", group)
        frames += 3 + 2 * len(message.buffers)
        size += len(message.header_json) + len(message.metadata_json) + len(message.content_json)
        size += sum(len(bytes(buffer.data)) for buffer in message.buffers)
    return 1 if combined else len(events), frames, size


def _serialized(page, combined: bool):
    """The page's live redraw with its messages serialized, as the server does within the callback."""
    return _messages(page, lambda: page.redraw(interactive=True), combined)


def server_side(repeat: int, observations, classes: dict[str, type]) -> None:
    """Per preset: this page's live redraw and its parts, and the other pages' in the same process."""
    from bokeh.document import Document

    others = [key for key in ("before", "old") if key in classes]
    bases = {key: classes[key].__mro__[2] for key in others}  # the page under the _Timed clock
    print(f"\nserver side, median/max of {repeat} calls (ms), 130 data points loaded, messages serialized:")
    heads = ["live redraw", "simulate", "layers v", "error E", "page update", "msgs/frames", "kB", "controlled"]
    for key in others:
        heads += [f"{key} live", f"{key} frames", f"{key}/new"]
    print(f"{'preset':<16}" + "".join(f"{h:>14}" for h in heads))
    worst = []
    ratios: dict[str, list[float]] = {key: [] for key in others}
    for name in wf.PRESETS:
        values = wf.preset(name).model_dump()
        page = ExplorerPage(Document(), name, observations, threaded=False)
        pages = {"new": page, **{key: bases[key](Document(), name, observations, threaded=False) for key in others}}
        live = {}
        for key, p in pages.items():
            # alternate two slider positions, as a moved slider does
            toggle = iter(np.resize([0.029, 0.030], repeat))
            combined = key == "new"
            live[key] = _times(
                lambda p=p, toggle=toggle, combined=combined: (_set(p, next(toggle)), _serialized(p, combined)), repeat
            )
        params = wf.Params(**values)
        sim = _times(
            lambda params=params: wf.simulate(
                params, 48.0, dt_output=model.LIVE_DT_OUTPUT, n_cells=model.INTERACTIVE_CELLS
            ),
            repeat,
        )
        ds = wf.simulate(params, 48.0, dt_output=model.LIVE_DT_OUTPUT, n_cells=model.INTERACTIVE_CELLS)
        lay = _times(lambda ds=ds: model.layer_velocities(ds), repeat)
        objective = LayerObjective(observations, n_cells=model.INTERACTIVE_CELLS)
        err = _times(lambda objective=objective, values=values: objective(values), repeat)
        runs = [
            model.compute(
                {**values, "beta": b},
                48.0,
                observations,
                n_cells=model.INTERACTIVE_CELLS,
                dt_output=model.LIVE_DT_OUTPUT,
            )
            for b in (0.029, 0.030)
        ]
        toggle = iter(np.resize([0, 1], repeat))
        update = _times(
            lambda page=page, runs=runs, toggle=toggle: _messages(page, lambda: page._show(runs[next(toggle)]), True),
            repeat,
        )
        count = {}
        for key, p in pages.items():
            _set(p, 0.031)
            count[key] = _serialized(p, key == "new")
        controlled = _times(page.redraw, max(2, repeat // 2))
        worst.append(float(live["new"].max()))
        row = [live["new"], sim, lay, err, update]
        cells = [_cell(ms) for ms in row]
        cells += [f"{count['new'][0]}/{count['new'][1]}", f"{count['new'][2] / 1e3:.0f}", _cell(controlled)]
        for key in others:
            ratio = float(np.median(live[key]) / np.median(live["new"]))
            ratios[key].append(ratio)
            cells += [_cell(live[key]), f"{count[key][0]}/{count[key][1]}", f"{ratio:.2f}"]
        print(f"{name:<16}" + "".join(f"{c:>14}" for c in cells), flush=True)
    print(f"live redraw ({model.INTERACTIVE_CELLS} cells), worst over presets and calls: {max(worst):.0f} ms")
    for key in others:
        print(f"{key}/new live redraw (median ratios): {', '.join(f'{r:.2f}' for r in ratios[key])}")


def during_controlled(trials: int, observations) -> None:
    """The live redraw of a change made while the previous change's controlled run computes.

    In this process, without a browser: a page with its background controlled runs (a forked
    process, or a thread as in main at cf781a9) starts the controlled run of one slider position,
    and ``delay`` later the slider moves; timed is that change and its live redraw (what the
    debounce timeout runs), against the same change and redraw with no controlled run under way.
    The delays spread over the run (its first mesh pair, the refinement reruns, the error E).
    """
    import threading

    from bokeh.document import Document

    print(f"\nlive redraw of a change made during a controlled run, control-fiber with data, {trials} changes (ms):")
    delays = np.linspace(0.05, 0.6, trials)
    results = {}
    for where in ("alone", "process", "thread"):
        page = ExplorerPage(
            Document(), "control-fiber", observations, controlled_in="thread" if where == "thread" else "process"
        )
        page.doc.add_next_tick_callback = lambda callback: None  # no server session: results are not drawn
        times, lags = [], []
        for i, delay in enumerate(delays):
            _set(page, 0.029 if i % 2 else 0.031)
            page.doc.remove_timeout_callback(page.pending)
            page.pending = None
            page.redraw(interactive=True)
            if where != "alone":
                page._settle()  # the rest timeout: the controlled run of 0.029 / 0.031 starts
            time.sleep(delay)
            start = time.perf_counter()
            _set(page, 0.030)  # the newer change: kills the child / flags the thread
            page.doc.remove_timeout_callback(page.pending)
            page.pending = None
            page.redraw(interactive=True)  # the live redraw the debounce timeout would run
            times.append(time.perf_counter() - start)
            for thread in threading.enumerate():  # how long the superseded thread ran on
                if thread.name == "woundflow-explorer-controlled":
                    thread.join()
                    lags.append(time.perf_counter() - start)
        results[where] = 1000 * np.array(times)
        ran_on = (
            f"; the superseded thread ran on for {_cell(1000 * np.array(lags))} ms after the change" if lags else ""
        )
        print(f"  {where:<8} change + live redraw, median/max {_cell(results[where])}{ran_on}", flush=True)
    for where in ("process", "thread"):
        print(
            f"  {where}/alone: median {np.median(results[where]) / np.median(results['alone']):.2f}x, "
            f"max {results[where].max() / results['alone'].max():.2f}x"
        )
    print(
        f"  thread/process: median {np.median(results['thread']) / np.median(results['process']):.2f}x, "
        f"max {results['thread'].max() / results['process'].max():.2f}x"
    )


def _set(page, beta: float) -> None:
    page.sliders["beta"].value = beta


# The page's clock: key presses, the status line's changes and the frame painted after each.
_INIT_JS = r"""
window.__wf = {ev: []};
const now = () => performance.timeOrigin + performance.now();  // epoch ms, as the server's time.time()
const log = (kind, value) => window.__wf.ev.push([now(), kind, value]);
document.addEventListener("keydown", () => log("key", 0), true);
const size = d => typeof d === "string" ? d.length : (d.byteLength ?? d.size ?? 0);
const onmessage = Object.getOwnPropertyDescriptor(WebSocket.prototype, "onmessage");
Object.defineProperty(WebSocket.prototype, "onmessage", {
  configurable: true,
  get() { return onmessage.get.call(this); },
  set(f) { onmessage.set.call(this, function (e) { log("recv", size(e.data)); return f.call(this, e); }); },
});
"""
_WATCH_JS = r"""
el => {
  const root = el.shadowRoot || el;
  let last = "";
  new MutationObserver(() => {
    const text = root.textContent;
    if (text === last) { return; }
    last = text;
    const now = () => performance.timeOrigin + performance.now();
    window.__wf.ev.push([now(), "status", text]);
    requestAnimationFrame(() => requestAnimationFrame(() => window.__wf.ev.push([now(), "paint", text])));
  }).observe(root, {subtree: true, childList: true, characterData: true});
}
"""


def end_to_end(presses: int, chromium: str, observations_path, page_class) -> dict[str, np.ndarray]:
    """Key press to the live redraw painted, in Chromium, for one code path (from :func:`page_classes`)."""
    from playwright.sync_api import sync_playwright

    page_class.changes, page_class.fires = [], []
    original = page_module.ExplorerPage
    page_module.ExplorerPage = page_class  # what Explorer.modify_doc builds
    server = wf.explore("control-fiber", data=observations_path).start_in_background()
    live, shown, converged, overlapped, frames, received = [], [], [], [], [], []
    heard, waited, callback, computed, collected, delivered = [], [], [], [], [], []
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.add_init_script(_INIT_JS)
            page.goto(server.url)
            page.locator(".wf-params").wait_for(timeout=60_000)
            page.locator(".wf-status").evaluate(_WATCH_JS)
            handle = page.locator(".wf-slider-beta .noUi-handle")
            handle.focus()
            beta = 0.03
            for i in range(presses):
                page.evaluate("window.__wf.ev = []")
                beta += 0.001 if i % 2 == 0 else -0.001
                want = f"beta={round(beta, 12)!r} "  # as the status writes it
                handle.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
                ev = _wait(page, want, LIVE)
                key = next(e[0] for e in ev if e[1] == "key")
                status, paint = _painted(ev, want, LIVE)
                live.append(paint - key)
                shown.append(status - key)
                # the server's part: the change heard, the live redraw callback (after the debounce)
                change = min(t for t in page_class.changes if t > key)
                fire = next(f for f in page_class.fires if change < f[0] and f[1] < status)
                heard.append(change - key)
                waited.append(fire[0] - change)
                callback.append(fire[1] - fire[0])
                computed.append(fire[2])
                collected.append(fire[3])
                delivered.append(status - fire[1])
                messages = [e for e in ev if e[1] == "recv" and key < e[0] <= status]
                frames.append(len(messages))
                received.append(sum(e[2] for e in messages))
                overlapped.append(i % 2 == 1)
                if i % 2 == 0:  # the next press comes while this change's controlled run computes
                    time.sleep((SETTLE_MS + 40) / 1000)
                    continue
                ev = _wait(page, want, CONTROLLED)
                converged.append(_painted(ev, want, CONTROLLED)[1] - key)
            browser.close()
    finally:
        server.stop()
        page_module.ExplorerPage = original
    return dict(
        live=np.array(live),
        shown=np.array(shown),
        converged=np.array(converged),
        overlapped=np.array(overlapped),
        frames=np.array(frames),
        kbytes=np.array(received) / 1e3,
        heard=np.array(heard),
        waited=np.array(waited),
        callback=np.array(callback),
        computed=np.array(computed),
        collected=np.array(collected),
        delivered=np.array(delivered),
    )


#: What the status says for the live redraw and for the controlled run (ExplorerRun.resolution).
LIVE, CONTROLLED = "interactive resolution", "converged within space_tol"


def _painted(ev, want: str, kind: str):
    """(status time, paint time) of the first status showing ``want`` and ``kind``, or None."""
    for e in ev:
        if e[1] == "status" and want in e[2] and kind in e[2]:
            paint = next((p[0] for p in ev if p[1] == "paint" and p[2] == e[2] and p[0] >= e[0]), None)
            return None if paint is None else (e[0], paint)
    return None


#: True once a frame was painted after a status showing both texts (the page's own check: the
#: poll moves a boolean, not the event list, so that it takes little from the server's process).
_PAINTED_JS = (
    "([want, kind]) => window.__wf.ev.some(e => e[1] === 'paint' && e[2].includes(want) && e[2].includes(kind))"
)


def _wait(page, want: str, kind: str, timeout: float = 60.0):
    """The page's events once it has painted the status showing ``want`` and ``kind``."""
    started = time.perf_counter()
    while not page.evaluate(_PAINTED_JS, [want, kind]):
        if time.perf_counter() - started > timeout:
            raise TimeoutError("the page did not redraw")
        time.sleep(0.05)  # the page keeps the clock: the poll's period does not enter the figures
    return page.evaluate("window.__wf.ev")


def _report(path: str, r: dict[str, np.ndarray]) -> None:
    live, during = r["live"], r["overlapped"]
    print(
        f"  {path}: key press to the live redraw painted: median {np.median(live):.0f} ms, max {live.max():.0f} ms; "
        f"pressed during a controlled run ({during.sum()}): median {np.median(live[during]):.0f}, "
        f"max {live[during].max():.0f}; key press to the controlled run painted: median "
        f"{np.median(r['converged']):.0f}, max {r['converged'].max():.0f}"
    )
    parts = (
        ("browser to server", r["heard"]),
        ("debounce", r["waited"]),
        ("redraw callback", r["callback"]),
        ("of which compute", r["computed"]),
        ("of which GC", r["collected"]),
        ("to the browser + applied", r["delivered"]),
        ("to painted", live - r["shown"]),
    )
    print("       split, median/max (ms): " + "; ".join(f"{name} {_cell(ms)}" for name, ms in parts))
    print(
        "       pressed during a controlled run, split: "
        + "; ".join(f"{name} {_cell(ms[during])}" for name, ms in parts[:6])
        + f"; to painted {_cell((live - r['shown'])[during])}"
    )
    print(
        f"       websocket messages received per live redraw: median {np.median(r['frames']):.0f} frames, "
        f"{np.median(r['kbytes']):.0f} kB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--presses", type=int, default=20)
    parser.add_argument("--trials", type=int, default=12, help="Changes made during a controlled run, per path.")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--no-server-side", action="store_true", help="Only the browser measurement.")
    parser.add_argument("--no-legacy", action="store_true", help="Without the old page (3f963dd), also server side.")
    parser.add_argument(
        "--paths",
        default="new,before,new,before",
        help="Code paths measured end to end (new, before, thread, old: see page_classes), in this order; "
        "one named twice is measured in two blocks, pooled.",
    )
    parser.add_argument("--before", default=BEFORE, help="Commit of the page measured as the path 'before'.")
    args = parser.parse_args()
    import tempfile
    from pathlib import Path

    print(f"load average before: {os.getloadavg()}")
    table = synthesize(wf.preset("control-fiber", beta=0.025), np.arange(0.0, 25.0, 2.0), noise=1.0, seed=5)
    classes = page_classes(args.before)
    if args.no_legacy:
        classes.pop("old", None)
    paths = [p.strip() for p in args.paths.split(",") if p.strip() in classes]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "layers.csv"
        table.to_csv(path, index=False)
        observations = LayerObservations.read(path)
        wf.simulate(wf.preset("reference"), 10.0)  # JIT warm-up (or cache load)
        from woundflow.explorer import worker

        runs = worker.shared()  # the page's zygote for forked controlled runs, warm before the first press
        if runs is not None and not runs.wait_ready(300):
            raise RuntimeError("the explorer's controlled-run process did not start")
        print(
            f"\nend to end in Chromium, {args.presses} key presses on beta per block "
            f"(the debounce included: {DEBOUNCE_MS} ms on this page), "
            f"live redraw on {model.INTERACTIVE_CELLS} cells:"
        )
        results: dict[str, dict[str, np.ndarray]] = {}
        for key in paths:  # a path named twice (new,thread,new,thread) is measured in two blocks, pooled
            block = end_to_end(args.presses, args.chromium, path, classes[key])
            results[key] = (
                {k: np.concatenate([results[key][k], v]) for k, v in block.items()} if key in results else block
            )
        for key in dict.fromkeys(paths):
            _report(key, results[key])
        for key in [k for k in ("before", "thread", "old") if k in results and "new" in results]:
            old, new = results[key]["live"], results["new"]["live"]
            during_old, during_new = old[results[key]["overlapped"]], new[results["new"]["overlapped"]]
            print(
                f"  {key}/new: median {np.median(old) / np.median(new):.2f}x, max {old.max() / new.max():.2f}x; "
                f"pressed during a controlled run: median {np.median(during_old) / np.median(during_new):.2f}x, "
                f"max {during_old.max() / during_new.max():.2f}x (load average now {os.getloadavg()[0]:.1f})"
            )
        if not args.no_server_side:
            during_controlled(args.trials, observations)
            server_side(args.repeat, observations, classes)
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
