"""The small-deformation (linearized) radial model and its Maxwell limit (`subsec:Maxwell`).

Linearization. With F_e = I + E and E small (section `subsec:Maxwell`), the planar
stress of `eq:radial_system` becomes linear in the elastic increments
E = diag(e_r, e_th):

    sigma = C e,   C = [[4 mu + 2 eta (1-k)^2,   2 mu + 2 eta k (1-k)],
                        [2 mu + 2 eta k (1-k),   4 mu + 2 eta k^2   ]],   k = k_H,

(the tangent of :func:`woundflow.constitutive.stresses` at F_e = I; H = diag(1-k, k)
as in `eq:radial_system`), and the increments obey dE/dt = grad v - Gamma with
Gamma = gamma I + M sigma, M = [[beta/2 + 2 zeta/3, -(beta/2 + zeta/3)],
[-(beta/2 + zeta/3), beta/2 + 2 zeta/3]] (`eq:GammaD2`). Small deformation also means
the geometry is the reference annulus r0 < r < r_out: equilibrium
d sigma_rr/dr + (sigma_rr - sigma_thth)/r = 0, sigma_rr(r0) = 0, v(r_out) = 0.
Its deviatoric part obeys `eq:anisotropic_maxwell`, and `eq:maxwell_classical` with
tau = 1/(2 mu (beta + zeta)) when eta = 0 or k_H = 1/2.

Closed forms (derived here, see the verification page):

* t = 0 (any eta, k_H; also the exact initial velocity of the nonlinear model, whose
  tangent at F_e = I is C): v0 = gamma r + a r^n + b r^-n, n = sqrt(C22/C11), with a, b
  from sigma_rr'(r0) = 0 and v0(r_out) = 0 (:func:`elastic_velocity`).
* Isotropic plane (eta = 0 or k_H = 1/2; C11 = L + 2 mu, C12 = L): the stress stays of
  Lame form sigma_rr = S (1 - r0^2/r^2), sigma_thth = S (1 + r0^2/r^2), u = A r + B/r, and
      m dS/dt = -(gamma r_out^2 + kappa S),
      m = r_out^2/(2 (L + mu)) + r0^2/(2 mu),  kappa = zeta r_out^2/3 + (beta + zeta) r0^2,
      dA/dt = S'/(2 (L + mu)) + gamma + zeta S/3,  dB/dt = r0^2 (S'/(2 mu) + (beta + zeta) S),
  so S = -(gamma r_out^2/kappa)(1 - exp(-kappa t/m)) (:func:`isotropic_solution`).

Any eta, k_H: :func:`simulate_linear` solves the linear model numerically (linear finite
elements for the displacement, inelastic strain at the element midpoints, exact
matrix-exponential time integration of the resulting linear ODE).
:func:`relaxation` runs the relaxation experiment (grow, then gamma = 0).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import xarray as xr
from scipy.linalg import expm, lu_factor, lu_solve

from woundflow.errors import ParameterError
from woundflow.fields import VARIABLE_UNITS
from woundflow.params import Params
from woundflow.solvers import base
from woundflow.solvers.base import Frame, SolverMethod, Stepper, register_method

__all__ = [
    "elastic_moduli",
    "rearrangement_matrix",
    "is_isotropic",
    "elastic_velocity",
    "isotropic_amplitudes",
    "isotropic_solution",
    "local_relaxation_rates",
    "structural_relaxation_time",
    "simulate_linear",
    "Linear",
    "ClosedFormStepper",
    "FEStepper",
    "linear_dataset",
    "relaxation",
    "maxwell_residual",
]


def elastic_moduli(params: Params) -> np.ndarray:
    """Linearized planar moduli C (2x2), sigma = C (e_r, e_th): tangent of the stresses at F_e = I."""
    mu, eta, k = params.mu, params.eta, params.k_h
    c12 = 2.0 * mu + 2.0 * eta * k * (1.0 - k)
    return np.array([[4.0 * mu + 2.0 * eta * (1.0 - k) ** 2, c12], [c12, 4.0 * mu + 2.0 * eta * k * k]])


def rearrangement_matrix(params: Params) -> np.ndarray:
    """M (2x2) with (gamma_Dr, gamma_Dth) = M (sigma_rr, sigma_thth), `eq:GammaD2`."""
    diag = 0.5 * params.beta + 2.0 * params.zeta / 3.0
    off = -(0.5 * params.beta + params.zeta / 3.0)
    return np.array([[diag, off], [off, diag]])


def is_isotropic(params: Params) -> bool:
    """True when the planar response is isotropic (eta = 0 or k_H = 1/2), `eq:maxwell_classical`."""
    return params.eta == 0.0 or params.k_h == 0.5


def local_relaxation_rates(params: Params) -> np.ndarray:
    """Relaxation rates (1/h) of a clamped material point, eigenvalues of C M (ascending).

    With the strain held (D = 0), d sigma/dt = -C M sigma. In the isotropic case the
    eigenvectors are the deviatoric (1, -1) and isotropic (1, 1) stresses, with rates
    2 mu (beta + zeta) = 1/tau and 2 (L + mu) zeta / 3. Fibers with k_H != 1/2 couple
    the two (the eta term of `eq:anisotropic_maxwell`) and shift both rates.
    """
    return np.sort(np.linalg.eigvals(elastic_moduli(params) @ rearrangement_matrix(params)).real)


def elastic_velocity(params: Params, r: np.ndarray) -> np.ndarray:
    """Closed-form velocity at t = 0 (um/h) for any eta, k_H.

    At F_e = I the stress rate is C (eps_dot(v) - gamma (1, 1)); equilibrium gives
    v0 = gamma r + a r^n + b r^-n with n = sqrt(C22/C11); sigma_rr_dot(r0) = 0 and
    v0(r_out) = 0 fix a, b. This is also the exact initial velocity of the nonlinear model.
    """
    p = params
    C = elastic_moduli(p)
    n = math.sqrt(C[1, 1] / C[0, 0])
    x = np.asarray(r, dtype=float) / p.r_out
    x0 = p.r0 / p.r_out
    # v0 = gamma r + r_out (a x^n + b x^-n); stress rate of a x^n: (C11 n + C12) a x^(n-1) / 1
    lhs = np.array(
        [[(C[0, 0] * n + C[0, 1]) * x0 ** (n - 1.0), (C[0, 1] - C[0, 0] * n) * x0 ** (-n - 1.0)], [1.0, 1.0]]
    )
    a, b = np.linalg.solve(lhs, np.array([0.0, -p.gamma]))
    return p.gamma * np.asarray(r, dtype=float) + p.r_out * (a * x**n + b * x ** (-n))


class IsotropicAmplitudes(NamedTuple):
    """Amplitudes of the isotropic closed form at times t (see the module docstring)."""

    S: np.ndarray  # isotropic stress amplitude (mu)
    S_dot: np.ndarray
    A: np.ndarray  # u = A r + B / r (1, um^2)
    B: np.ndarray
    A_dot: np.ndarray
    B_dot: np.ndarray


def _iso_constants(p: Params) -> tuple[float, float, float]:
    C = elastic_moduli(p)
    lam = C[0, 1]
    k2 = lam + p.mu
    m = p.r_out**2 / (2.0 * k2) + p.r0**2 / (2.0 * p.mu)
    kappa = p.zeta * p.r_out**2 / 3.0 + (p.beta + p.zeta) * p.r0**2
    return k2, m, kappa


def isotropic_amplitudes(params: Params, t: np.ndarray) -> IsotropicAmplitudes:
    """S(t), A(t), B(t) and their rates for growth from rest (eta = 0 or k_H = 1/2).

    Raises:
        ParameterError: The parameters are not isotropic (use :func:`simulate_linear`).
    """
    p = params
    if not is_isotropic(p):
        raise ParameterError(f"the closed form needs eta = 0 or k_h = 0.5, got eta = {p.eta:g}, k_h = {p.k_h:g}")
    t = np.asarray(t, dtype=float)
    k2, m, kappa = _iso_constants(p)
    g, ro2, r02 = p.gamma, p.r_out**2, p.r0**2
    if kappa > 0.0:
        rate = kappa / m
        decay = -np.expm1(-rate * t)  # 1 - e^{-rate t}
        S = -(g * ro2 / kappa) * decay
        int_S = -(g * ro2 / kappa) * (t - decay / rate)
    else:
        S = -g * ro2 * t / m
        int_S = -g * ro2 * t * t / (2.0 * m)
    S_dot = -(g * ro2 + kappa * S) / m
    A = S / (2.0 * k2) + g * t + p.zeta * int_S / 3.0
    B = r02 * (S / (2.0 * p.mu) + (p.beta + p.zeta) * int_S)
    A_dot = S_dot / (2.0 * k2) + g + p.zeta * S / 3.0
    B_dot = r02 * (S_dot / (2.0 * p.mu) + (p.beta + p.zeta) * S)
    return IsotropicAmplitudes(S, S_dot, A, B, A_dot, B_dot)


def structural_relaxation_time(params: Params) -> float:
    """Decay time m/kappa (h) of the stress of the free annulus once gamma = 0 (isotropic case).

    Differs from tau = 1/(2 mu (beta + zeta)) because the traction-free front lets the
    tissue deform while it relaxes (D_D != 0 in `eq:maxwell_classical`).
    """
    k2, m, kappa = _iso_constants(params)
    return math.inf if kappa == 0 else m / kappa


def _dataset(
    time: np.ndarray,
    X: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    e_r: np.ndarray,
    e_th: np.ndarray,
    s_rr: np.ndarray,
    s_tt: np.ndarray,
    params: Params,
    attrs: dict,
    R: np.ndarray | None = None,
) -> xr.Dataset:
    data = {
        "R": ("time", params.r0 + u[:, 0] if R is None else R),
        "r": (("time", "X"), X[None, :] + u),
        "v": (("time", "X"), v),
        "f_er": (("time", "X"), 1.0 + e_r),
        "f_eth": (("time", "X"), 1.0 + e_th),
        "sigma_rr": (("time", "X"), s_rr),
        "sigma_thth": (("time", "X"), s_tt),
        "sigma_iso": (("time", "X"), 0.5 * (s_rr + s_tt)),
        "sigma_dev": (("time", "X"), 0.5 * (s_rr - s_tt)),
    }
    variables = {}
    for name, (dims, values) in data.items():
        unit, meaning = VARIABLE_UNITS[name]
        variables[name] = (dims, np.asarray(values, dtype=float), {"units": unit, "long_name": meaning})
    variables["u"] = (("time", "X"), u, {"units": "um", "long_name": "displacement r - X (linear theory)"})
    ds = xr.Dataset(
        variables,
        coords={
            "time": ("time", np.asarray(time, float), {"units": "h", "long_name": "time"}),
            "X": ("X", X, {"units": "um", "long_name": "reference radius"}),
        },
    )
    ds.attrs.update(params.as_attrs())
    ds.attrs["tau"] = params.relaxation_time
    ds.attrs.update(attrs)
    return ds


def _closed_form_frame(p: Params, X: np.ndarray, t: float) -> Frame:
    """(r, v, f_er, f_eth) of the isotropic closed form at time t on the radii X."""
    amp = isotropic_amplitudes(p, np.array([t]))
    k2, _, _ = _iso_constants(p)
    S, T = amp.S[0], amp.S[0] * p.r0**2
    u = amp.A[0] * X + amp.B[0] / X
    v = amp.A_dot[0] * X + amp.B_dot[0] / X
    e_r = 0.5 * (S / k2 - T / (p.mu * X**2))
    e_th = 0.5 * (S / k2 + T / (p.mu * X**2))
    return X + u, v, 1.0 + e_r, 1.0 + e_th


class ClosedFormStepper(Stepper):
    """The isotropic closed form (eta = 0 or k_H = 1/2) as a stepper: no state but the time."""

    state_checks = False  # linearized fields (R may pass 0): not the nonlinear model's states

    def __init__(self, params: Params, X: np.ndarray | None = None):
        if not is_isotropic(params):
            raise ParameterError(
                f"the closed form needs eta = 0 or k_h = 0.5, got eta = {params.eta:g}, k_h = {params.k_h:g}"
            )
        self.params = params
        self.X = np.linspace(params.r0, params.r_out, 201) if X is None else np.asarray(X, dtype=float)
        self._t = 0.0

    @property
    def t(self) -> float:
        return self._t

    @property
    def R(self) -> float:
        return float(_closed_form_frame(self.params, self.X[:1], self._t)[0][0])

    def advance(self, t_target: float) -> bool:
        self._t = float(t_target)
        return False  # linear theory has no closure

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return _closed_form_frame(self.params, self.X, self._t)

    def outcomes(self) -> dict[str, Any]:
        return _NO_OUTCOMES


_NO_OUTCOMES: dict[str, Any] = {
    "closure_time": math.nan,
    "onset_time": math.nan,
    "onset_X": math.nan,
    "onset_radius": math.nan,
    "n_steps": 0,
}


def isotropic_solution(
    params: Params, t_end: float = 48.0, *, X=None, output_times=None, dt_output: float = 0.5
) -> xr.Dataset:
    """Closed-form linear solution for eta = 0 or k_H = 1/2 (see the module docstring).

    Args:
        params: Model parameters (isotropic plane, no border tension).
        t_end: Final time (h).
        X: Reference radii (um); default 201 points from r0 to r_out.
        output_times: Output times (h); default every ``dt_output``.
        dt_output: Output spacing (h).

    Returns:
        Dataset (time, X) with R, r, v, f_er = 1 + e_r, f_eth = 1 + e_th, stresses, u.
    """
    _check_closed_form(params)
    raw = base.run_stepper(ClosedFormStepper(params, X), base.output_times(t_end, output_times, dt_output), t_end)
    return linear_dataset(params, raw, {"solver": "linear", "scheme": "closed-form"})


def _check_closed_form(params: Params) -> None:
    """The closed form has a traction-free front and linear fibers.

    Raises:
        ParameterError: A border tension or tension-only fibers.
    """
    _check_linearizable(params)
    if params.border_tension > 0.0:
        raise ParameterError("the closed form has a traction-free front; with border_tension > 0 use scheme='fe'")


def _closed_form_applies(params: Params, scheme: str) -> bool:
    return scheme == "closed-form" or (scheme == "auto" and is_isotropic(params) and params.border_tension == 0.0)


def _check_linearizable(params: Params) -> None:
    """The linear model needs a stress that is linear in the strain near F_e = I.

    Raises:
        ParameterError: Tension-only fibers (eta > 0): eta/4 <I_k - 1>_+^2 has no second
            derivative at F_e = I (the linearized fiber is bimodular), so there is no
            linear model; the nonlinear solvers honour that law.
    """
    if params.tension_only and params.eta > 0.0:
        raise ParameterError(
            "the linear model has no tension-only fibers: eta/4 <I_k - 1>_+^2 is not twice differentiable at "
            "F_e = I (fibers stiffen only in tension, a bimodular response); use fiber_law='paper', eta = 0, "
            "or a nonlinear method (lagrangian, eulerian)"
        )


class _FEModel:
    """Linear FE discretization of the small-deformation annulus.

    Displacement u on the nodes (linear elements), inelastic strain g = (g_r, g_th) and
    stress at the element midpoints (one-point quadrature). sigma = C (B u - g); the
    equilibrium B^T W sigma = 0 holds on the free nodes.
    """

    def __init__(self, params: Params, n_cells: int, grading: float):
        p = params
        xi = np.linspace(0.0, 1.0, n_cells + 1)
        c = math.log(grading)
        s = xi if c == 0.0 else np.expm1(c * xi) / math.expm1(c)
        self.X = p.r0 + (p.r_out - p.r0) * s
        self.X[0], self.X[-1] = p.r0, p.r_out
        h = np.diff(self.X)
        rc = 0.5 * (self.X[1:] + self.X[:-1])
        ne, nn = n_cells, n_cells + 1
        B = np.zeros((2 * ne, nn))
        idx = np.arange(ne)
        B[idx, idx], B[idx, idx + 1] = -1.0 / h, 1.0 / h
        B[ne + idx, idx] = B[ne + idx, idx + 1] = 0.5 / rc
        self.B = B
        self.C = np.kron(elastic_moduli(p), np.eye(ne))
        self.M = np.kron(rearrangement_matrix(p), np.eye(ne))
        self.W = np.concatenate((rc * h, rc * h))
        self.K = B.T @ (self.W[:, None] * (self.C @ B))
        self.G = B.T @ (self.W[:, None] * self.C)  # K u = G g + load
        # The border tension's load on the front node: the weak form's boundary term
        # -r0 sigma_rr(r0) w(r0) with sigma_rr(r0) = tau / r0 (small deformation: R = r0).
        self.load = np.zeros(nn)
        self.load[0] = -p.border_tension
        self.ne, self.nn = ne, nn

    def operators(self, held_front: bool):
        """(U, lift, u_load) with u = U g + lift * u_front + u_load for the given front condition.

        ``u_load`` is the displacement by the border tension (zero with a held front).
        """
        free = np.arange(1 if held_front else 0, self.nn - 1)
        U = np.zeros((self.nn, 2 * self.ne))
        lu = lu_factor(self.K[np.ix_(free, free)])
        U[free] = lu_solve(lu, self.G[free])
        lift = np.zeros(self.nn)
        u_load = np.zeros(self.nn)
        if held_front:
            lift[0] = 1.0
            lift[free] = lu_solve(lu, -self.K[free, 0])
        else:
            u_load[free] = lu_solve(lu, self.load[free])
        return U, lift, u_load

    def stress(self, u: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self.C @ (self.B @ u - g)


def _to_nodes(values: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Element-midpoint values (..., ne) to nodes: linear interpolation, linear extrapolation at ends."""
    xc = 0.5 * (X[1:] + X[:-1])
    out = np.empty(values.shape[:-1] + (X.size,))
    w = (X[1:-1] - xc[:-1]) / (xc[1:] - xc[:-1])
    out[..., 1:-1] = (1 - w) * values[..., :-1] + w * values[..., 1:]
    for end, (i0, i1) in ((0, (0, 1)), (-1, (-1, -2))):
        slope = (values[..., i1] - values[..., i0]) / (xc[i1] - xc[i0])
        out[..., end] = values[..., i0] + slope * (X[end] - xc[i0])
    return out


