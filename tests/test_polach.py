"""Polach's creep-force law (railgrip_core.model.polach): the curve against the formula computed independently, its
closed-form limits (small creep, the peak of the adhesion term), the presets, and the checks of its constants.

The denominator of the adhesion term is 1 + (k_A eps)^2.  Open Rails writes 1 + k_A eps^2; with k_A = 1 (the
dry set) the two agree, with the wet set's k_A = 0.3 they differ by far more than the tolerance here.
"""

import math

import numpy as np
import pytest

from railgrip_core.model.contact import contact_from_mapping, contact_law, known_laws
from railgrip_core.errors import ParameterError, ScenarioError
from railgrip_core.model.params import POLACH_SETS, load_params_file
from railgrip_core.model.plant import Plant
from railgrip_core.model.vehicle import Vehicle, Wheelset
from railgrip_core.model.polach import (PRESETS, MIN_SPEED, Polach, PolachConstants, contact_stiffness,
                                        creep_force_rates, polach_constants, polach_force, polach_friction)

PARAMS = load_params_file("config/emu_bo2222bo.yaml")
Q = PARAMS.wheel_load
# Wheel and rail of the examples: steel G = 8.1e10 Pa, Kalker's c11 = 4.12 (a/b = 1, Poisson 0.25), a = b = 6 mm.
AXES = [6e-3, 6e-3]
C = contact_stiffness(8.1e10, 4.12, AXES[0])
WET = polach_constants({"preset": "wet", "contact_stiffness": C, "semi_axes": AXES})
DRY = polach_constants({"preset": "dry", "contact_stiffness": C, "semi_axes": AXES})


def by_the_formula(s, w, q, mu0, A, B, kA, kS, c, a, b, denominator="polach"):
    """The issue's three lines, written out once more for one scalar (no code shared with the module)."""
    mu = mu0 * ((1 - A) * math.exp(-B * abs(w)) + A)
    eps = (2 / 3) * (c * math.pi * a * a * b) / (q * mu) * s
    den = 1 + (kA * eps) ** 2 if denominator == "polach" else 1 + kA * eps ** 2
    return (2 * q * mu / math.pi) * (kA * eps / den + math.atan(kS * eps))


@pytest.mark.parametrize("name", ["dry", "wet"])
def test_the_curve_is_the_formula(name):
    c = {"dry": DRY, "wet": WET}[name]
    v = 20.0
    for s in [1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.5, -2e-3]:
        w = s * v
        want = by_the_formula(s, w, Q, c.friction_coefficient, c.friction_ratio, c.friction_decay,
                              c.adhesion_reduction, c.slip_reduction, c.contact_stiffness, *c.semi_axes)
        assert polach_force(s, w, Q, c) == pytest.approx(want, rel=1e-13)
    s = np.array([1e-4, 1e-3, 1e-2])
    assert polach_force(s, s * v, Q, c) == pytest.approx([polach_force(x, x * v, Q, c) for x in s], rel=1e-15)


def test_the_wet_set_tells_the_denominators_apart():
    """Near the wet curve's peak (eps ~ 1/k_A) the Open Rails variant is off by tens of per cent."""
    c = WET
    args = (c.friction_coefficient, c.friction_ratio, c.friction_decay, c.adhesion_reduction, c.slip_reduction,
            c.contact_stiffness, *c.semi_axes)
    eps_per_s = c.kappa / (Q * c.friction_coefficient)
    for eps in (1.0, 1.0 / c.adhesion_reduction, 10.0):
        s = eps / eps_per_s
        ours = polach_force(s, 0.0, Q, c)
        assert ours == pytest.approx(by_the_formula(s, 0.0, Q, *args), rel=1e-13)
        other = by_the_formula(s, 0.0, Q, *args, denominator="open rails")
        assert abs(ours - other) > 0.05 * ours


def test_the_adhesion_term_peaks_at_k_A_eps_one():
    """With k_S = 0 and B = 0 (mu = mu0), F = (2 Q mu0 / pi) x / (1 + x^2), x = k_A eps: its maximum is
    Q mu0 / pi at x = 1 (the variant 1 + k_A eps^2 would peak at eps = 1/sqrt(k_A) with Q mu0 sqrt(k_A)/pi)."""
    c = polach_constants({"preset": "wet", "friction_decay": 0.0, "slip_reduction": 0.0, "contact_stiffness": C,
                          "semi_axes": AXES})
    eps_per_s = c.kappa / (Q * c.friction_coefficient)
    s_peak = 1.0 / (c.adhesion_reduction * eps_per_s)
    s = s_peak * np.linspace(0.5, 1.5, 20001)
    f = polach_force(s, 0.0, Q, c)
    assert s[np.argmax(f)] == pytest.approx(s_peak, rel=1e-4)
    assert f.max() == pytest.approx(Q * c.friction_coefficient / math.pi, rel=1e-12)


