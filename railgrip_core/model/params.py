"""Model parameters: one frozen dataclass, SI units, named adhesion presets, loading from ROS 2 parameter files.

The names are the ROS parameter names of the node `railgrip_sim`, so one YAML file serves the node, the batch
command and the tests.  A missing physical constant is an error, never a silent default.

References: Lewandowski et al. 2022, section III (parameter values), eqs. (5b), (7a)-(7d);
Polach, Wear 258 (2005) 992-1000 (falling friction mu = mu0[(1-A) exp(-B w) + A]).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from ..errors import ParameterError
from .parsing import as_float, checked_mapping  # noqa: F401  (checked_mapping: the old import path)

NODE_NAME = "railgrip_sim"


@dataclass(frozen=True, kw_only=True)
class ModelParams:
    """Parameters of the elementary vehicle and its dynamic grip model (all SI).

    The grip constants (`GRIP_FIELDS`) belong to the contact law that reads them: None where the law of the run
    does not (`params_from_mapping(..., law=...)` requires those the law needs, `contact.ContactLaw.parameters`).
    """

    mass: float  #: m, vehicle mass reduced to one drive axle [kg]
    inertia: float  #: J, wheelset + drive inertia reduced to the axle [kg·m²]
    wheel_radius: float  #: r [m]
    gear_ratio: float  #: z_p, motor-to-axle gear ratio [-] (only for motor-side figures such as M0)
    wheel_load: float  #: Q, wheel load on the rail [N] (for mu = T/Q)
    adhesion_force: float | None = None  #: T0, greatest grip force per wheel [N]
    sliding_force: float | None = None  #: T01 <= T0, grip force at full slide per wheel [N]
    friction_decay_velocity: float | None = None  #: v0s, decay constant of phi [m/s]
    creep_alpha: float | None = None  #: alpha, creep constant [1/N]
    creep_beta: float | None = None  #: beta, contact compliance [m/N]
    resistance_force: float  #: F_opr, constant motion resistance of the vehicle [N] (Davis A)
    resistance_torque: float  #: M_opr, rolling resistance torque of the wheelset [N·m]
    resistance_force_per_speed: float = 0.0  #: Davis B [N·s/m]; 0 = not modelled
    resistance_force_per_speed_squared: float = 0.0  #: Davis C [N·s²/m²]; 0 = not modelled

    def __post_init__(self) -> None:
        validate(self)

    def replace(self, **changes: float) -> "ModelParams":
        """A copy with some fields changed (validated; unknown names are an error)."""
        unknown = sorted(set(changes) - set(FIELD_NAMES))
        if unknown:
            raise ParameterError(unknown[0], changes[unknown[0]], f"is not a model parameter (known: {', '.join(FIELD_NAMES)})")
        return dataclasses.replace(self, **{k: as_float(k, v) for k, v in changes.items()})

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(ModelParams))
#: the paper's grip constants: required by the contact law that reads them (`lewandowski`, the default), not
#: by one that does not (`polach` reads none of them from the file: it derives T0, T01 from mu0, A and Q)
GRIP_FIELDS: tuple[str, ...] = ("adhesion_force", "sliding_force", "friction_decay_velocity", "creep_alpha",
                                "creep_beta")
#: required whatever the contact law
REQUIRED_FIELDS: tuple[str, ...] = tuple(
    f.name for f in fields(ModelParams) if f.default is dataclasses.MISSING
)

# Unit and meaning of every parameter: used by docstrings, the node's ParameterDescriptors and the README.
UNITS: dict[str, tuple[str, str]] = {
    "mass": ("kg", "vehicle mass reduced to one drive axle m"),
    "inertia": ("kg·m²", "wheelset and drive inertia reduced to the axle J"),
    "wheel_radius": ("m", "wheel radius r"),
    "gear_ratio": ("-", "gear ratio z_p (motor side to axle)"),
    "wheel_load": ("N", "wheel load on the rail Q"),
    "adhesion_force": ("N", "greatest grip force per wheel T0"),
    "sliding_force": ("N", "grip force per wheel at full slide T01 (<= T0)"),
    "friction_decay_velocity": ("m/s", "decay constant v0s of the falling friction phi"),
    "creep_alpha": ("1/N", "creep constant alpha"),
    "creep_beta": ("m/N", "contact compliance beta"),
    "resistance_force": ("N", "motion resistance of the vehicle F_opr (Davis A)"),
    "resistance_torque": ("N·m", "rolling resistance torque of the wheelset M_opr"),
    "resistance_force_per_speed": ("N·s/m", "speed-proportional resistance (Davis B)"),
    "resistance_force_per_speed_squared": ("N·s²/m²", "aerodynamic resistance (Davis C)"),
}

# The adhesion condition can change while a run goes on (a wet patch); the rest describes the vehicle.  The
# contact law declares which of its constants those are: these are the paper's (`lewandowski.MUTABLE`).
MUTABLE_FIELDS: frozenset[str] = frozenset({"adhesion_force", "sliding_force", "friction_decay_velocity"})

_POSITIVE = ("mass", "inertia", "wheel_radius", "gear_ratio", "wheel_load", "adhesion_force",
             "friction_decay_velocity", "creep_beta")
_NON_NEGATIVE = ("sliding_force", "creep_alpha", "resistance_force", "resistance_torque",
                 "resistance_force_per_speed", "resistance_force_per_speed_squared")


def validate(p: ModelParams) -> None:
    """Raise ParameterError naming the first field that is not finite or out of its range."""
    for name in FIELD_NAMES:
        value = getattr(p, name)
        if value is None and name in GRIP_FIELDS:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(name, value, "must be a number")
        if not math.isfinite(value):
            raise ParameterError(name, value, "must be finite")
    for name in _POSITIVE:
        if getattr(p, name) is not None and getattr(p, name) <= 0.0:
            raise ParameterError(name, getattr(p, name), "must be > 0")
    for name in _NON_NEGATIVE:
        if getattr(p, name) is not None and getattr(p, name) < 0.0:
            raise ParameterError(name, getattr(p, name), "must be >= 0")
    if p.sliding_force is not None and p.adhesion_force is not None and p.sliding_force > p.adhesion_force:
        raise ParameterError("sliding_force", p.sliding_force,
                             f"must not exceed adhesion_force ({p.adhesion_force!r}); equal forces are Coulomb friction")


# --- adhesion presets ---------------------------------------------------------------------------------------

# Polach (2005), Table 2: mu0, A = mu_inf/mu0, B [s/m].  phi of eq. (5b) is Polach's law with
# T0 = mu0*Q, T01 = A*T0, v0s = 1/B.
POLACH_SETS: dict[str, tuple[float, float, float]] = {
    "dry": (0.55, 0.4, 0.6),
    "wet": (0.30, 0.4, 0.2),
}
# The paper's own values (section III); v0s is not given there: see config/emu_bo2222bo.yaml for the choice.
PAPER_ADHESION = {"adhesion_force": 22000.0, "sliding_force": 13200.0, "friction_decay_velocity": 5.0}

ADHESION_PRESETS: tuple[str, ...] = ("paper", *POLACH_SETS)


def adhesion_preset(name: str, wheel_load: float) -> dict[str, float]:
    """T0 [N], T01 [N] and v0s [m/s] of a named adhesion condition for a wheel load Q [N]."""
    if name == "paper":
        return dict(PAPER_ADHESION)
    if name not in POLACH_SETS:
        raise ParameterError("adhesion_preset", name, f"is not a preset (known: {', '.join(ADHESION_PRESETS)})")
    return polach_adhesion(*POLACH_SETS[name], wheel_load)


def polach_adhesion(mu0: float, a: float, b: float, wheel_load: float) -> dict[str, float]:
    """Polach's falling friction as phi of eq. (5b): T0 = mu0*Q [N], T01 = A*T0 [N], v0s = 1/B [m/s]."""
    t0 = mu0 * wheel_load
    return {"adhesion_force": t0, "sliding_force": a * t0, "friction_decay_velocity": 1.0 / b}


