"""The solver contract (woundflow.solvers.base): one option check, one output-time rule,
one registry, the same outcomes through the contract as through each method's own entry."""

from __future__ import annotations

import math

import numpy as np
import pytest

import woundflow as wf
from woundflow.solvers import base
from woundflow.solvers.eulerian import run_eulerian
from woundflow.solvers.lagrangian import run as run_lagrangian

NONLINEAR = ("lagrangian", "eulerian")


def test_registry_covers_every_method():
    base.load_methods()
    assert {"lagrangian", "eulerian", "linear"} <= set(base.METHODS)
    for name, method in base.METHODS.items():
        assert method.name == name
        assert not set(method.options) & set(base.COMMON_OPTIONS)


@pytest.mark.parametrize("method", [*NONLINEAR, "linear"])
def test_unknown_option_is_a_parameter_error_naming_it_and_the_options(method):
    with pytest.raises(wf.ParameterError) as info:
        wf.simulate(wf.preset("reference"), 1.0, method=method, no_such_option=1)
    message = str(info.value)
    assert "no_such_option" in message and repr(method) in message
    for option in base.METHODS[method].options:
        assert option in message


@pytest.mark.parametrize("method", [*NONLINEAR, "linear"])
def test_output_time_beyond_t_end_is_an_error_for_every_method(method):
    with pytest.raises(wf.ParameterError, match="must not exceed t_end"):
        wf.simulate(wf.preset("reference"), 2.0, method=method, output_times=[0.0, 1.0, 5.0])


@pytest.mark.parametrize("times", [[1.0, 0.5], [-1.0, 1.0], [0.0, math.nan]])
def test_bad_output_times_are_errors(times):
    with pytest.raises(wf.ParameterError, match="output_times"):
        base.output_times(2.0, times)


def test_default_output_times_end_at_t_end():
    assert np.array_equal(base.output_times(1.2, None, 0.5), [0.0, 0.5, 1.0, 1.2])
    assert np.array_equal(base.output_times(1.0, None, 0.5), [0.0, 0.5, 1.0])


def test_eulerian_takes_its_cfl_option_through_simulate():
    p = wf.preset("reference")
    # A tight CFL bound forces shorter steps: more of them than with the default.
    loose = wf.simulate(p, 2.0, method="eulerian", n_points=41, output_times=[2.0])
    tight = wf.simulate(p, 2.0, method="eulerian", n_points=41, output_times=[2.0], cfl=0.002)
    assert tight.attrs["cfl"] == 0.002
    assert tight.attrs["n_steps"] > loose.attrs["n_steps"]
    assert float(abs(tight.R[-1] - loose.R[-1])) < 1e-3 * float(loose.R[-1])


@pytest.mark.parametrize("method", NONLINEAR)
def test_dataset_attributes_come_from_the_fast_path(method):
    p = wf.preset("reference")
    ds = wf.simulate(p, 48.0, method=method, n_cells=48, dt_output=12.0)
    raw = base.run(method, p, 48.0, n_cells=48, dt_output=12.0)
    for key in ("closure_time", "onset_time", "onset_X", "onset_radius", "n_steps"):
        assert ds.attrs[key] == getattr(raw, key)
    assert ds.attrs["solver"] == method and ds.attrs["t_end"] == 48.0
    assert np.array_equal(ds.R.values, raw.r[:, 0])
    assert ds.time.values[-1] == raw.closure_time  # the last frame is at closure


def test_method_entry_points_are_the_contract():
    p = wf.preset("reference")
    a = run_lagrangian(p, 12.0, n_cells=32, output_times=[0.0, 6.0, 12.0])
    b = base.run("lagrangian", p, 12.0, n_cells=32, output_times=[0.0, 6.0, 12.0])
    assert np.array_equal(a.r, b.r)
    c = run_eulerian(p, 12.0, n_points=41, output_times=[12.0])
    d = base.run("eulerian", p, 12.0, n_points=41, output_times=[12.0])
    assert np.array_equal(c.r, d.r) and c.max_equilibrium_residual == d.max_equilibrium_residual


def test_empty_output_times_keep_only_the_closure_frame():
    p = wf.preset("reference")
    for method in NONLINEAR:
        raw = base.run(method, p, 48.0, n_cells=48, output_times=[])
        assert raw.time.tolist() == [raw.closure_time]
    with pytest.raises(wf.ParameterError, match="no output times"):
        wf.simulate(p, 1.0, output_times=[])


def test_progress_callback_sees_every_output_interval():
    seen = []
    wf.simulate(
        wf.preset("reference"),
        3.0,
        method="eulerian",
        n_points=41,
        dt_output=1.0,
        progress=lambda t, R: seen.append((t, R)),
    )
    assert [t for t, _ in seen] == [1.0, 2.0, 3.0]
    assert all(R < wf.preset("reference").r0 for _, R in seen)


def test_crossing_fraction():
    assert base.crossing_fraction(1.0, -3.0) == 0.25
    assert base.crossing_fraction(0.0, -1.0) == 0.0