class FEStepper(Stepper):
    """The FE linear model (:class:`_FEModel`) as a stepper, exact in time.

    The state is the inelastic strain g at the element midpoints (and the front
    displacement held in a phase with a fixed front); in each phase (t_start, gamma,
    held_front) g obeys the linear ODE g' = A g + c, advanced by the matrix exponential.
    """

    state_checks = False  # linearized fields (R may pass 0): not the nonlinear model's states

    def __init__(self, params: Params, n_cells: int, grading: float, phases: list[tuple[float, float, bool]]):
        _check_linearizable(params)
        self.params = params
        self.fe = _FEModel(params, n_cells, grading)
        self.X = self.fe.X
        self.phases = phases
        self.g = np.zeros(2 * self.fe.ne)
        self.u_front = 0.0
        self._t = 0.0
        self._enter_phase(0)

    def _enter_phase(self, index: int) -> None:
        fe, ne2 = self.fe, 2 * self.fe.ne
        _, gamma, held = self.phases[index]
        self.phase = index
        self.U, self.lift, self.u_load = fe.operators(held)
        # g_dot = A g + c, with u = U g + lift u_front + u_load (u_load: the border tension's)
        S_op = fe.C @ (fe.B @ self.U - np.eye(ne2))
        s_lift = fe.C @ (fe.B @ (self.lift * self.u_front + self.u_load))
        self.A = fe.M @ S_op
        self.c = fe.M @ s_lift + gamma * np.ones(ne2)
        self.aug = np.zeros((ne2 + 1, ne2 + 1))
        self.aug[:ne2, :ne2] = self.A
        self.aug[:ne2, -1] = self.c
        self.cache: dict[float, np.ndarray] = {}

    def _evolve(self, t_new: float) -> None:
        if t_new > self._t:
            key = round(t_new - self._t, 12)
            if key not in self.cache:
                self.cache[key] = expm(self.aug * (t_new - self._t))
            self.g = (self.cache[key] @ np.append(self.g, 1.0))[:-1]
            self._t = float(t_new)

    @property
    def t(self) -> float:
        return self._t

    @property
    def R(self) -> float:
        return float(self.X[0] + self._displacement()[0])

    def _displacement(self) -> np.ndarray:
        return self.U @ self.g + self.lift * self.u_front + self.u_load

    def advance(self, t_target: float) -> bool:
        # A frame at a phase start still belongs to the phase before (its velocity included).
        while self.phase + 1 < len(self.phases) and self.phases[self.phase + 1][0] < t_target - 1e-12:
            self._evolve(self.phases[self.phase + 1][0])
            self.u_front = float(self._displacement()[0])
            self._enter_phase(self.phase + 1)
        self._evolve(t_target)
        return False  # linear theory has no closure

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        fe, X = self.fe, self.X
        u = self._displacement()
        v = self.U @ (self.A @ self.g + self.c)
        e = np.linalg.solve(elastic_moduli(self.params), fe.stress(u, self.g).reshape(2, -1))
        return X + u, v, 1.0 + _to_nodes(e[0], X), 1.0 + _to_nodes(e[1], X)

    def outcomes(self) -> dict[str, Any]:
        return _NO_OUTCOMES