# --- loading -------------------------------------------------------------------------------------------------

# Greatest magnitude a node setting's range allows where no physical bound applies.
SETTING_LIMIT = 1.0e12
_BIG = SETTING_LIMIT
# The node's settings (railgrip_ros.sim_node declares them as ROS parameters): name -> (default, unit, meaning,
# read_only, (min, max) or None).  The one table: the node's SETTINGS is this dict.
NODE_SETTING_TABLE: dict[str, tuple[object, str, str, bool, tuple[float, float] | None]] = {
    "physics_rate": (10000.0, "Hz", "physics steps per second of sim time", True, (1.0, 1.0e7)),
    "publish_rate": (1000.0, "Hz", "output samples per second of sim time (must divide physics_rate)", True,
                     (1.0, 1.0e6)),
    "real_time_factor": (1.0, "-", "sim seconds per wall second; 0 = as fast as possible", False, (0.0, 1.0e4)),
    "max_torque": (60000.0, "N·m", "commands beyond +-max_torque are clamped", False, (0.0, _BIG)),
    "command_timeout": (0.5, "s", "sim time without a valid torque_cmd before the torque ramps to zero; 0 = never",
                        False, (0.0, 1.0e6)),
    "timeout_ramp_rate": (50000.0, "N·m/s", "rate at which the applied torque falls to zero after a timeout",
                          False, (1.0e-9, _BIG)),
    "record_path": ("", "-", "bag file (.mcap) the node records itself to; '' = no recording.  An existing file "
                    "is refused unless record_overwrite is true", True, None),
    "record_overwrite": (False, "-", "let record_path replace an existing file", True, None),
    "initial_vehicle_speed": (0.0, "m/s", "vehicle speed v at sim time 0 and after ~/reset", True, (0.0, 1.0e3)),
    "initial_wheel_speed": (0.0, "rad/s", "wheel speed omega at sim time 0 and after ~/reset", True, (0.0, 1.0e4)),
    "initial_tangential_force": (0.0, "N", "tangential force T at sim time 0 and after ~/reset", True,
                                 (-_BIG, _BIG)),
    "adhesion_preset": ("", "-", "fills adhesion_force/sliding_force/friction_decay_velocity not given: "
                        "paper, dry, wet", True, None),
    "stop_time": (0.0, "s", "stop (and finish the bag) at this sim time; 0 = run until stopped", True, (0.0, 1.0e9)),
    "lockstep": (False, "-", "wait for one torque_cmd per published /clock (use with real_time_factor 0)", True,
                 None),
    "wait_for_command": (False, "-", "hold sim time 0 until the first torque_cmd arrives", True, None),
    "scenario_file": ("", "-", "scenario this run follows, stored in the bag's provenance only", True, None),
    "vehicle_file": ("", "-", "YAML with the scenario keys vehicle, drive, track, sensors, contact (a scenario file "
                     "qualifies; other keys ignored): simulate that whole vehicle, one torque_cmd per axle "
                     "(axle_<k>/torque_cmd for N > 1) and the vehicle topics; '' = the single axle", True, None),
    "per_axle_topics": (True, "-", "publish (and record) the per-axle Float64/UInt8 topics of a vehicle "
                        "(axle_<k>/..., sensors/axle_<k>/wheel_speed); false: only the all-axle arrays, for speed",
                        True, None),
    "array_topics": (False, "-", "publish (and record) the all-axle arrays of a vehicle: axles/<output> "
                     "(Float64MultiArray; UInt8MultiArray for slip_state) and sensors/axles/wheel_speed", True, None),
    "contact": ("", "-", "the contact law of the single axle (vehicle_file unset; a vehicle file has its own "
                "`contact` key): a scenario `contact:` block in YAML flow form, e.g. {model: polach, preset: wet, "
                "contact_stiffness: 2.08575e13, semi_axes: [0.006, 0.006]}; '' = lewandowski, the paper's", True, None),
    "realtime_priority": (0, "-", "SCHED_FIFO priority of the loop thread, the node's other threads one below "
                          "(1-99; needs CAP_SYS_NICE); 0 = normal scheduling.  Cuts wake-up jitter on a loaded machine (bench/RESULTS_node.md)", True, (0, 99)),
}

