"""The test double woundflow.testing.StandInOutcomes does what its docstring says."""

from __future__ import annotations

import math

import pytest

from woundflow.errors import SolverError
from woundflow.testing import StandInOutcomes


def test_stand_in_follows_its_documented_formula():
    point = {"beta": 0.02, "gamma": 0.016, "eta": 50.0, "k_h": 0.6, "zeta": 0.01}
    out = StandInOutcomes()(point)
    closure = 20.0 / (0.016 * (1.0 + 10.0 * 0.02)) * (1.0 + 50.0 / 200.0) / 100.0
    onset = closure * (0.5 + 0.6 / 4.0) + math.sin(0.01)
    assert out == {"closure_time": closure, "onset_time": onset, "onset_ratio": onset / closure}


def test_stand_in_fails_where_told():
    with pytest.raises(SolverError, match="beta=0.03"):
        StandInOutcomes(fail_beta=0.03)({"beta": 0.03, "gamma": 0.02, "eta": 0.0, "k_h": 0.5, "zeta": 0.0})