def linear_dataset(params: Params, raw: base.RawRun, attrs: dict) -> xr.Dataset:
    """Dataset of a linear run: the fields of the linear theory (stress C e, displacement u)."""
    e_r, e_th = raw.f_er - 1.0, raw.f_eth - 1.0
    C = elastic_moduli(params)
    s_rr = C[0, 0] * e_r + C[0, 1] * e_th
    s_tt = C[1, 0] * e_r + C[1, 1] * e_th
    u = raw.r - raw.X[None, :]
    return _dataset(raw.time, raw.X, u, raw.v, e_r, e_th, s_rr, s_tt, params, attrs, raw.r[:, 0])


@register_method
class Linear(SolverMethod):
    """The linearized model on the reference annulus (no closure: R(t) = r0 + u(r0, t)).

    Options: ``scheme`` (``"closed-form"``: eta = 0 or k_H = 1/2 only; ``"fe"``: finite
    elements, any parameters; ``"auto"``: the closed form when it applies), ``n_cells`` and
    ``grading`` of the FE mesh (elements, largest/smallest element ratio).
    """

    name = "linear"
    options = {"scheme": "auto", "n_cells": 200, "grading": 4.0}

    def check(self, options: dict[str, Any]) -> dict[str, Any]:
        if options["scheme"] not in ("auto", "closed-form", "fe"):
            raise ParameterError(
                f"unknown linear scheme {options['scheme']!r} (option scheme; the method of simulate_linear); "
                "choose 'auto', 'closed-form' or 'fe'"
            )
        if int(options["n_cells"]) != options["n_cells"] or options["n_cells"] < 4:
            raise ParameterError(f"n_cells must be an integer >= 4, got {options['n_cells']!r}")
        if not (options["grading"] >= 1.0):
            raise ParameterError(f"grading must be >= 1, got {options['grading']!r}")
        return {**options, "n_cells": int(options["n_cells"]), "grading": float(options["grading"])}

    def start(self, params: Params, t_end: float, options: dict[str, Any]) -> Stepper:
        if _closed_form_applies(params, options["scheme"]):
            _check_closed_form(params)
            return ClosedFormStepper(params)
        return FEStepper(params, options["n_cells"], options["grading"], [(0.0, params.gamma, False)])

    def fields(self, params: Params, raw: base.RawRun, attrs: dict[str, Any]) -> xr.Dataset:
        closed_form = _closed_form_applies(params, attrs["scheme"])
        return linear_dataset(params, raw, {**attrs, "scheme": "closed-form" if closed_form else "fe"})


