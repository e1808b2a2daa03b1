"""Polach's creep-force law (Polach 2005): the industry's algebraic alternative to the paper's dynamic grip.

Per wheel, with wheel load Q [N], creep velocity w = r omega - v [m/s] and creep s = w / v [-]:

    F   = (2 Q mu / pi) [k_A eps / (1 + (k_A eps)^2) + arctan(k_S eps)]      creep force [N]
    eps = (2/3) (C pi a^2 b) / (Q mu) s                                     gradient of tangential stress [-]
    mu  = mu0 [(1 - A) exp(-B |w|) + A]                                     friction falling with |w| [-]

The denominator is 1 + (k_A eps)^2.  (Open Rails writes 1 + k_A eps^2; tests/test_polach.py tells them apart.)

F depends on Q and mu only through their product P = Q mu [N] (the friction bound at slip velocity w), and on
C, a, b only through kappa = (2/3) C pi a^2 b [N].  So the law's grip per axle is (mu0 Q, A mu0 Q) [N], the
friction bounds at w = 0 and w -> inf, the same pair (T0, T01) the paper's law uses, and:

* load transfer acts on Q exactly as it acts on T0: both entries scale by Q_i / Q;
* a track segment that scales or replaces (T0, T01) changes mu0 and A (B, k_A, k_S, C, a, b stay the axle's);
* the Hertz semi-axes a, b are held at their static-load values (they grow with Q^(1/3)): kappa is a constant.

Small creep (the closed-form limit the tests hold): F -> (4/3)(k_A + k_S) C a^2 b s, Kalker's linear slope
G a b c11 when k_A = k_S = 1 and C = 3 G c11 / (8 a) (`contact_stiffness`).

This module holds the law's functions (scalars or numpy arrays), the measured sets (`PRESETS`), the check of a
constants mapping (`polach_constants`), and `Polach`, the law behind `contact.ContactLaw`.  Its step, an
L-stable implicit method for the whole vehicle, is `polach_step.py`.

References
----------
Polach, O., Creep forces in simulations of traction vehicles running on adhesion limit, Wear 258 (2005)
992-1000: the creep-force function F(eps) with the reduction factors k_A, k_S (eq. (1) there), the gradient
eps (eq. (2)), the friction coefficient falling with slip velocity mu(w) (eq. (3)), the measured sets
(Table 2).  (Equation numbers from the paper as we recall them; the formulas are those of issue 16.)
Polach, O., A fast wheel-rail forces calculation computer code, Vehicle System Dynamics 33 Suppl. (1999)
728-739: C = 3 G c11 / (8 a), so that the small-creep slope is Kalker's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .contact import ContactLaw
from ..errors import ParameterError, ScenarioError
from .params import POLACH_SETS
from .polach_rates import MIN_SPEED, creep_force_rates, falling  # noqa: F401  (the law's names, kept here too)

if TYPE_CHECKING:
    from .params import ModelParams

# --- the constants ---------------------------------------------------------------------------------------------

#: the scenario keys of the explicit form, in the order of `PolachConstants`, with unit and meaning
CONSTANTS: dict[str, tuple[str, str]] = {
    "friction_coefficient": ("-", "maximum friction coefficient mu0 (> 0)"),
    "friction_ratio": ("-", "A = mu(w -> inf) / mu0, in [0, 1]"),
    "friction_decay": ("s/m", "B, decay of mu with the slip velocity |w| (>= 0)"),
    "adhesion_reduction": ("-", "k_A, reduction factor in the area of adhesion (>= 0)"),
    "slip_reduction": ("-", "k_S, reduction factor in the area of slip (>= 0)"),
    "contact_stiffness": ("N/m³", "C, contact shear stiffness (>= 0)"),
    "semi_axes": ("m", "[a, b], the contact ellipse's semi-axes, longitudinal and lateral (>= 0)"),
}

#: Polach's measured sets (Polach 2005, Table 2).  mu0, A, B are the adhesion presets of `params.POLACH_SETS`;
#: the reduction factors k_A, k_S are his.  C, a, b are not in a preset: they describe the wheel and rail
#: (Hertz, Kalker; `contact_stiffness`), not the rail's condition, and have no default.
REDUCTIONS: dict[str, tuple[float, float]] = {"dry": (1.00, 0.40), "wet": (0.30, 0.10)}
PRESETS: dict[str, dict[str, float]] = {
    name: {"friction_coefficient": mu0, "friction_ratio": a, "friction_decay": b,
           "adhesion_reduction": REDUCTIONS[name][0], "slip_reduction": REDUCTIONS[name][1]}
    for name, (mu0, a, b) in POLACH_SETS.items()
}


@dataclass(frozen=True)
class PolachConstants:
    """One wheel's Polach constants (SI).  Build with `polach_constants` (checked, errors name the field)."""

    friction_coefficient: float  #: mu0 [-]
    friction_ratio: float  #: A [-]
    friction_decay: float  #: B [s/m]
    adhesion_reduction: float  #: k_A [-]
    slip_reduction: float  #: k_S [-]
    contact_stiffness: float  #: C [N/m³]
    semi_axes: tuple[float, float]  #: (a, b) [m]

    @property
    def kappa(self) -> float:
        """kappa = (2/3) C pi a^2 b [N]: eps = kappa s / (Q mu)."""
        a, b = self.semi_axes
        return 2.0 / 3.0 * self.contact_stiffness * math.pi * a * a * b

    @property
    def kalker_slope(self) -> float:
        """dF/ds at s = 0: (4/3)(k_A + k_S) C a^2 b [N] (the small-creep limit)."""
        a, b = self.semi_axes
        return 4.0 / 3.0 * (self.adhesion_reduction + self.slip_reduction) * self.contact_stiffness * a * a * b

    def as_dict(self) -> dict[str, Any]:
        """The explicit scenario form (`model` included): what a bag's provenance records."""
        return {"model": "polach", **{k: (list(getattr(self, k)) if k == "semi_axes" else getattr(self, k))
                                     for k in CONSTANTS}}


