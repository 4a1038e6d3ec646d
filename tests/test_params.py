import math

import pytest

import woundflow as wf
from woundflow.params import parse_assignment


def test_presets_match_conventions():
    p = wf.preset("control-fiber")
    assert (p.beta, p.zeta, p.eta, p.k_h, p.gamma) == (0.03, 0.015, 50.0, 0.6, 0.016)
    assert (p.mu, p.r0, p.r_out) == (1.0, 850.0, 1700.0)
    assert p.closure_radius_um == pytest.approx(0.05 * 850.0)
    assert set(wf.PRESETS) == {"control-fiber", "treated-fiber", "control-nofiber", "treated-nofiber", "reference"}


@pytest.mark.parametrize(
    "change, name",
    [
        (dict(beta=-0.01), "beta"),
        (dict(zeta=-1e-9), "zeta"),
        (dict(eta=-1), "eta"),
        (dict(k_h=1.01), "k_h"),
        (dict(k_h=-0.1), "k_h"),
        (dict(mu=0.0), "mu"),
        (dict(mu=-2.0), "mu"),
        (dict(r_out=850.0), "r_out"),
        (dict(r_out=100.0), "r_out"),
        (dict(closure_radius=0.0), "closure_radius"),
        (dict(closure_radius=850.0), "closure_radius"),
        (dict(gamma=math.nan), "gamma"),
        (dict(beta=math.inf), "beta"),
        (dict(r0=math.nan), "r0"),
        (dict(eta="lots"), "eta"),
    ],
)
def test_invalid_values_name_the_parameter(change, name):
    with pytest.raises(wf.ParameterError, match=name):
        wf.preset("reference", **change)


def test_error_states_the_range():
    with pytest.raises(wf.ParameterError, match=r"\[0, 1\]"):
        wf.preset("reference", k_h=2)


def test_replace_validates_and_is_a_copy():
    p = wf.preset("reference")
    q = p.replace(beta=0.02)
    assert q.beta == 0.02 and p.beta == 0.01
    with pytest.raises(wf.ParameterError):
        p.replace(beta=-1)


def test_unknown_preset_and_parameter():
    with pytest.raises(wf.ParameterError, match="unknown preset"):
        wf.preset("nope")
    with pytest.raises(wf.ParameterError, match="unknown parameter"):
        wf.preset("reference", bta=0.1)


def test_relaxation_time():
    p = wf.preset("reference")
    assert p.relaxation_time == pytest.approx(1 / (2 * (0.01 + 0.015)))
    assert math.isinf(wf.preset("treated-nofiber").relaxation_time)


def test_parse_assignment():
    assert parse_assignment("beta=0.02") == ("beta", 0.02)
    for bad in ("beta", "=1", "foo=1", "beta=x"):
        with pytest.raises(wf.ParameterError):
            parse_assignment(bad)