# Settings of the node that may share the file with the model parameters: the table's, and ROS's own.
NODE_SETTINGS: frozenset[str] = frozenset(NODE_SETTING_TABLE) | {"use_sim_time"}

# Number parsing and block checks live in parsing.py; the old names stay importable from here.
_as_float = as_float


def ros_parameters(doc: Any, source: str) -> dict[str, Any]:
    """The `ros__parameters` mapping of a ROS 2 params file for our node (`railgrip_sim:` or `/**:`)."""
    if not isinstance(doc, Mapping):
        raise ParameterError("<file>", type(doc).__name__, "must be a mapping `railgrip_sim: {ros__parameters: ...}`", source)
    merged: dict[str, Any] = {}
    matched = False
    for key in ("/**", NODE_NAME, "/" + NODE_NAME):  # wildcard first, node-specific wins
        block = doc.get(key)
        if block is None:
            continue
        if not isinstance(block, Mapping) or not isinstance(block.get("ros__parameters"), Mapping):
            raise ParameterError(f"{key}.ros__parameters", block, "must be a mapping", source)
        merged.update(block["ros__parameters"])
        matched = True
    if not matched:
        raise ParameterError("<file>", sorted(doc), f"has no `{NODE_NAME}:` or `/**:` section with ros__parameters", source)
    return merged