def polach_constants(values: Mapping[str, Any], source: str | None = None, where: str = "contact") -> PolachConstants:
    """The constants of `contact: {model: polach, preset: dry|wet, <explicit keys>}` (explicit keys override
    the preset's).  ParameterError naming the field (`contact.<key>`) for an unknown preset or key, a missing
    constant, or a value out of range: mu0 <= 0, A outside [0, 1], negative B, k_A, k_S, C, a or b."""
    from .parsing import as_float

    values = dict(values)
    model = values.pop("model", "polach")
    if model != "polach":
        raise ParameterError(f"{where}.model", model, "is not `polach`", source)
    resolved: dict[str, Any] = {}
    preset = values.pop("preset", None)
    if preset is not None:
        if preset not in PRESETS:
            raise ParameterError(f"{where}.preset", preset, f"is not a Polach set (known: {', '.join(PRESETS)})", source)
        resolved.update(PRESETS[preset])
    unknown = sorted(set(values) - set(CONSTANTS))
    if unknown:
        raise ParameterError(f"{where}.{unknown[0]}", values[unknown[0]],
                             f"is not a Polach constant (known: preset, {', '.join(CONSTANTS)})", source)
    resolved.update(values)
    for key in CONSTANTS:
        if key not in resolved:
            raise ParameterError(f"{where}.{key}", None, f"is missing (the `polach` contact law needs {CONSTANTS[key][1]} "
                                 f"[{CONSTANTS[key][0]}])", source)
    axes = resolved["semi_axes"]
    if isinstance(axes, (str, bytes)) or not isinstance(axes, Sequence) or len(axes) != 2:
        raise ParameterError(f"{where}.semi_axes", axes, "must be a list [a, b] of two lengths [m]", source)
    numbers = {}
    for key in CONSTANTS:
        if key == "semi_axes":
            continue
        numbers[key] = as_float(f"{where}.{key}", resolved[key], source)
    a, b = (as_float(f"{where}.semi_axes[{k}]", x, source) for k, x in enumerate(axes))
    for key, value in [*numbers.items(), ("semi_axes", a), ("semi_axes", b)]:
        if not math.isfinite(value):
            raise ParameterError(f"{where}.{key}", value, "must be finite", source)
    if not numbers["friction_coefficient"] > 0.0:
        raise ParameterError(f"{where}.friction_coefficient", numbers["friction_coefficient"], "must be > 0", source)
    if not 0.0 <= numbers["friction_ratio"] <= 1.0:
        raise ParameterError(f"{where}.friction_ratio", numbers["friction_ratio"], "must be in [0, 1]", source)
    for key in ("friction_decay", "adhesion_reduction", "slip_reduction", "contact_stiffness"):
        if numbers[key] < 0.0:
            raise ParameterError(f"{where}.{key}", numbers[key], "must be >= 0", source)
    if a < 0.0 or b < 0.0:
        raise ParameterError(f"{where}.semi_axes", [a, b], "must be >= 0", source)
    return PolachConstants(semi_axes=(a, b), **numbers)