def simulate_linear(
    params: Params,
    t_end: float = 48.0,
    *,
    method: str = "auto",
    n_cells: int = 200,
    grading: float = 4.0,
    output_times=None,
    dt_output: float = 0.5,
) -> xr.Dataset:
    """Solve the linearized model (growth from rest, free front) on the reference annulus.

    ``woundflow.simulate(params, t_end, method="linear", scheme=method, ...)``.

    Args:
        params: Model parameters.
        t_end: Final time (h). Linear theory has no closure: R(t) = r0 + u(r0, t).
        method: ``"closed-form"`` (eta = 0 or k_H = 1/2, no border tension), ``"fe"`` (finite
            elements, any parameters; a border tension loads the front node) or ``"auto"``
            (closed form when it applies). Tension-only fibers have no linearization
            (ParameterError).
        n_cells, grading: FE mesh (elements, largest/smallest element ratio).
        output_times, dt_output: Output times (h), default every ``dt_output``.

    Returns:
        Dataset (time, X) with R, r, v, f_er = 1 + e_r, f_eth = 1 + e_th, sigma_rr,
        sigma_thth, sigma_iso, sigma_dev and the displacement u; attrs carry tau.
    """
    return base.simulate(
        params,
        t_end,
        method="linear",
        scheme=method,
        n_cells=n_cells,
        grading=grading,
        output_times=output_times,
        dt_output=dt_output,
    )