def params_from_mapping(values: Mapping[str, Any], source: str | None = None, law: Any = None) -> ModelParams:
    """ModelParams from a flat mapping; unknown keys, missing keys and non-numbers are named errors.

    `law` is the contact law of the run (a name or a contact.ContactLaw; None: `lewandowski`): the grip
    constants it reads are required, naming the law; those it does not read may be absent (None)."""
    unknown = sorted(set(values) - set(FIELD_NAMES) - NODE_SETTINGS)
    if unknown:
        raise ParameterError(unknown[0], values[unknown[0]], "is not a railgrip parameter", source)
    chosen = dict(values)
    preset = chosen.get("adhesion_preset")
    if preset not in (None, ""):
        if "wheel_load" not in chosen:
            raise ParameterError("wheel_load", None, "is needed by adhesion_preset", source)
        for key, value in adhesion_preset(str(preset), as_float("wheel_load", chosen["wheel_load"], source)).items():
            chosen.setdefault(key, value)
    missing = [name for name in REQUIRED_FIELDS if name not in chosen]
    if missing:
        raise ParameterError(missing[0], None, "is missing", source)
    from .contact import contact_law
    contact = contact_law(law)
    missing = [name for name in contact.required_parameters() if name not in chosen]
    if missing:
        reason = "is missing" if law is None else f"is missing (the `{contact.name}` contact law needs it)"
        raise ParameterError(missing[0], None, reason, source)
    numbers = {name: as_float(name, chosen[name], source) for name in FIELD_NAMES if name in chosen}
    try:
        return ModelParams(**numbers)
    except ParameterError as err:
        raise ParameterError(err.field, err.value, err.reason, source) from None


def load_params_file(path: str | Path, overrides: Mapping[str, Any] | None = None, law: Any = None) -> ModelParams:
    """Read a ROS 2 parameter file (the node's format) into ModelParams, with optional overrides; `law` as for
    `params_from_mapping`."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ParameterError("<file>", str(path), f"cannot be read ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise ParameterError("<file>", str(path), f"is not valid YAML ({err})") from None
    values = ros_parameters(doc, str(path))
    if overrides:
        values = {**values, **overrides}
    return params_from_mapping(values, str(path), law)

