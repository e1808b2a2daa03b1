"""Scenario files: a parameter file, optional overrides, a duration, rates, an initial state and a torque table.

```yaml
parameters: ../emu_bo2222bo.yaml            # relative to this file
overrides: {friction_decay_velocity: 1.0}   # optional
duration: 13.7                              # [s]; cut to the last whole publish period
physics_rate: 10000.0                       # [Hz], optional
publish_rate: 1000.0                        # [Hz], optional
initial_state: {vehicle_speed: 0.0, wheel_speed: 0.0, tangential_force: 0.0}   # optional [m/s, rad/s, N]
torque: [[0.0, 0.0], [5.0, 25000.0], [13.7, 8000.0]]   # axle torque M, piecewise linear [s, N·m]
```
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from ..model.contact import contact_law, model_of
from ..errors import ParameterError, ScenarioError
from ..model.params import GRIP_FIELDS, ModelParams, load_params_file
from ..model.parsing import as_float
from ..model.profiles import TorqueProfile
from ..model.solver import REST, Samples, State, check_state
from ..model.timebase import steps_per_sample
from ..model.compose import PLANT_KEYS, PlantSpec, build_plant, build_single_axle, contact_record, spec_from_mapping
from ..model.vehicle import Vehicle, VehicleState, vehicle_as_dict

DEFAULT_PHYSICS_RATE = 10000.0  # [Hz]; see docs/model.md "Choice of the default step" and bench/RESULTS.md
DEFAULT_PUBLISH_RATE = 1000.0  # [Hz]

_KEYS = {"parameters", "overrides", "duration", "physics_rate", "publish_rate", "initial_state", "torque"}
# Keys of the whole vehicle (docs/model.md, "The whole vehicle"): a scenario with any of them is a vehicle run
# (railgrip_core.model.plant, the vehicle bag layout); without them it is the single axle (the plant of
# `compose.single_axle_spec`, the single-axle bag layout).
VEHICLE_KEYS = {"vehicle", "drive", "track", "sensors", "contact", "torque_per_axle", "controller"}


@dataclass(frozen=True)
class Scenario:
    params: ModelParams
    torque: TorqueProfile
    duration: float  #: [s]
    physics_rate: float = DEFAULT_PHYSICS_RATE  #: [Hz]
    publish_rate: float = DEFAULT_PUBLISH_RATE  #: [Hz]
    initial_state: State = REST
    source: str = "<memory>"
    parameters_file: str = ""
    raw: Mapping[str, Any] = field(default_factory=dict)  #: the scenario as read, for provenance
    notes: tuple[str, ...] = ()  #: what loading changed, one line each (a duration cut to whole periods)
    vehicle: Vehicle | None = None  #: axles on a body; None: the single-axle run (`compose.single_axle_spec`)
    drive: Any = None  #: railgrip_core.model.drive.DriveSpec or None (ideal drive)
    track: Any = None  #: railgrip_core.model.track.Track or None (the vehicle's own adhesion everywhere)
    sensors: Any = None  #: railgrip_core.model.sensors.SensorSpec or None (measured = exact)
    contact: Any = None  #: railgrip_core.model.contact.ContactLaw or None (the default law, lewandowski)
    torque_per_axle: tuple[TorqueProfile, ...] | None = None  #: one demand table per axle; None: `torque` for all
    controller: Any = None  #: railgrip_core.control.Controller closing the loop in-process, or None (open loop)

    @property
    def plant_spec(self) -> PlantSpec:
        """The plant of a vehicle scenario (`compose.build_plant`)."""
        return PlantSpec(self.vehicle, self.drive, self.track, self.sensors, self.contact)

    @property
    def is_vehicle(self) -> bool:
        """True for a whole-vehicle run (any of VEHICLE_KEYS given)."""
        return self.vehicle is not None

    def demands(self, n_steps: int, dt: float, first_step: int = 0) -> np.ndarray:
        """(n_steps, N) mean torque demand per physics step and axle [N·m]."""
        n_axles = self.vehicle.n_axles if self.vehicle is not None else 1
        if self.torque_per_axle is None:
            column = self.torque.step_means(n_steps, dt, first_step)
            return np.repeat(column[:, None], n_axles, axis=1)
        return np.column_stack([t.step_means(n_steps, dt, first_step) for t in self.torque_per_axle])

    @property
    def steps_per_sample(self) -> int:
        return steps_per_sample(self.physics_rate, self.publish_rate)

    def n_samples(self) -> int:
        return int(round(self.duration * self.publish_rate))


def load_scenario(path: str | Path, set_values: Mapping[str, Any] | None = None) -> Scenario:
    """Read a scenario file; `set_values` are further parameter overrides (the CLI's --set NAME=VALUE)."""
    path = Path(path)
    src = str(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ScenarioError(src, "<file>", f"cannot be read ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise ScenarioError(src, "<file>", f"is not valid YAML ({err})") from None
    return scenario_from_doc(doc, path.parent, src, set_values)


def scenario_from_doc(doc: Any, base_dir: str | Path, source: str = "<memory>",
                      set_values: Mapping[str, Any] | None = None) -> Scenario:
    """A scenario from its parsed YAML document; relative paths in it (`parameters`) are relative to
    `base_dir`.  `source` names the document in errors and provenance."""
    src = source
    base_dir = Path(base_dir)
    if not isinstance(doc, Mapping):
        raise ScenarioError(src, "<file>", f"must be a mapping, got {type(doc).__name__}")
    unknown = sorted(set(doc) - _KEYS - VEHICLE_KEYS - EXTRA_KEYS)
    if unknown:
        raise ScenarioError(src, unknown[0], f"is not a scenario key (known: {', '.join(sorted(_KEYS | VEHICLE_KEYS | EXTRA_KEYS))})")
    for key in ("parameters", "duration"):
        if key not in doc:
            raise ScenarioError(src, key, "is missing")
    if "torque" not in doc and "torque_per_axle" not in doc:
        raise ScenarioError(src, "torque", "is missing")

    params_path = (base_dir / str(doc["parameters"])).resolve()
    overrides = dict(doc.get("overrides") or {})
    if not isinstance(doc.get("overrides") or {}, Mapping):
        raise ScenarioError(src, "overrides", f"must be a mapping, got {doc['overrides']!r}")
    overrides.update(set_values or {})
    law = model_of(doc)  # the paper's grip constants are required only under a law that reads them
    try:
        params = load_params_file(params_path, overrides, law)
    except ParameterError as err:
        raise ScenarioError(src, f"parameters ({params_path.name})", str(err)) from None
    ignored = ignored_grip_constants(law, params)

    def number(key: str, default: float | None = None) -> float:
        if key not in doc:
            return default  # type: ignore[return-value]
        try:
            value = as_float(key, doc[key])
        except ParameterError:
            raise ScenarioError(src, key, f"must be a number, got {doc[key]!r}") from None
        if not math.isfinite(value) or value <= 0.0:
            raise ScenarioError(src, key, f"must be a positive finite number, got {doc[key]!r}")
        return value

    duration = number("duration")
    physics_rate = number("physics_rate", DEFAULT_PHYSICS_RATE)
    publish_rate = number("publish_rate", DEFAULT_PUBLISH_RATE)
    try:
        steps_per_sample(physics_rate, publish_rate)
    except ValueError as err:
        raise ScenarioError(src, "physics_rate/publish_rate", str(err)) from None
    duration, notes = _whole_periods(src, duration, publish_rate)
    if ignored:
        notes = (*notes, f"{src}: parameters ({params_path.name}): {', '.join(ignored)} not used by the `{law}` "
                         f"contact law (ignored)")

    torque_rows = doc["torque"] if "torque" in doc else doc["torque_per_axle"][0] if isinstance(doc["torque_per_axle"], list) and doc["torque_per_axle"] else None
    try:
        torque = TorqueProfile.from_pairs(_pairs(torque_rows))
    except (TypeError, ValueError) as err:
        raise ScenarioError(src, "torque" if "torque" in doc else "torque_per_axle[0]", str(err)) from None

    init = doc.get("initial_state") or {}
    if not isinstance(init, Mapping) or set(init) - set(State._fields):
        raise ScenarioError(src, "initial_state", f"must be a mapping of {', '.join(State._fields)}, got {init!r}")

    def checked_state(p: ModelParams) -> State:
        try:
            return check_state(State(*(as_float(k, init.get(k, 0.0)) for k in State._fields)), p)
        except (ValueError, ParameterError) as err:
            raise ScenarioError(src, "initial_state", str(err)) from None

    # |T| <= T0: a law that derives T0 (polach: mu0 Q) has it in the leading axle's prepared parameters
    state = checked_state(params) if params.adhesion_force is not None else None
    parts = _vehicle_parts(doc, params, src, publish_rate) if VEHICLE_KEYS & set(doc) else {}
    if state is None:
        state = checked_state(parts["vehicle"].axles[0].params)
    return Scenario(params, torque, duration, physics_rate, publish_rate, state, src, str(params_path), dict(doc),
                    notes, **parts)


def ignored_grip_constants(law: str | None, params: ModelParams) -> list[str]:
    """The paper's grip constants the parameter file gives that the contact law does not read from it."""
    if law is None:
        return []
    needed = contact_law(law).required_parameters()
    return [k for k in GRIP_FIELDS if getattr(params, k) is not None and k not in needed]


# Keys other modules add to a scenario (the anti-slip controller); they register here to be accepted.
EXTRA_KEYS: set[str] = set()


def _vehicle_parts(doc: Mapping[str, Any], params: ModelParams, src: str, publish_rate: float) -> dict[str, Any]:
    """The whole-vehicle parts of a scenario document, each parsed (and its errors named) by its own module: the
    plant's through `compose.spec_from_mapping`, then the controller and the per-axle demand tables."""
    spec = spec_from_mapping(doc, params, src)
    vehicle = spec.vehicle
    parts: dict[str, Any] = {"vehicle": vehicle, "drive": spec.drive, "track": spec.track, "sensors": spec.sensors,
                             "contact": spec.contact}
    if doc.get("controller") is not None:
        from ..control import controller_from_scenario
        if "torque_per_axle" in doc:
            raise ScenarioError(src, "controller", "takes one driver's demand (`torque`) for all axles, not `torque_per_axle`")
        parts["controller"] = controller_from_scenario(doc["controller"], src, publish_rate,
                                                       [a.params for a in vehicle.axles])
    if "torque_per_axle" in doc:
        if "torque" in doc:
            raise ScenarioError(src, "torque_per_axle", "and `torque` exclude each other: give one demand for all axles or one table per axle")
        tables = doc["torque_per_axle"]
        if not isinstance(tables, list) or len(tables) != vehicle.n_axles:
            count = len(tables) if isinstance(tables, list) else tables
            raise ScenarioError(src, "torque_per_axle", f"must hold one torque table per axle ({vehicle.n_axles}), got {count!r}")
        profiles = []
        for i, rows in enumerate(tables):
            try:
                profiles.append(TorqueProfile.from_pairs(_pairs(rows)))
            except (TypeError, ValueError) as err:
                raise ScenarioError(src, f"torque_per_axle[{i}]", str(err)) from None
        parts["torque_per_axle"] = tuple(profiles)
    return parts


# The keys of a node's `vehicle_file` (the plant's parts); a scenario file qualifies, its other keys are ignored.
VEHICLE_FILE_KEYS = PLANT_KEYS


@dataclass(frozen=True)
class VehicleConfig:
    """The plant's parts of a `vehicle_file` (railgrip_sim's setting), parsed by the scenario's own parser."""
    vehicle: Vehicle
    drive: Any = None
    track: Any = None
    sensors: Any = None
    contact: Any = None
    raw: Mapping[str, Any] = field(default_factory=dict)  #: the file's vehicle keys as given, for provenance

    @property
    def spec(self) -> PlantSpec:
        """The plant these parts make (`compose.build_plant`)."""
        return PlantSpec(self.vehicle, self.drive, self.track, self.sensors, self.contact)


def load_vehicle_file(path: str | Path, params: ModelParams) -> VehicleConfig:
    """The `vehicle`, `drive`, `track`, `sensors` of a YAML file (a scenario file qualifies: its other keys are
    ignored), on the model `params` (per drive axle).  Errors are ScenarioErrors naming the file and field."""
    src = str(path)
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except OSError as err:
        raise ScenarioError(src, "<file>", f"cannot be read ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise ScenarioError(src, "<file>", f"is not valid YAML ({err})") from None
    if not isinstance(doc, Mapping):
        raise ScenarioError(src, "<file>", f"must be a mapping, got {type(doc).__name__}")
    raw = {key: doc[key] for key in VEHICLE_FILE_KEYS if doc.get(key) is not None}
    if not raw:
        raise ScenarioError(src, "<file>", f"holds none of the vehicle keys {', '.join(VEHICLE_FILE_KEYS)}")
    spec = spec_from_mapping(raw, params, src)
    return VehicleConfig(spec.vehicle, spec.drive, spec.track, spec.sensors, spec.contact, raw=raw)


def contact_setting(text: str) -> Any:
    """The node setting `contact` (a scenario `contact:` block in YAML flow form; '' = none) as a block; a
    ScenarioError naming `contact` if it is not YAML."""
    if not text:
        return None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ScenarioError("<parameter contact>", "contact", f"is not YAML ({err})") from None


def node_contact_model(vehicle_file: str, contact: str) -> str | None:
    """The contact law the node runs (`vehicle_file`'s `contact` key, else the `contact` setting), so that its
    model parameters are those the law needs; None: the default law or an unreadable file (named later)."""
    if vehicle_file:
        try:
            doc = yaml.safe_load(Path(vehicle_file).read_text())
        except (OSError, yaml.YAMLError):
            return None
        return model_of(doc) if isinstance(doc, Mapping) else None
    return model_of({"contact": contact_setting(contact)})


def single_axle_config(params: ModelParams, contact: str) -> VehicleConfig:
    """The node's single axle as the vehicle with N = 1 under the `contact` setting's law (its topics are the
    single axle's names, `axle_<k>/` empty for N = 1)."""
    raw = {"vehicle": {"axles": [{"position": 0.0}]}, "contact": contact_setting(contact)}
    spec = spec_from_mapping(raw, params, "<parameter contact>")
    return VehicleConfig(spec.vehicle, spec.drive, spec.track, spec.sensors, spec.contact, raw=raw)


def vehicle_provenance_record(vehicle: Vehicle, raw: Mapping[str, Any]) -> dict:
    """The vehicle-layout provenance entries (railgrip_core.bagio.recording.provenance) of a vehicle and the
    document it came from: what `vehicle_resim.plant_from_provenance` rebuilds the plant from."""
    record = {"n_axles": vehicle.n_axles, "vehicle": vehicle_as_dict(vehicle)}
    for key in ("track", "drive", "sensors", "contact", "torque_per_axle", "controller"):
        if raw.get(key) is not None:
            record[key] = raw[key]
    if raw.get("controller") is not None:
        from ..control import to_record
        record["controller"] = to_record(raw["controller"])  # names its set of defaults: re-simulates the same
    contact = contact_record(raw, "<provenance>")  # a law's resolved constants (Polach), over the block as given
    if contact is not None:
        record["contact"] = contact
    return record


def _whole_periods(src: str, duration: float, publish_rate: float) -> tuple[float, tuple[str, ...]]:
    """The duration [s] cut to the last whole publish period, and a note if it had to be cut.  Samples are
    taken at period ends only, so a part period could never be recorded; a run shorter than one is refused."""
    periods = duration * publish_rate
    whole = math.floor(periods + 1e-6)  # 1e-6 of a period: 13.7 s * 1000 Hz is 13699.999999999998
    if whole < 1:
        raise ScenarioError(src, "duration", f"must be at least one publish period ({1.0 / publish_rate!r} s at "
                                             f"{publish_rate!r} Hz), got {duration!r} s")
    if abs(periods - round(periods)) <= 1e-6:
        return duration, ()
    cut = whole / publish_rate
    return cut, (f"{src}: duration {duration!r} s is not a whole number of publish periods at {publish_rate!r} Hz; "
                 f"running to the last whole period, {cut!r} s ({whole} samples)",)


def _pairs(rows: Any) -> list[tuple[float, float]]:
    if not isinstance(rows, list) or not rows:
        raise ValueError(f"must be a non-empty list of [time, torque] pairs, got {rows!r}")
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != 2:
            raise ValueError(f"row {i} must be a [time, torque] pair, got {row!r}")
        out.append((as_float(f"torque[{i}][0]", row[0]), as_float(f"torque[{i}][1]", row[1])))
    return out


def simulate(scenario: Scenario, progress=None):
    """Run a single-axle scenario headless, as fast as the machine allows.  `progress(done_fraction)` is called
    per second of sim time.  Returns the samples (one per publish period, the single-axle `Samples`) and the
    plant (the vehicle with N = 1 of `compose.build_single_axle`: its state and counters)."""
    plant = build_single_axle(scenario.params, scenario.physics_rate, scenario.initial_state)
    per = scenario.steps_per_sample
    n_total = scenario.n_samples()
    block = max(1, int(round(scenario.publish_rate)))  # one second of samples per block
    parts: list[Samples] = []
    done = 0
    while done < n_total:
        count = min(block, n_total - done)
        torques = scenario.torque.step_means(count * per, plant.dt, first_step=plant.step_count)
        parts.append(Samples.of_axle(plant.advance(torques[:, None], per)))
        done += count
        if progress is not None:
            progress(done / n_total)
    return concat_samples(parts), plant


def concat_samples(parts: list[Samples]) -> Samples:
    if not parts:
        empty = np.empty(0)
        return Samples(np.empty(0, dtype=np.int64), empty, empty, empty, empty, empty, np.empty(0, dtype=np.uint8))
    return Samples(*(np.concatenate([getattr(s, f) for s in parts]) for f in Samples.__dataclass_fields__))


def initial_vehicle_state(scenario: Scenario) -> VehicleState:
    """The scenario's initial state on every axle of its vehicle."""
    return same_state_on_every_axle(scenario.vehicle, scenario.initial_state, scenario.source)


def same_state_on_every_axle(vehicle: Vehicle, state: State, source: str,
                             field_name: str = "initial_state.tangential_force") -> VehicleState:
    """One axle's (v, omega, T) on every axle of `vehicle`; |T| must be within every axle's adhesion_force."""
    v, w, T = state
    n = vehicle.n_axles
    for axle in vehicle.axles:
        if abs(T) > axle.params.adhesion_force:
            raise ScenarioError(source, field_name, f"must satisfy |T| <= adhesion_force of every axle, got {T!r}")
    return VehicleState(v, (w,) * n, (T,) * n)


def make_plant(scenario: Scenario):
    """The composed vehicle of a vehicle scenario, at its initial state (railgrip_core.model.plant.Plant)."""
    return build_plant(scenario.plant_spec, scenario.physics_rate, initial_vehicle_state(scenario))


def simulate_vehicle(scenario: Scenario, progress=None):
    """A vehicle scenario headless, as fast as the machine allows: (VehicleSamples, Plant).

    With a `controller`, the loop is closed in-process (railgrip_core.control.loop): the driver's demand is
    the `torque` table's mean over each publish period, as `railgrip drive` sends it; the Plant then carries
    `closed_loop` (the driver's demand per sample, the control instants, a controller error if one stopped it).
    """
    from ..model.vehicle_samples import VehicleSamples
    plant = make_plant(scenario)
    if scenario.controller is not None:
        from ..control.loop import profile_demand, run_closed_loop
        scenario.controller.reset()
        result = run_closed_loop(plant, scenario.controller,
                                 profile_demand(scenario.torque, 1.0 / scenario.publish_rate),
                                 scenario.n_samples() / scenario.publish_rate, scenario.publish_rate,
                                 wheel_radius=[a.params.wheel_radius for a in scenario.vehicle.axles])
        plant.closed_loop = result
        if progress is not None:
            progress(1.0)
        return result.samples, plant
    per = scenario.steps_per_sample
    n_total = scenario.n_samples()
    block = max(1, int(round(scenario.publish_rate)))  # one second of samples per block
    parts = []
    done = 0
    while done < n_total:
        count = min(block, n_total - done)
        parts.append(plant.advance(scenario.demands(count * per, plant.dt, first_step=plant.step_count), per))
        done += count
        if progress is not None:
            progress(done / n_total)
    return VehicleSamples.concat(parts), plant