@pytest.mark.parametrize("name", ["dry", "wet"])
def test_small_creep_is_kalkers_linear_slope(name):
    """F / s -> (4/3)(k_A + k_S) C a^2 b as s -> 0, with an O(s^2) remainder (F is odd in s)."""
    c = {"dry": DRY, "wet": WET}[name]
    a, b = c.semi_axes
    slope = 4 / 3 * (c.adhesion_reduction + c.slip_reduction) * c.contact_stiffness * a * a * b
    assert c.kalker_slope == pytest.approx(slope, rel=1e-15)
    errs = [abs(polach_force(s, 0.0, Q, c) / s / slope - 1.0) for s in (1e-6, 1e-7)]
    assert errs[1] < 1e-9 and errs[0] / errs[1] == pytest.approx(100.0, rel=0.05)


def test_the_kalker_slope_with_no_reduction_is_G_a_b_c11():
    c = polach_constants({"preset": "dry", "adhesion_reduction": 1.0, "slip_reduction": 1.0,
                          "contact_stiffness": C, "semi_axes": AXES})
    assert c.kalker_slope == pytest.approx(8.1e10 * AXES[0] * AXES[1] * 4.12, rel=1e-14)


def test_the_friction_falls_from_mu0_to_A_mu0():
    mu0, A, B = POLACH_SETS["dry"]
    assert polach_friction(0.0, mu0, A, B) == mu0
    assert polach_friction(1e6, mu0, A, B) == pytest.approx(A * mu0, rel=1e-15)
    assert polach_friction(-2.0, mu0, A, B) == polach_friction(2.0, mu0, A, B) == pytest.approx(
        mu0 * ((1 - A) * math.exp(-2 * B) + A), rel=1e-15)


def test_the_presets_are_polachs_table():
    for name, (mu0, A, B) in POLACH_SETS.items():
        assert (PRESETS[name]["friction_coefficient"], PRESETS[name]["friction_ratio"],
                PRESETS[name]["friction_decay"]) == (mu0, A, B)
    assert (PRESETS["dry"]["adhesion_reduction"], PRESETS["dry"]["slip_reduction"]) == (1.0, 0.4)
    assert (PRESETS["wet"]["adhesion_reduction"], PRESETS["wet"]["slip_reduction"]) == (0.3, 0.1)
    # explicit keys override the preset's
    assert polach_constants({**WET.as_dict(), "preset": "dry"}) == WET


def test_the_rates_are_the_derivatives_of_the_force():
    """creep_force_rates (the step's hot path) is the law, and its dF/dw, dF/dv are its derivatives."""
    c = WET
    p0 = c.friction_coefficient * Q
    args = (p0, c.friction_ratio * p0, c.friction_decay, c.adhesion_reduction, c.slip_reduction, c.kappa)
    for w, v in [(0.01, 10.0), (0.3, 10.0), (-0.05, 3.0), (0.02, 0.05), (1.5, 40.0)]:
        F, Fw, Fv = creep_force_rates(w, v, *args)
        assert F == pytest.approx(polach_force(w / max(abs(v), MIN_SPEED), w, Q, c), rel=1e-13)
        hw, hv = 1e-6 * max(abs(w), 1e-3), 1e-6 * abs(v)
        num_w = (creep_force_rates(w + hw, v, *args)[0] - creep_force_rates(w - hw, v, *args)[0]) / (2 * hw)
        assert Fw == pytest.approx(num_w, rel=1e-6)
        if abs(v) > MIN_SPEED:
            num_v = (creep_force_rates(w, v + hv, *args)[0] - creep_force_rates(w, v - hv, *args)[0]) / (2 * hv)
            assert Fv == pytest.approx(num_v, rel=1e-6, abs=1e-9 * abs(Fw))
        else:
            assert Fv == 0.0


def test_the_grip_is_mu0_Q_and_A_mu0_Q():
    """prepare fills T0 = mu0 Q and T01 = A T0 into each axle's parameters (idempotent), and the grip reads them."""
    law = Polach((WET, DRY))
    veh = law.prepare(Vehicle(2 * PARAMS.mass, (Wheelset(PARAMS), Wheelset(PARAMS.replace(wheel_load=2 * Q), 2.5))))
    assert law.grip(veh.axles[0].params) == (0.30 * Q, 0.4 * 0.30 * Q)
    assert law.grip(veh.axles[1].params) == (0.55 * (2 * Q), 0.4 * (0.55 * (2 * Q)))
    assert law.prepare(veh) == veh
    with pytest.raises(ValueError, match="constants for 2 axles"):
        law.prepare(Vehicle.single(PARAMS))
    assert law.regrip(1234.0, (1.0, 0.5), 7e-7) == (1234.0, 0.0, 0)