def polach_axle_constants(vehicle: Mapping[str, Any], axle: Mapping[str, Any], source: str | None = None,
                          where: str = "contact") -> PolachConstants:
    """One axle's constants from the vehicle's `contact` and the axle's own: each mapping's preset first, then
    its explicit keys, the axle's over the vehicle's (an axle's `preset: dry` sets all five of the preset's
    constants, whatever the vehicle wrote explicitly; C, a, b it does not give come from the vehicle)."""
    resolved: dict[str, Any] = {}
    for block, at in ((vehicle, "contact"), (axle, where)):
        block = dict(block)
        preset = block.pop("preset", None)
        if preset is not None:
            if preset not in PRESETS:
                raise ParameterError(f"{at}.preset", preset, f"is not a Polach set (known: {', '.join(PRESETS)})",
                                     source)
            resolved.update(PRESETS[preset])
        resolved.update(block)
    return polach_constants(resolved, source, where)


def contact_stiffness(shear_modulus: float, kalker_c11: float, semi_axis_a: float) -> float:
    """C = 3 G c11 / (8 a) [N/m³] (Polach 1999): with k_A = k_S = 1 the small-creep slope (8/3) C a^2 b is then
    Kalker's G a b c11.  shear_modulus G [Pa], Kalker's longitudinal creep coefficient c11 [-], a [m]."""
    return 3.0 * shear_modulus * kalker_c11 / (8.0 * semi_axis_a)


# --- the law ---------------------------------------------------------------------------------------------------

def polach_friction(slip_velocity, mu0: float, friction_ratio: float, friction_decay: float):
    """mu(w) = mu0 [(1 - A) exp(-B |w|) + A] [-] for the slip velocity w [m/s] (Polach 2005, eq. (3))."""
    w = np.abs(np.asarray(slip_velocity, dtype=float))
    mu = mu0 * ((1.0 - friction_ratio) * np.exp(-friction_decay * w) + friction_ratio)
    return float(mu) if mu.ndim == 0 else mu


def polach_gradient(creep, wheel_load: float, mu, kappa: float):
    """eps = kappa s / (Q mu) [-], kappa = (2/3) C pi a^2 b [N], for the creep s [-] (Polach 2005, eq. (2))."""
    eps = kappa * np.asarray(creep, dtype=float) / (wheel_load * np.asarray(mu, dtype=float))
    return float(eps) if eps.ndim == 0 else eps


def polach_shape(eps, adhesion_reduction: float, slip_reduction: float):
    """g(eps) = k_A eps / (1 + (k_A eps)^2) + arctan(k_S eps) [-]: F = (2 Q mu / pi) g (Polach 2005, eq. (1))."""
    e = np.asarray(eps, dtype=float)
    ka = adhesion_reduction * e
    g = ka / (1.0 + ka * ka) + np.arctan(slip_reduction * e)
    return float(g) if g.ndim == 0 else g


