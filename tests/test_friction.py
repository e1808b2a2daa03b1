"""The friction law: phi, its inverse, Gamma and the quasi-static characteristic (eqs. 5a, 5b, 7c)."""

import math

import numpy as np
import pytest

from railgrip_core.model.lewandowski import gamma, phi, phi_inverse, phi_scalar, quasi_static_force
from railgrip_core.model.params import load_params_file

T0, T01, V0S = 22000.0, 13200.0, 5.0


def test_phi_limits_and_sign():
    assert phi(1e-12, T0, T01, V0S) == pytest.approx(T0)
    assert phi(1e6, T0, T01, V0S) == pytest.approx(T01)
    assert phi(-3.0, T0, T01, V0S) == -phi(3.0, T0, T01, V0S)
    assert phi(0.0, T0, T01, V0S) == 0.0
    v = np.linspace(0.001, 50, 500)
    assert np.all(np.diff(phi(v, T0, T01, V0S)) < 0), "falling friction must fall"


def test_phi_inverse_round_trip():
    v = np.concatenate([-np.logspace(-6, 1.8, 200), np.logspace(-6, 1.8, 200)])
    back = phi_inverse(phi(v, T0, T01, V0S), T0, T01, V0S)
    np.testing.assert_allclose(back, v, rtol=1e-8, atol=1e-12)
    t = np.linspace(T01 + 1.0, T0 - 1e-3, 300)  # at T0 itself phi^-1 = 0, where the law is the set Gamma(0)
    np.testing.assert_allclose(phi(phi_inverse(t, T0, T01, V0S), T0, T01, V0S), t, rtol=1e-12)


def test_phi_inverse_outside_its_domain_raises():
    for bad in (T01, T0 + 1.0, 0.0):
        with pytest.raises(ValueError):
            phi_inverse(bad, T0, T01, V0S)
    with pytest.raises(ValueError, match="Coulomb"):
        phi_inverse(T0, T0, T0, V0S)


def test_gamma_is_the_set_of_eq_5a():
    assert gamma(0.0, T0, T01, V0S) == (-T0, T0)
    lo, hi = gamma(2.0, T0, T01, V0S)
    assert lo == hi == phi_scalar(2.0, T0, T01, V0S)


def test_quasi_static_characteristic_has_fig1_shape():
    p = load_params_file("config/emu_bo2222bo.yaml")
    V = 20.0  # rolling speed r*omega + v [m/s]
    knee = p.creep_alpha * V * T0  # end of the creep line [m/s]
    vs = np.linspace(0.0, 5.0, 2001)
    t = quasi_static_force(vs, V, p)
    below = vs <= knee
    np.testing.assert_allclose(t[below], vs[below] / (p.creep_alpha * V), rtol=1e-12)  # tangent "a"
    assert t.max() == pytest.approx(T0, rel=1e-3)
    assert np.all(np.diff(t[vs > knee * 1.01]) < 0), "beyond the peak the characteristic falls"
    # and each point satisfies the steady state of (7c): v_s = alpha V T + phi^-1(T)
    beyond = (vs > knee * 1.01)
    resid = p.creep_alpha * V * t[beyond] + phi_inverse(t[beyond], T0, T01, V0S) - vs[beyond]
    assert np.max(np.abs(resid)) < 1e-9
