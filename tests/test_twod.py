"""The 2D solver (`2Dsystem`) against the radial solver, an independent linear plate solve and symmetry.

Tolerances come from measured convergence (isoparametric P2, border element size h): for the circle,
the equivalent-radius error against the radial solver is 3e-5 at h = 60 um and 8e-6 at h = 30 um over
3 h (second order); at t = 0 the border velocity agrees with an independent straight-edged P2
solve (scikit-fem, h = 15 um) to 6e-4 at h = 60 um (the reference solve's own error is about that size).
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

import woundflow as wf
from woundflow import constitutive, geometry
from woundflow.errors import ParameterError, SolverError
from woundflow.solvers import fem2d, twod
from woundflow.solvers.twod import run2d


def _referential_margin(fe, h, p):
    """min over directions N of det Q(N), Q_ik = dP_iJ/dF_kL N_J N_L, of the 2D solver's Piola stress at one
    F_e (complex-step tangent, 180 directions): an independent check of the margin the solver stops on."""
    fe = np.asarray(fe, float)[None]
    fc = fe[None].astype(complex) + 1j * 1e-30 * fem2d._UNIT[:, None]
    piola = fem2d.mul2(constitutive.planar_stress_tensor(fc, h[None], p.mu, p.eta), fem2d.cofactor2(fc))
    dpdf = np.moveaxis(piola.imag / 1e-30, 0, -1).reshape(2, 2, 2, 2)
    angles = np.pi * np.arange(180) / 180
    n = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    q = np.einsum("ijkl,dj,dl->dik", dpdf, n, n)
    return float(np.min(q[:, 0, 0] * q[:, 1, 1] - q[:, 0, 1] * q[:, 1, 0]))


def _solver_margin(fe, h, p):
    """The margin the 2D solver stops on (twod.ellipticity_margin, i.e. woundflow.wellposedness) at one F_e."""
    mesh = geometry.mesh_domain(geometry.Circle(850).boundary(400), geometry.OuterCircle(1700).boundary(800), 400, 800)
    problem = fem2d.build_problem(p, mesh, order=1)
    problem.fiber_h = np.broadcast_to(h, (problem.n_qp, 2, 2))
    g = np.broadcast_to(np.linalg.inv(np.asarray(fe, float)), (problem.n_qp, 2, 2))
    return float(twod.ellipticity_margin(problem, problem.points, g)[0])  # x = X: F = I, F_e = G^-1


def test_ellipticity_margin_changes_sign_where_the_fiber_shear_coefficient_does():
    # Isotropic compression F_e = s I with k_H = 1/2: the shear-type coefficient mu + eta k_H (I_k - 1)
    # (issue 18) vanishes at I_k = s^2 = 1 - 2 mu / eta = 0.92 for the reference preset. The solver's
    # margin (woundflow.wellposedness) and the referential acoustic tensor of its own tangent agree in sign.
    p = wf.preset("reference")
    h = constitutive.fiber_structure_tensor(np.array([1.0, 0.0]), p.k_h)
    s_crit = math.sqrt(1 - 2 * p.mu / p.eta)
    for fe, sign in ((np.eye(2) * (s_crit + 1e-3), 1), (np.eye(2) * (s_crit - 1e-3), -1)):
        assert sign * _referential_margin(fe, h, p) > 0
        assert sign * _solver_margin(fe, h, p) > 0
    rng = np.random.default_rng(3)
    for _ in range(20):  # general states, both signs: the two criteria agree
        fe = np.eye(2) * 0.93 + 0.08 * rng.standard_normal((2, 2))
        assert np.sign(_referential_margin(fe, h, p)) == np.sign(_solver_margin(fe, h, p))


def test_solver_stops_where_woundflow_wellposedness_says_ellipticity_is_lost():
    # One compressed quadrature region (F_e = 0.95 I, I_k = 0.9025 < 0.92): the run's state check raises
    # with the time and place; just above the critical compression it passes.
    p = wf.preset("reference")
    mesh = geometry.mesh_domain(geometry.Circle(850).boundary(300), geometry.OuterCircle(1700).boundary(600), 300, 600)
    problem = fem2d.build_problem(p, mesh, order=1)
    speed0 = np.zeros(8)
    for s_fe, fails in ((0.95, True), (0.965, False)):
        g = np.broadcast_to(np.eye(2), (problem.n_qp, 2, 2)).copy()
        g[7] = np.eye(2) / s_fe  # x = X, so F_e = G^-1 there
        state = fem2d.State(2.5, problem.points.copy(), g, np.zeros_like(g), np.zeros_like(g))
        state.v = -0.01 * problem.points  # a uniform inward speed: no border mode
        if fails:
            with pytest.raises(SolverError, match=r"lost ellipticity at t = 2\.5 h.*triangle 7 "):
                twod._check_state(problem, state, True, speed0)
        else:
            twod._check_state(problem, state, True, speed0)


@pytest.mark.parametrize("name", ["control-nofiber", "control-fiber"])
def test_circle_reproduces_the_radial_solver(name):
    p = wf.preset(name)
    ds = wf.simulate2d(p, "circle", t_end=3.0, resolution=60, radial_cells=8, dt_output=1.0)
    radial = wf.simulate(p, t_end=3.0, dt_output=1.0)
    assert ds.attrs["meshing"] == "polar"
    assert np.allclose(ds.time, radial.time)
    error = np.abs(ds.equivalent_radius.values / radial.R.values - 1)
    assert error.max() < 5e-5  # measured 4.1e-6 (control-nofiber), 1.2e-5 (control-fiber)
    border_speed = -np.hypot(ds.vx, ds.vy).isel(node=ds.border_node.values).mean("node")
    # measured 9e-6, 6.4e-5; with the fiber normals taken from the border's chords, control-fiber was at 2.0e-3
    assert np.allclose(border_speed, radial.v.isel(X=0), rtol=3e-4)
    assert ds.circularity.min() > 0.999
    assert ds.border_mode_amplitude.max() < 1e-4


def test_regularized_circle_reproduces_the_radial_solver():
    # Tension-only fibers and a border tension above the mode analysis' tau* (issue 11): the 2D circle follows
    # the radial solver run with the same regularization, the tension's instant elastic response included.
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    ds = wf.simulate2d(p, "circle", t_end=2.0, resolution=60, radial_cells=8, dt_output=1.0)
    radial = wf.simulate(p, t_end=2.0, dt_output=1.0)
    assert ds.attrs["fiber_law"] == "tension-only" and ds.attrs["border_tension"] == 600.0
    assert float(ds.equivalent_radius[0]) < p.r0 - 40  # the line tension pulls the border in at t = 0 (47 um)
    error = np.abs(ds.equivalent_radius.values / radial.R.values - 1)
    assert error.max() < 1e-4  # measured 2.2e-5
    both = wf.layers(ds).merge(wf.layers(radial, average="band"), on=["layer", "time"], suffixes=("_2d", "_1d"))
    # band means on both sides; measured 0.018 (0.0039 with 12 radial cells to 4 h)
    assert len(both) == 30 and np.abs(both.velocity_2d - both.velocity_1d).max() < 0.05
    assert ds.border_mode_amplitude.max() < 1e-4


#: Border tensions (mu um) at which the 2D circle of each preset closes with tension-only fibers, above the
#: border-mode analysis' tau* (issue 11: 120, 401, 507, 1277, 254; the critical mode is n = 2 for all).
TAU_2D = {
    "control-fiber": 300.0,
    "treated-fiber": 480.0,
    "control-nofiber": 600.0,
    "treated-nofiber": 1530.0,
    "reference": 300.0,
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(TAU_2D))
def test_regularized_presets_close_in_2d_and_agree_with_the_radial_solver(name):
    # The full study: every regularized preset runs to closure in 2D (no breakdown) at the default
    # resolution (the polar mesh), closure time within 1 % and the 10 layer velocities within 0.3 um/h of the
    # radial solver (band means on both sides: wf.layers(radial) samples the band's mean-radius point instead,
    # which differs from the band mean by up to 1.4 um/h in the front band near closure).
    p = wf.preset(name, fiber_law="tension-only", border_tension=TAU_2D[name])
    ds = wf.simulate2d(p, "circle", t_end=70.0, dt_output=1.0)
    radial = wf.simulate(p, t_end=70.0, dt_output=1.0, n_cells=1600)
    assert "breakdown" not in ds.attrs and ds.attrs["meshing"] == "polar"
    assert ds.attrs["closure_time"] == pytest.approx(radial.attrs["closure_time"], rel=0.01)
    reference = wf.layers(radial, average="band")
    both = wf.layers(ds).merge(reference, on=["layer", "time"], suffixes=("_2d", "_1d"))
    assert len(both) >= 10 * 20 and np.abs(both.velocity_2d - both.velocity_1d).max() < 0.3


@pytest.mark.slow
def test_below_tau_star_the_2d_circle_loses_mode_2_when_the_mode_analysis_says():
    # control-nofiber at tau = 305 < tau* = 507: the equilibrium tangent's n = 2 eigenvalue reaches 0 at 17.0 h
    # (17.08 / 17.03 / 17.02 h at h = 60 / 40 / 30 um; the border-mode analysis of issue 11: 17.0 h); the run
    # must stop there naming mode 2, with or without a seeded n = 2 perturbation. On the triangle mesh (measured
    # there): the unseeded circle's mode is seeded by the mesh's non-axisymmetric error; the polar mesh of a circle
    # has none, and the solver's runaway test does not see an unstable equilibrium that nothing perturbs. On the
    # polar mesh the tangent check stops the circle at 16.84 h naming n = 3 (h = 60 um / 24 radial cells and
    # h = 40 um / 36 cells alike; the mode analysis has n = 3 at 17.17 h): not understood yet (docs/2d.md), so
    # this test stays on the triangle mesh, where it was measured.
    p = wf.preset("control-nofiber", fiber_law="tension-only", border_tension=305.0)
    for gap in ("circle", "fourier:n=2,eps=0.001"):
        with pytest.raises(SolverError, match=r"border lost stability at t = 1[67](\.\d+)? h.*mode n = 2 "):
            wf.simulate2d(p, gap, t_end=20.0, resolution=60, meshing="triangle")


def _plate_velocity_skfem(p, gap, h):
    """Independent t = 0 solve: P2 linear elasticity (lambda = 2 mu + eta/2, shear mu, k_H = 1/2) with the
    isotropic growth eigenstrain gamma I, v = 0 at r_out, traction-free border (scikit-fem)."""
    from skfem import Basis, BilinearForm, ElementTriP2, ElementVector, LinearForm, MeshTri, condense, solve
    from skfem.helpers import ddot, div, eye, sym_grad, trace

    mesh = geometry.mesh_domain(gap.boundary(h), geometry.OuterCircle(p.r_out).boundary(6 * h), h, 6 * h)
    m = MeshTri(mesh.points.T.copy(), mesh.triangles.T.copy())
    basis = Basis(m, ElementVector(ElementTriP2()), intorder=4)
    lam, mu = 2 * p.mu + p.eta / 2, p.mu

    @BilinearForm
    def stiffness(u, v, w):
        e = sym_grad(u)
        return ddot(2 * mu * e + lam * eye(trace(e), 2), sym_grad(v))

    @LinearForm
    def growth(v, w):
        return p.gamma * (2 * mu + 2 * lam) * div(v)

    outer = m.facets_satisfying(lambda x: np.hypot(x[0], x[1]) > p.r_out - 0.5 * h)
    u = solve(*condense(stiffness.assemble(basis), growth.assemble(basis), D=basis.get_dofs(outer).all()))
    b = mesh.border
    return mesh.points[b], np.column_stack([u[basis.nodal_dofs[0]][b], u[basis.nodal_dofs[1]][b]])


@pytest.mark.parametrize("meshing", ["polar", "triangle"])
def test_initial_velocity_of_an_ellipse_is_the_linear_plate_solution(meshing):
    p = wf.preset("reference")  # k_h = 1/2
    gap = geometry.Ellipse(935, 765)
    points, reference = _plate_velocity_skfem(p, gap, 20.0)
    run = run2d(p, gap, t_end=0.01, output_times=[0.0], resolution=60, meshing=meshing)
    assert (run.problem.mesh.polar is not None) == (meshing == "polar")
    nodes = run.problem.border
    xy, v = run.problem.points[nodes], run.v[0][nodes]
    # interpolate along the border in the ellipse parameter
    t_mine = np.arctan2(xy[:, 1] / 765, xy[:, 0] / 935)
    order = np.argsort(t_mine)
    t_ref = np.arctan2(points[:, 1] / 765, points[:, 0] / 935)
    mine = np.column_stack([np.interp(t_ref, t_mine[order], v[order, i], period=2 * np.pi) for i in range(2)])
    error = np.linalg.norm(mine - reference, axis=1).max() / np.linalg.norm(reference, axis=1).max()
    assert error < 5e-3  # the 0.5 %; measured 6e-4 against the h = 15 um reference


def test_rotated_and_mirrored_ellipse():
    p = wf.preset("reference")
    base = wf.simulate2d(p, "ellipse:a=935,b=765", t_end=2.0, resolution=80, radial_cells=12, dt_output=1.0)
    turned = wf.simulate2d(p, "ellipse:a=935,b=765,angle=30", t_end=2.0, resolution=80, radial_cells=12, dt_output=1.0)
    assert np.allclose(turned.gap_area, base.gap_area, rtol=2e-3)
    assert np.allclose(turned.aspect_ratio, base.aspect_ratio, rtol=2e-3)
    assert base.aspect_ratio[-1] > base.aspect_ratio[0]  # the ellipse elongates as it closes
    # mirror symmetry about the x axis: the border point nearest (x, -y) moves like (vx, -vy)
    bx, by = base.border_x.values[-1], base.border_y.values[-1]
    d = (bx[:, None] - bx[None, :]) ** 2 + (by[:, None] + by[None, :]) ** 2
    partner = np.argmin(d, axis=1)
    assert np.sqrt(d[np.arange(bx.size), partner]).max() < 1.0  # um, after 2 h of motion


def test_dataset_layout_and_ugrid():
    ds = wf.simulate2d(wf.preset("treated-fiber"), "fourier:n=3,eps=0.02", t_end=1.0, resolution=90, radial_cells=8)
    for dim in ("time", "node", "cell", "border_point", "mode"):
        assert dim in ds.dims
    for name in (
        "x",
        "y",
        "vx",
        "vy",
        "sigma_iso",
        "sigma_dev",
        "areal_rate",
        "areal_rate_growth",
        "areal_rate_elastic",
        "areal_rate_fluidic",
        "gap_area",
        "equivalent_radius",
        "circularity",
        "aspect_ratio",
        "border_mode_amplitude",
        "border_x",
        "border_y",
    ):
        assert name in ds, name
    assert ds.mesh2d.attrs["cf_role"] == "mesh_topology"
    assert ds.face_nodes.max() < ds.sizes["node"]
    assert ds.time[0] == 0 and np.all(np.isfinite(ds.vx.isel(time=0)))
    parts = ds.areal_rate_growth + ds.areal_rate_elastic + ds.areal_rate_fluidic
    assert np.allclose(parts, ds.areal_rate)
    amp = ds.border_mode_amplitude.isel(time=0)
    assert abs(float(amp.sel(mode=3)) - 0.02) < 1e-3 and float(amp.drop_sel(mode=3).max()) < 1e-3
    assert ds.attrs["gap"].startswith("fourier") and math.isnan(ds.attrs["closure_time"])
    # xugrid reads the UGRID topology: the same triangles and nodes, cell fields become face data
    import xugrid

    uds = xugrid.UgridDataset(ds)
    grid = uds.ugrid.grid
    assert (grid.n_face, grid.n_node) == (ds.sizes["cell"], ds.sizes["node"])
    assert np.array_equal(grid.face_node_connectivity, ds.face_nodes.values)
    assert np.allclose(grid.node_x, ds.X) and np.allclose(grid.node_y, ds.Y)
    areal = uds["areal_rate"].isel(time=-1)
    assert areal.dims == (grid.face_dimension,) and np.allclose(areal.values, ds.areal_rate.isel(time=-1))
    # straight-edged triangles of the annulus r0 < r < r_out (90 um border edges): area within 3 %
    assert float(grid.area.sum()) == pytest.approx(math.pi * (1700.0**2 - 850.0**2), rel=0.03)
    areal.ugrid.plot()


def test_bad_options():
    p = wf.preset("reference")
    with pytest.raises(ParameterError, match="unknown fibers"):
        wf.simulate2d(p, "circle", fibers="diagonal", t_end=1)
    with pytest.raises(ParameterError, match="unknown solver option.*fem2d"):
        wf.simulate2d(p, "circle", t_end=1, n_cells=3)
    with pytest.raises(ParameterError, match="unknown gap form"):
        wf.simulate2d(p, "hexagon", t_end=1)
    with pytest.raises(ParameterError, match="resolution"):
        wf.simulate2d(p, "circle", t_end=1, resolution=-1)


@pytest.mark.slow
@pytest.mark.parametrize("meshing", ["polar", "triangle"])
def test_paper_model_breaks_down_at_the_border_of_control_fiber(meshing):
    # The border-mode analysis (woundflow.stability.border_modes): mode n = 6 loses stability at 6.687 h (n = 5 at
    # 6.688 h), before the interior loss of ellipticity of the radial solution at 7.57 h; the run must stop with a
    # SolverError saying so. On the polar mesh (the default for a circle, exactly axisymmetric: nothing seeds
    # the mode) the tangent check sees it: measured 6.686 h, n = 6; on the unstructured
    # mesh, which seeds every mode, the border modes also run away (6.62 h at h = 60 um) - whichever comes first.
    with pytest.raises(SolverError, match=r"border lost stability at t = 6\.[67]\d* h.*mode n = [567] "):
        wf.simulate2d(wf.preset("control-fiber"), "circle", t_end=10.0, resolution=60, meshing=meshing)


def test_layers_of_a_circle_match_the_radial_layers():
    p = wf.preset("control-nofiber")
    ds = wf.simulate2d(p, "circle", t_end=2.0, resolution=60, radial_cells=12, dt_output=1.0)
    table = wf.layers(ds)
    # like with like: the 2D layers are band means, so the radial layers too (average="band")
    radial = wf.layers(wf.simulate(p, t_end=2.0, dt_output=1.0), average="band")
    both = table.merge(radial, on=["layer", "time"], suffixes=("_2d", "_1d"))
    assert len(both) == 30
    # issue: 0.3 um/h; measured 0.0025 (against the radial point layers: 0.015). The band quadrature cuts the
    # sub-triangles along the band edges: before it did, 0.052, and the t = 0 mean radii were off by 1.5 um.
    assert np.abs(both.velocity_2d - both.velocity_1d).max() < 0.02
    assert np.abs(both.radius_2d - both.radius_1d).max() < 0.2  # um; measured 0.053
    assert both.deviation_angle.max() < 0.5  # degrees: the flow of a circle is radial
    with pytest.raises(ParameterError, match="band means"):
        wf.layers(ds, average="point")


def test_cli_simulate2d_writes_netcdf_vtk_and_figure(tmp_path):
    from typer.testing import CliRunner

    from woundflow.cli import app
    from woundflow.io.datasets import load_dataset

    out, vtk, png = tmp_path / "run.nc", tmp_path / "vtk", tmp_path / "run.png"
    args = [
        "simulate2d",
        "-p",
        "reference",
        "--gap",
        "ellipse:a=935,b=765,angle=30",
        "--t-end",
        "1",
        "--resolution",
        "100",
        "--no-progress",
        "--out",
        str(out),
        "--vtk",
        str(vtk),
        "--plot",
        str(png),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "equivalent radius" in result.output
    ds = load_dataset(out)
    assert ds.sizes["time"] == 3 and ds.attrs["gap"] == "ellipse:a=935,b=765,angle=30"
    import meshio

    frames = sorted(vtk.glob("*.vtu"))
    assert len(frames) == 3 and (vtk / "woundflow2d.pvd").exists()
    last = meshio.read(frames[-1])
    corners = np.unique(ds.face_nodes.values)  # the VTU cells are the straight triangles of the corner nodes
    assert np.allclose(last.points[:, 0].max(), ds.x.isel(time=-1).values[corners].max())
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("gap", ["hexagon", "polygon:0 0;1000 1000;1000 0;0 1000", "circle:r=2000"])
def test_cli_bad_gap_is_one_line_exit_2(gap, capsys):
    from woundflow.cli import main

    assert main(["simulate2d", "-p", "reference", "--gap", gap, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("woundflow: error:")


def test_energy_balance_in_2d_converges_at_second_order():
    # E(t) - E(0) against the trapezoidal time integral of the power terms of eq:Ewdynamic: the
    # discrete identity is exact at every instant, so the gap is the quadrature error, O(dt_output^2)
    # (measured 7.6e-4, 1.9e-4, 4.8e-5 of E for dt_output = 0.5, 0.25, 0.125 h).
    from scipy.integrate import cumulative_trapezoid

    gaps = []
    for dt in (0.5, 0.25):
        ds = wf.simulate2d(wf.preset("reference"), "ellipse:a=935,b=765", t_end=2.0, resolution=150, dt_output=dt)
        energy = ds.elastic_energy.values
        balance = energy - energy[0] - cumulative_trapezoid(ds.energy_rate.values, ds.time.values, initial=0)
        gaps.append(np.abs(balance).max() / energy[-1])
        # no thickness weight: the discrete equilibrium makes int sigma : grad v dA vanish
        assert np.abs(ds.planar_stress_power).max() < 1e-6 * np.abs(ds.deformation_power).max()
        assert ds.dissipation_power.min() >= 0
    assert 3.0 < gaps[0] / gaps[1] < 5.0


def test_a_newton_failure_in_the_closure_step_is_a_solver_error(monkeypatch):
    # The step that crosses the closure radius is re-taken to end on it; a Newton failure there must come out
    # as a SolverError saying when, where and why (it used to escape as the solver's internal exception).
    p = wf.preset("reference", closure_radius=835.0)
    closed = wf.simulate2d(p, "circle", t_end=2.0, resolution=200, radial_cells=4, dt_output=1.0)
    assert 0 < closed.attrs["closure_time"] < 2 and float(closed.equivalent_radius[-1]) == pytest.approx(835, rel=1e-5)
    real = fem2d.rk_step

    def failing_in_the_closure_step(problem, state, dt, *args):
        if sys._getframe(1).f_code.co_name == "_closure_state":
            raise fem2d._NewtonFailure(12.5)
        return real(problem, state, dt, *args)

    monkeypatch.setattr(fem2d, "rk_step", failing_in_the_closure_step)
    with pytest.raises(
        SolverError,
        match=r"did not converge \(last correction 12\.5 um\) in the step from t = 0\.\d+ h "
        r"\(equivalent radius 8\d\d\.?\d* um\) re-taken to end at the closure radius 835 um",
    ):
        wf.simulate2d(p, "circle", t_end=2.0, resolution=200, radial_cells=4, dt_output=1.0)


@pytest.mark.parametrize("meshing", ["polar-circle", "polar-ellipse", "triangle-polygon"])
def test_band_quadrature_areas_follow_the_steiner_formula(meshing):
    # The tissue within distance d of a convex gap of perimeter P has area P d + pi d^2 (Steiner's formula):
    # each 50 um band's reference area must be the difference. It checks the cut
    # sub-triangles (band edges followed along the level line) and the curved border (distance from the P2 edges).
    from woundflow.analysis.layers2d import _band_samples

    outer = geometry.OuterCircle(1700)
    if meshing == "polar-circle":
        gap = geometry.Circle(850)
        mesh = geometry.polar_mesh(gap, outer, n_theta=92, n_radial=12, grading=64)
    elif meshing == "polar-ellipse":
        gap = geometry.Ellipse(935, 765, angle=30)
        mesh = geometry.polar_mesh(gap, outer, n_theta=88, n_radial=12, grading=64)
    else:
        angles = 2 * np.pi * np.arange(6) / 6
        gap = geometry.Polygon(tuple(zip(850 * np.cos(angles), 850 * np.sin(angles), strict=True)))
        mesh = geometry.mesh_domain(gap.boundary(60), outer.boundary(200), 60, 200)
    problem = fem2d.build_problem(wf.preset("reference"), mesh, order=2)
    interpolate, means, areas = _band_samples(problem.points, problem.elements, problem.border, 10, 50.0)
    border = gap.vertices() if meshing == "triangle-polygon" else gap.boundary(0.05)
    perimeter = float(np.sum(np.linalg.norm(np.roll(border, -1, axis=0) - border, axis=1)))
    d = 50.0 * np.arange(11)
    exact = np.diff(perimeter * d + np.pi * d**2)
    # measured 5.1e-4 (circle: the level lines taken straight in the 12 um sub-triangles of the outer bands'
    # 200 um cells), 2.0e-4 (ellipse), 1.8e-5 (hexagon, straight edges)
    assert np.abs(areas / exact - 1).max() < 1e-3
    np.testing.assert_allclose(means @ np.ones(means.shape[1]), 1.0, rtol=1e-12)
    assert interpolate.shape == (means.shape[1], problem.points.shape[0])


def test_a_breakdown_in_the_step_after_an_output_time_ends_on_that_frame(monkeypatch):
    # on_breakdown="truncate": the last frame is the last accepted state; when that is an output time's state
    # it must not be recorded twice (the times stay strictly increasing, as the radial solver needs them).
    p = wf.preset("reference")
    real = twod._check_state

    def breaking_after_one_hour(problem, state, *args, **kwargs):
        if state.t > 1.0:
            raise SolverError(f"test breakdown at t = {state.t:.3g} h")
        return real(problem, state, *args, **kwargs)

    monkeypatch.setattr(twod, "_check_state", breaking_after_one_hour)
    ds = wf.simulate2d(p, "circle", t_end=3.0, resolution=200, radial_cells=4, dt_output=1.0, on_breakdown="truncate")
    assert ds.attrs["breakdown"].startswith("test breakdown at t = 1.")
    np.testing.assert_array_equal(ds.time, [0.0, 1.0])
    wf.simulate(p, t_end=1.0, output_times=ds.time.values)  # what bench_2d part 1 does with them


def _kink_stepper(**options):
    """A coarse tension-only ellipse (control-fiber, tau = 600, 384 quadrature points) at its t = 0 equilibrium."""
    p = wf.preset("control-fiber", fiber_law="tension-only", border_tension=600.0)
    mesh = twod.make_mesh(p, geometry.Ellipse(935, 765), resolution=480, radial_cells=4)
    problem = fem2d.build_problem(p, mesh, "border", 2)
    return twod.Stepper2D(problem, twod.check_options(dict(tol=0.0, newton_tol=1e-10, **options)))


def test_kink_events_end_a_step_at_the_first_crossing_of_the_tension_only_kink():
    # every quadrature point starts on the tension side (I_k - 1 = 0.016-0.032 under tau = 600) and the
    # first ones cross I_k = 1 near 4 h (measured: none by 3.75 h, 1428 of 13248 by 4 h on the default mesh)
    stepper = _kink_stepper(kink_events=True, dt_max=4.5)
    problem, start = stepper.problem, stepper.state
    g0 = twod.kink_excess(problem, start.x, start.g)
    assert np.all(g0 > twod.KINK_TOL)
    new, _, step = stepper._try_step(4.5, 1e-10, 20)
    assert stepper.n_kink_events == 1 and 3.0 < step < 4.5
    g = twod.kink_excess(problem, new.x, new.g)
    crossed = g <= 0
    assert 1 <= crossed.sum() <= 8  # the first crossing (and its mirror images), not a sweep
    assert np.max(np.abs(g[crossed])) < 1e-4  # just past the kink (measured 4.8e-5, from 0.016 at t = 0)
    before, _ = fem2d.rk_step(problem, start, step * (1 - 2 * twod.KINK_STEP_TOL), 1e-10, 20, stepper.factor)
    assert np.all(twod.kink_excess(problem, before.x, before.g) > 0)  # nothing crossed earlier: located
    with pytest.raises(ParameterError, match="kink_events"):
        twod.check_options(dict(kink_events=1))


@pytest.mark.slow
def test_kink_events_restore_the_third_order_in_time_of_tension_only_fibers():
    # measured (t = 4.5 h, dt = 0.5, 0.25, 0.125 h, through the first 25 crossings): gap-area differences
    # 3.06, 0.372 um^2 (order 3.04) with kink events, 2.17, 1.01 um^2 (order 1.10) without
    areas = {}
    for events in (True, False):
        for dt in (0.5, 0.25, 0.125):
            stepper = _kink_stepper(kink_events=events, dt_max=dt)
            stepper.advance(4.5)
            areas[events, dt] = stepper.problem.gap_area(stepper.state.x)
            assert (stepper.n_kink_events >= 20) == events
    d1, d2 = abs(areas[True, 0.5] - areas[True, 0.25]), abs(areas[True, 0.25] - areas[True, 0.125])
    assert d2 < 0.5 and math.log2(d1 / d2) > 2.7
    u1, u2 = abs(areas[False, 0.5] - areas[False, 0.25]), abs(areas[False, 0.25] - areas[False, 0.125])
    assert u2 > 2 * d2 and math.log2(u1 / u2) < 2.0  # without the events: the irregular order-2-or-less law


def test_tangent_monitor_tracks_the_smallest_eigenvalue_and_proves_its_sign():
    # A 1D Laplacian (eigenvalues 2 - 2 cos(k pi / (n + 1))) shifted down in "time", preconditioned by the LU of
    # the first matrix (stale, as in the solver): the monitor's value is an upper bound of the smallest
    # eigenvalue that follows it within 1e-3 of the spectrum's scale after the start, and turns negative with it.
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = 400
    lap = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csc")
    lowest = 2 - 2 * math.cos(math.pi / (n + 1))
    monitor = twod.TangentMonitor(n)
    stale = spla.splu(lap)
    for _ in range(twod.TANGENT_START_ITERATIONS):
        monitor.update(lap, stale.solve)
    for shift in np.linspace(0.0, 2 * lowest, 9):
        value = monitor.update((lap - shift * sp.identity(n)).tocsc(), stale.solve) * monitor.scale
        exact = lowest - shift
        assert exact - 1e-12 <= value <= exact + 1e-3 * lowest
        assert (value < 0) == (exact < -1e-3 * lowest) or abs(exact) <= 1e-3 * lowest


def test_the_symmetric_circle_stops_at_its_border_loss_through_the_tangent_check():
    # The polar mesh of a circle is exactly axisymmetric: nothing seeds the border modes, which the mode analysis
    # says lose stability at 6.69 h (n = 5-7 within 0.01 h), so the border-speed runaway test never fires and
    # the run would go on to the interior loss of ellipticity (7.5 h). The tangent's smallest eigenvalue changes
    # sign there: measured 6.725 h, n = 6 on this coarse mesh (90 um, 8 radial cells; 6.686 h, n = 6 at the default
    # 60 um and 24 radial cells).
    p = wf.preset("control-fiber")
    ds = wf.simulate2d(p, "circle", t_end=8.0, resolution=90, radial_cells=8, dt_output=0.5, on_breakdown="truncate")
    assert ds.attrs["meshing"] == "polar" and ds.attrs["breakdown_kind"] == "border"
    assert 6.6 < ds.attrs["breakdown_time"] < 6.9 and ds.attrs["breakdown_mode"] in (5, 6, 7)
    assert "border lost stability at t = 6." in ds.attrs["breakdown"]
    assert float(ds.time[-1]) == 6.5  # the last frame before the step in which the check saw it
    radial = wf.simulate(p, t_end=6.5, output_times=ds.time.values)
    assert np.abs(ds.equivalent_radius.values / radial.R.values - 1).max() < 1e-4
    # without the check the same run passes the loss unnoticed
    quiet = wf.simulate2d(p, "circle", t_end=7.0, resolution=90, radial_cells=8, dt_output=0.5, tangent_check=False)
    assert "breakdown" not in quiet.attrs and float(quiet.time[-1]) == 7.0
    with pytest.raises(ParameterError, match="tangent_check"):
        twod.check_options(dict(tangent_check="yes"))