def polach_force(creep, slip_velocity, wheel_load: float, c: PolachConstants):
    """Polach's creep force F(s, w, Q) [N] per wheel for creep s [-], slip velocity w [m/s], wheel load Q [N]."""
    mu = polach_friction(slip_velocity, c.friction_coefficient, c.friction_ratio, c.friction_decay)
    eps = polach_gradient(creep, wheel_load, mu, c.kappa)
    f = 2.0 / math.pi * wheel_load * np.asarray(mu) * np.asarray(polach_shape(eps, c.adhesion_reduction, c.slip_reduction))
    return float(f) if f.ndim == 0 else f


class Polach(ContactLaw):
    """Polach's law behind the contract: no force state (the state's T is F of the end speeds), no stick set.

    One instance carries the constants of every axle (they are not ModelParams fields): one PolachConstants
    for all axles, or a tuple with one per axle.  Its grip is (T0, T01) = (mu0 Q, A mu0 Q), held in the axle's
    ModelParams `adhesion_force` and `sliding_force`: `prepare` fills them from mu0, A and the wheel load, so
    that the track's presets and factors, run-time grip changes and the `adhesion_force` topic act on Polach's
    friction bounds exactly as on the paper's T0, T01 (a `preset: wet` segment is Polach's wet mu0 and A).
    """

    name = "polach"
    parameters = ("wheel_load", "adhesion_force", "sliding_force")
    derived = ("adhesion_force", "sliding_force")  # mu0 Q and A mu0 Q (`prepare`)
    mutable: frozenset[str] = frozenset({"adhesion_force", "sliding_force"})

    def __init__(self, constants: "PolachConstants | Sequence[PolachConstants] | None" = None,
                 min_speed: float = MIN_SPEED):
        if constants is None:  # the registry's instance: `configure` builds the law from a scenario block
            axles = None
        else:
            axles = (constants,) if isinstance(constants, PolachConstants) else tuple(constants)
            if not axles or not all(isinstance(c, PolachConstants) for c in axles):
                raise TypeError(f"Polach needs PolachConstants (polach_constants(...)), got {constants!r}")
        if not (math.isfinite(min_speed) and min_speed > 0.0):
            raise ParameterError("contact.min_speed", min_speed, "must be > 0 m/s")
        self.axles = axles  #: one PolachConstants per axle, or one for all; None: not configured
        self.constants = axles[0] if axles else None
        self.min_speed = min_speed

    def configure(self, block: Mapping[str, Any], source: str) -> "Polach":
        """The law of `contact: {model: polach, preset, <constants>}`, or of the recorded form
        `{model: polach, axles: [<each axle's resolved constants>]}` (`record`).  ScenarioErrors name the field."""
        block = dict(block)
        if "axles" in block:
            rows = block.pop("axles")
            extra = sorted(k for k in block if k != "model")
            if extra or not isinstance(rows, list) or not rows:
                raise ScenarioError(source, "contact.axles", "must be the only key besides `model`: a non-empty "
                                                            f"list of each axle's constants, got {rows!r}")
            return self._built(source, lambda: tuple(polach_constants(r, source, f"contact.axles[{i}]")
                                                     for i, r in enumerate(rows)))
        return self._built(source, lambda: polach_constants(block, source))

    def configure_axles(self, block: Mapping[str, Any], axle_blocks, source: str) -> "Polach":
        """Per axle: the vehicle's block, then the axle's own (its preset, then its keys; `polach_axle_constants`)."""
        return self._built(source, lambda: tuple(
            polach_axle_constants(block, own or {}, source, f"vehicle.axles[{i}].contact" if own else "contact")
            for i, own in enumerate(axle_blocks)))

    def _built(self, source, constants) -> "Polach":
        try:
            return Polach(constants(), self.min_speed)
        except ParameterError as err:
            raise ScenarioError(source or "<contact>", err.field, f"{err.reason}, got {err.value!r}") from None

    def for_axles(self, n: int) -> tuple[PolachConstants, ...]:
        """The constants of each of n axles."""
        if self.axles is None:
            polach_constants({})  # raises: names the first constant missing
        if len(self.axles) == 1:
            return self.axles * n
        if len(self.axles) != n:
            raise ValueError(f"the Polach law has constants for {len(self.axles)} axles, the vehicle has {n}")
        return self.axles

    def prepare(self, vehicle):
        """The vehicle with each axle's T0 = mu0 Q and T01 = A T0 [N] (idempotent: the same products each time)."""
        from dataclasses import replace

        from .vehicle import Vehicle
        axles = []
        for axle, c in zip(vehicle.axles, self.for_axles(vehicle.n_axles)):
            t0 = c.friction_coefficient * axle.params.wheel_load
            axles.append(replace(axle, params=axle.params.replace(adhesion_force=t0,
                                                                  sliding_force=c.friction_ratio * t0)))
        return Vehicle(vehicle.body_mass, tuple(axles))

    def record(self) -> dict[str, Any]:
        """The resolved constants per axle: a `contact:` block that `configure` reads back."""
        if self.axles is None:
            polach_constants({})
        return {"model": self.name, "axles": [c.as_dict() for c in self.axles]}

    def grip(self, params: "ModelParams") -> tuple[float, float]:
        """(T0, T01) = (mu0 Q, A mu0 Q) at the axle's static load [N] (filled in by `prepare`)."""
        return (params.adhesion_force, params.sliding_force)

    def vehicle_step(self, vehicle, state, torques, grips, dt, load_transfer):
        from .polach_step import polach_vehicle_step
        return polach_vehicle_step(vehicle, state, torques, grips, dt, load_transfer,
                                   self.for_axles(vehicle.n_axles), self.min_speed)

    def stick_constants(self, vehicle, dt: float):
        """No closed form (`stick_step` is the base's None); these are the compiled loop's `axles` (N, 7) and
        `body` rows (`polach_loop`): per axle (r [m], J [kg·m²], M_opr [N·m], B [s/m], k_A, k_S, kappa [N]),
        the body (M_v [kg], Davis A [N], B [N·s/m], C [N·s²/m²], dt [s], v_min [m/s])."""
        axles = [(a.params.wheel_radius, a.params.inertia, a.params.resistance_torque, c.friction_decay,
                  c.adhesion_reduction, c.slip_reduction, c.kappa)
                 for a, c in zip(vehicle.axles, self.for_axles(vehicle.n_axles))]
        return axles, (vehicle.body_mass, *vehicle.resistance_coefficients, dt, self.min_speed)

    def compiled(self):
        """(polach_loop.run_polach, None) compiled by numba, or None without numba.  No compiled slipping step:
        the loop takes every step but those near a track edge, which `vehicle_step` takes in Python."""
        from . import polach_loop
        loop = polach_loop.compiled()
        return None if loop is None else (loop, None)

    def regrip(self, force: float, grip: Sequence[float], beta: float) -> tuple[float, float, int]:
        """No force state: nothing happens at once; the next step evaluates F at the new grip."""
        return force, 0.0, 0

    def quasi_static_force(self, slip_velocity, rolling_speed: float, params: "ModelParams"):
        """F [N] of the first axle's constants for the slip velocity w = r omega - v [m/s] at the rolling speed
        V = r omega + v [m/s] (the paper's law's argument, so both laws plot on one axis): v = (V - w) / 2,
        s = w / max(|v|, v_min), Q = the wheel load of `params`."""
        c = self.constants
        w = np.asarray(slip_velocity, dtype=float)
        v = np.maximum(np.abs(0.5 * (rolling_speed - w)), self.min_speed)
        return polach_force(w / v, w, params.wheel_load, c)