def relaxation(
    params: Params,
    t_grow: float = 12.0,
    t_relax: float = 36.0,
    *,
    hold_front: bool = True,
    n_cells: int = 200,
    grading: float = 4.0,
    dt_output: float = 0.25,
) -> xr.Dataset:
    """Relaxation experiment of the linear model: grow for ``t_grow``, then gamma = 0.

    During growth the front is traction-free. Afterwards either the front is held
    (``hold_front=True``: v(r0) = 0, the edge is arrested as in a classical
    stress-relaxation test, so that in the isotropic case D_D = 0 and sigma_dev decays
    as exp(-t/tau), `eq:maxwell_classical`) or it stays free (the tissue keeps
    deforming, and the stress decays with :func:`structural_relaxation_time`).

    Returns:
        Dataset as :func:`simulate_linear` over 0..t_grow + t_relax, with attrs
        ``t_grow``, ``tau``, ``hold_front`` and ``relaxation_time_fit``: the decay time
        of sigma_dev at the front fitted over the relaxation phase.
    """
    if not (t_grow > 0 and t_relax > 0):
        raise ParameterError(f"t_grow and t_relax must be > 0 h, got {t_grow!r}, {t_relax!r}")
    t_end = t_grow + t_relax
    n = int(round(t_end / dt_output))
    times = np.unique(np.concatenate((np.linspace(0.0, t_end, n + 1), [t_grow])))
    phases = [(0.0, params.gamma, False), (t_grow, 0.0, bool(hold_front))]
    raw = base.run_stepper(FEStepper(params, int(n_cells), float(grading), phases), times, t_end)
    attrs = {"solver": "linear", "scheme": "fe", "n_cells": int(n_cells), "grading": float(grading)}
    ds = linear_dataset(params, raw, attrs)
    ds.attrs.update(t_grow=float(t_grow), hold_front=int(bool(hold_front)))
    after = ds.sel(time=slice(t_grow, None))
    dev = np.abs(after["sigma_dev"].isel(X=0).values)
    tt = after["time"].values - t_grow
    ok = dev > 1e-12 * max(dev.max(), 1e-300)
    if ok.sum() >= 2 and dev[0] > 0:
        slope = np.polyfit(tt[ok], np.log(dev[ok]), 1)[0]
        ds.attrs["relaxation_time_fit"] = float(-1.0 / slope) if slope < 0 else math.inf
    else:
        ds.attrs["relaxation_time_fit"] = math.nan
    return ds


