"""Energy bookkeeping (`eq:Ewdynamic`): measured orders 1.8 (balance) and 1.9 (planar power)
over 48 -> 96 -> 192 cells for treated-fiber to 20 h (errors 7.0e-4, 2.0e-4, 6.6e-5)."""

import numpy as np
import pytest

import woundflow as wf
from woundflow.analysis.energy import energy_budget


@pytest.fixture(scope="module")
def budgets():
    p = wf.preset("treated-fiber")
    return {n: energy_budget(wf.simulate(p, t_end=20.0, n_cells=n, dt_output=0.2, tol=1e-8)) for n in (48, 96, 192)}


def test_energy_balance_closes_and_converges(budgets):
    errors, planar = [], []
    for _n, e in budgets.items():
        change = (e["elastic_energy"] - e["elastic_energy"][0]).values
        errors.append(np.abs(change - e["energy_from_rates"].values).max() / np.abs(change).max())
        planar.append(np.abs(e["planar_stress_power"] / e["planar_stress_power_scale"]).values[1:].max())
        assert np.all(e["dissipation_power"].values >= 0.0)
    assert errors[1] < 5e-4 and planar[1] < 1e-3
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.5), orders
    orders = np.log2(np.array(planar[:-1]) / np.array(planar[1:]))
    assert np.all(orders > 1.5), orders


def test_energy_grows_from_zero(budgets):
    e = budgets[96]
    assert e["elastic_energy"].values[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(e["elastic_energy"].values[:10]) > 0)