# --- bad input ---------------------------------------------------------------------------------------------------

GOOD = {"model": "polach", "preset": "dry", "contact_stiffness": C, "semi_axes": AXES}


@pytest.mark.parametrize("change, field", [
    ({"friction_coefficient": 0.0}, "contact.friction_coefficient"),
    ({"friction_coefficient": -0.1}, "contact.friction_coefficient"),
    ({"friction_ratio": 1.2}, "contact.friction_ratio"),
    ({"friction_ratio": -0.01}, "contact.friction_ratio"),
    ({"friction_decay": -1.0}, "contact.friction_decay"),
    ({"adhesion_reduction": -1.0}, "contact.adhesion_reduction"),
    ({"slip_reduction": -1.0}, "contact.slip_reduction"),
    ({"contact_stiffness": -1.0}, "contact.contact_stiffness"),
    ({"semi_axes": [-1e-3, 6e-3]}, "contact.semi_axes"),
    ({"semi_axes": [6e-3, -1e-3]}, "contact.semi_axes"),
    ({"semi_axes": [6e-3]}, "contact.semi_axes"),
    ({"semi_axes": [6e-3, "x"]}, "contact.semi_axes[1]"),
    ({"friction_coefficient": float("nan")}, "contact.friction_coefficient"),
    ({"preset": "icy"}, "contact.preset"),
    ({"adhesion_force": 22000.0}, "contact.adhesion_force"),
    ({"model": "coulomb"}, "contact.model"),
])
def test_a_bad_constant_is_a_named_error(change, field):
    with pytest.raises(ScenarioError) as err:
        contact_from_mapping({**GOOD, **change}, "s.yaml")
    assert err.value.field == field and "s.yaml" in str(err.value)
    if field != "contact.model":  # the law's own check, without a scenario around it
        with pytest.raises(ParameterError) as err:
            polach_constants({**GOOD, **change})
        assert err.value.field == field


@pytest.mark.parametrize("missing", ["friction_coefficient", "friction_ratio", "friction_decay",
                                     "adhesion_reduction", "slip_reduction", "contact_stiffness", "semi_axes"])
def test_a_missing_constant_is_named(missing):
    doc = {k: v for k, v in {**GOOD, **PRESETS["dry"]}.items() if k not in (missing, "preset")}
    with pytest.raises(ScenarioError, match=f"`contact.{missing}` is missing"):
        contact_from_mapping(doc, "s.yaml")


def test_the_preset_alone_names_the_wheel_and_rail_constants():
    """No silent default for C, a, b: a preset carries the rail's condition, not the contact's geometry."""
    with pytest.raises(ScenarioError, match="contact.contact_stiffness` is missing"):
        contact_from_mapping({"model": "polach", "preset": "dry"}, "s.yaml")
    with pytest.raises(ScenarioError, match="contact.friction_coefficient` is missing"):
        contact_from_mapping("polach", "s.yaml")
    with pytest.raises(ParameterError, match="contact.friction_coefficient` is missing"):  # by name, unconfigured
        Plant(Vehicle.single(PARAMS), contact="polach")


def test_polach_keys_under_lewandowski_are_an_error():
    assert contact_from_mapping({"model": "lewandowski"}, "s.yaml") is contact_law()
    assert contact_from_mapping(None, "s.yaml") is None
    with pytest.raises(ScenarioError, match="contact.friction_coefficient.*not a key of the `lewandowski`"):
        contact_from_mapping({"model": "lewandowski", "friction_coefficient": 0.3}, "s.yaml")
    with pytest.raises(ScenarioError, match="contact.model.*not a contact law.*lewandowski, polach"):
        contact_from_mapping({"model": "kalker"}, "s.yaml")
    assert "polach" in known_laws()


def test_the_resolved_constants_round_trip():
    law = contact_from_mapping(GOOD, "s.yaml")
    assert isinstance(law, Polach) and isinstance(law.constants, PolachConstants)
    again = contact_from_mapping(law.constants.as_dict(), "s.yaml")
    assert again.constants == law.constants
    assert law.record() == {"model": "polach", "axles": [law.constants.as_dict()]}
    assert contact_from_mapping(law.record(), "bag").axles == law.axles  # the recorded form reads back
    with pytest.raises(ScenarioError, match="contact.axles"):
        contact_from_mapping({**law.record(), "preset": "dry"}, "bag")