def maxwell_residual(ds: xr.Dataset, params: Params) -> xr.DataArray:
    """Residual of `eq:anisotropic_maxwell` (rr component) along a linear solution.

    d sigma_dev/dt + 2 mu (beta + zeta) sigma_dev - mu (dv/dr - v/r)
    - 2 eta (1/2 - k_H) ((1 - k_H) de_r/dt + k_H de_th/dt), with
    de/dt = (dv/dr, v/r) - gamma - M sigma. Time derivatives by second-order finite
    differences in time, space derivatives along X; zero up to discretization error.
    """
    p = params
    t = ds["time"].values
    X = ds["X"].values
    v = ds["v"].values
    dv = np.gradient(v, X, axis=1, edge_order=2)
    s_rr, s_tt = ds["sigma_rr"].values, ds["sigma_thth"].values
    dev = 0.5 * (s_rr - s_tt)
    ddev = np.gradient(dev, t, axis=0, edge_order=2)
    M = rearrangement_matrix(p)
    g_r = M[0, 0] * s_rr + M[0, 1] * s_tt
    g_t = M[1, 0] * s_rr + M[1, 1] * s_tt
    gamma = np.full(t.shape, p.gamma)
    if "t_grow" in ds.attrs:
        gamma = np.where(t < ds.attrs["t_grow"], p.gamma, 0.0)
    e_r_dot = dv - gamma[:, None] - g_r
    e_t_dot = v / X[None, :] - gamma[:, None] - g_t
    res = (
        ddev
        + 2.0 * p.mu * (p.beta + p.zeta) * dev
        - p.mu * (dv - v / X[None, :])
        - 2.0 * p.eta * (0.5 - p.k_h) * ((1.0 - p.k_h) * e_r_dot + p.k_h * e_t_dot)
    )
    return xr.DataArray(res, coords={"time": t, "X": X}, dims=("time", "X"), name="maxwell_residual")
