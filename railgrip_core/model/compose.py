"""The one place a plant is built: a `PlantSpec` (the vehicle and its parts) from a scenario mapping or from a
bag's provenance, and `build_plant` that makes the `plant.Plant` of a spec at a physics rate and initial state.

Every caller goes through here: `railgrip simulate` and the closed loop (`scenario.make_plant`), the node
(`railgrip_ros.sim_node`, from its `vehicle_file`), the sweep (through `make_plant`) and re-simulation
(`vehicle_resim.plant_from_provenance`).  The single-axle layout (a scenario, a bag or a node without a vehicle)
is the vehicle with N = 1 of `single_axle_spec`, built by `build_single_axle`.  So a new part of the plant (a contact law's key, a sensor) is parsed
in one place and reaches every path at once.

The two sources differ in one thing only: a scenario gives the vehicle as `vehicle: {mass, axles: [{position,
<parameter overrides>}], load_transfer}` on a parameter file's model, a provenance record as the resolved
values (`vehicle.vehicle_as_dict`: every axle's full parameters), so a bag re-simulates from the bag alone.
The other parts (`drive`, `track`, `sensors`) are recorded as given and parsed by the same functions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from ..errors import ScenarioError
from .params import ModelParams
from .vehicle import Vehicle, VehicleState, Wheelset, vehicle_from_mapping

#: the scenario keys that describe the plant (the rest of a scenario says how it is driven)
PLANT_KEYS = ("vehicle", "drive", "track", "sensors", "contact")


@dataclass(frozen=True)
class PlantSpec:
    """What a plant is made of: the vehicle, its traction drive, the track's adhesion, the sensors and the contact
    law (None for each part: the ideal drive, the vehicle's own grip everywhere, exact measurements, the default
    law `lewandowski`)."""

    vehicle: Vehicle
    drive: Any = None  #: drive.DriveSpec or None
    track: Any = None  #: track.Track or None
    sensors: Any = None  #: sensors.SensorSpec or None
    contact: Any = None  #: contact.ContactLaw (from the `contact` key, contact.contact_from_mapping) or None


def parts_from_mapping(doc: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The `drive`, `track`, `sensors` and `contact` of a scenario mapping or provenance record, each parsed (and
    its errors named, as ScenarioErrors) by its own module; absent keys are left out."""
    parts: dict[str, Any] = {}
    if doc.get("contact") is not None:
        from .contact import contact_from_mapping
        parts["contact"] = contact_from_mapping(doc["contact"], source)
    if doc.get("drive") is not None:
        from .drive import DriveSpec
        parts["drive"] = DriveSpec.from_mapping(doc["drive"], source)
    if doc.get("track") is not None:
        from .track import Track
        parts["track"] = Track.from_list(doc["track"], source)
    if doc.get("sensors") is not None:
        from .sensors import SensorSpec
        parts["sensors"] = SensorSpec.from_mapping(doc["sensors"], source)
    return parts


def _axle_contact_blocks(doc: Mapping[str, Any]) -> list:
    """Each axle's own `vehicle.axles[i].contact` block (None where it gives none)."""
    vehicle = doc.get("vehicle")
    rows = vehicle.get("axles") if isinstance(vehicle, Mapping) else None
    if not isinstance(rows, list):
        return [None]
    return [row.get("contact") if isinstance(row, Mapping) else None for row in rows]


def contact_record(doc: Mapping[str, Any], source: str):
    """The resolved constants of a document's contact law for provenance (`ContactLaw.record`), or None when
    the law has none to record (the block is then recorded as given)."""
    from .contact import contact_for_vehicle
    law = contact_for_vehicle(doc.get("contact"), _axle_contact_blocks(doc), source)
    return None if law is None else law.record()


def spec_from_mapping(doc: Mapping[str, Any], params: ModelParams, source: str) -> PlantSpec:
    """The plant of a scenario document (or a node's `vehicle_file`) on the parameter file's model `params`; the
    contact law (the vehicle's `contact` block and each axle's own, `contact.contact_for_vehicle`) prepares the
    axles (Polach fills T0 = mu0 Q, T01 = A T0) and its declared grip constants are checked on every axle here
    (a ScenarioError naming the axle)."""
    from .contact import contact_for_vehicle
    from ..errors import ParameterError
    parts = parts_from_mapping(doc, source)
    vehicle = vehicle_from_mapping(doc.get("vehicle"), params, source)
    axle_blocks = _axle_contact_blocks(doc)
    if any(b is not None for b in axle_blocks):
        parts["contact"] = contact_for_vehicle(doc.get("contact"), axle_blocks, source)
    law = parts.get("contact")
    if law is not None:
        try:
            vehicle = law.prepare(vehicle)
        except ParameterError as err:
            raise ScenarioError(source, err.field, err.reason) from None
        except ValueError as err:
            raise ScenarioError(source, "contact", str(err)) from None
        for i, axle in enumerate(vehicle.axles):
            try:
                law.check_constants(axle.params.as_dict())
            except ParameterError as err:
                raise ScenarioError(source, f"vehicle.axles[{i}].{err.field}", err.reason) from None
    return PlantSpec(vehicle, **parts)


def vehicle_from_record(record: Mapping[str, Any]) -> Vehicle:
    """The Vehicle of a provenance record's `vehicle` entry (`vehicle.vehicle_as_dict`)."""
    return Vehicle(float(record["mass"]), tuple(Wheelset(ModelParams(**a["params"]), float(a["position"]),
                                                         float(a["load_transfer"])) for a in record["axles"]))


def spec_from_provenance(provenance: Mapping[str, Any], source: str) -> PlantSpec:
    """The plant a vehicle run was recorded with, from its provenance (`scenario.vehicle_provenance_record`).
    Errors: KeyError, TypeError, ValueError or ScenarioError (the caller names the bag)."""
    return PlantSpec(vehicle_from_record(provenance["vehicle"]), **parts_from_mapping(provenance, source))


def build_plant(spec: PlantSpec, physics_rate: float, state: VehicleState | None = None):
    """The Plant of `spec` stepping at `physics_rate` [Hz] from `state` (None: at rest)."""
    from .plant import Plant
    return Plant(spec.vehicle, physics_rate, state, drive=spec.drive, track=spec.track, sensors=spec.sensors,
                 contact=spec.contact)


def single_axle_spec(params: ModelParams) -> PlantSpec:
    """The single-axle layout as the vehicle with N = 1: one axle carrying the whole mass `params.mass`, the ideal
    drive, exact measurements, stepped by `lewandowski.SingleAxleKernel` (the arithmetic of `solver.py`, which
    the single-axle bags hold; the kernel's docstring says why it is not the coupled step's)."""
    from .lewandowski import SingleAxleKernel
    return PlantSpec(Vehicle(params.mass, (Wheelset(params),)), contact=SingleAxleKernel())


def build_single_axle(params: ModelParams, physics_rate: float, state=None):
    """The Plant of `single_axle_spec(params)` at `physics_rate` [Hz] from `state` (v [m/s], omega [rad/s],
    T [N]; None: at rest), checked by `solver.check_state` (a ValueError names the field)."""
    from .solver import REST, check_state
    v, w, T = check_state(REST if state is None else state, params)
    return build_plant(single_axle_spec(params), physics_rate, VehicleState(v, (w,), (T,)))
