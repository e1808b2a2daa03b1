"""The contact-law contract and the registry of laws by name.

A contact law is the model of the wheel-rail contact of one axle: how the tangential force T per wheel follows
from the wheel's and the vehicle's motion.  `plant.Plant` composes the vehicle, drive, track, load transfer and
sensors around it and asks the law for the step; the rest of railgrip (controllers, sweeps, track presets,
sensors, topics) does not know which law runs.

A law is a subclass of `ContactLaw` registered by name (`register`), chosen by name (`contact_law("lewandowski")`,
the default) the way pvlib chooses a temperature or IAM model.  Writing one (the numbered rules of `ContactLaw`)
is one new module plus one `register(...)` line at the end of this module.

References: Lewandowski et al. 2022 (the first law, `lewandowski.py`); Polach, Wear 258 (2005) 992-1000 (the
creep-force law the seam is shaped for: algebraic F(s, w), no force state, no stick/slip inclusion).
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Mapping, Sequence

from ..errors import ParameterError

DEFAULT_LAW = "lewandowski"


class ContactLaw:
    """What a contact law is, and what the plant asks of it.

    A law must:

    1. Set `name` (its registry key) and `parameters`: the names of the grip constants it reads from each axle's
       `ModelParams`, declared once (pvlib's `_IAM_MODEL_PARAMS`); `mutable` lists those a run may change while
       it goes (a wet patch).  `check_constants` refuses a mapping that lacks one, naming it.  `block_keys` are
       the keys the scenario's `contact:` block may hold besides `model` (constants given there, not in the
       parameter file); `configure(block, source)` checks them and returns the law to use.  `derived` are those
       of `parameters` the law fills in itself (`prepare`, rule 7): a parameter file need not give them, and the
       paper's grip constants outside `parameters` may be absent under the law (params.GRIP_FIELDS).
    2. Implement `grip(params)`: the per-axle tuple of forces [N] the step works with at the axle's static load.
       The track replaces or scales it per segment and load transfer multiplies it by Q_i/Q; its first entry is
       the force the law can transmit at most (the "adhesion force" of the `adhesion_force` topic).
    3. Implement `vehicle_step(vehicle, state, torques, grips, dt, load_transfer)`: the reference step of the
       whole vehicle, a pure function returning (VehicleState, VehicleStepResult) as `vehicle.vehicle_step` does.
       The state's `tangential_force` is the law's force at the end of the step whether or not the law carries
       it as a state (Polach's does not: it is F(s, w) of the end speeds).
    4. Implement `regrip(force, grip, beta)`: what happens at once when the grip under an adhering axle changes
       (a track edge, a load change): returns (new force [N], slip [m], an onset 0/1).  A law without a force
       state returns its own force at the new grip with no slip and no onset.
    5. Implement `quasi_static_force(slip_velocity, rolling_speed, params)`: the steady creep-force curve [N]
       (for plots and the comparison of laws; not used by the step).
    6. Optionally implement the fast paths: `stick_constants(vehicle, dt)` and `stick_step(...)` (a closed form
       of the common step that returns None when it does not apply; the same bits as `vehicle_step`, tested),
       and `compiled()` returning the compiled loop and its slipping step (`stick_loop`; the step may be None,
       `polach_loop`) or None.  The loop is called as `stick_loop.run_sticking` is, with `stick_constants`'s
       (axles, body) as its first two arrays: a law without a closed form (stick_step None) returns there the
       constants of its loop.  The base class has none: the plant then takes every step through `vehicle_step`.
    7. Optionally, a law whose instance carries its own constants (built by `configure`, per axle by
       `configure_axles`): `prepare(vehicle)` returns the vehicle as the law runs it (ModelParams fields it
       derives from its constants filled in; the composition and the plant call it, so it must be idempotent),
       and `record()` the resolved constants for a bag's provenance, itself a `contact:` block that `configure`
       reads back.  The base class returns the vehicle itself and None (the block as given is recorded).
    """

    name: str = ""
    parameters: tuple[str, ...] = ()
    derived: tuple[str, ...] = ()
    mutable: frozenset[str] = frozenset()
    block_keys: tuple[str, ...] = ()

    def configure_axles(self, block: Mapping[str, Any], axle_blocks: Sequence[Any], source: str) -> "ContactLaw":
        """The law for a vehicle block and per-axle blocks (`contact_for_vehicle`).  A law whose constants come
        from the parameter file takes no per-axle keys besides `model` (an axle overrides parameters directly)."""
        from ..errors import ScenarioError
        for i, own in enumerate(axle_blocks):
            for key in own or {}:
                if key != "model":
                    raise ScenarioError(source, f"vehicle.axles[{i}].contact.{key}",
                                        f"is not a key of the `{self.name}` contact law")
        return self.configure(block, source)

    def configure(self, block: Mapping[str, Any], source: str) -> "ContactLaw":
        """The law a scenario's `contact:` block asks for; a key the law does not take is a ScenarioError naming
        `contact.<key>`.  Laws with constants in the block override this to build a configured copy."""
        from ..errors import ScenarioError
        for key in block:
            if key != "model" and key not in self.block_keys:
                takes = f"takes {', '.join(self.block_keys)}" if self.block_keys else "takes no constants here"
                raise ScenarioError(source, f"contact.{key}", f"is not a key of the `{self.name}` contact law (it "
                                                              f"{takes}; its grip constants come from the parameter "
                                                              f"file: {', '.join(self.parameters)})")
        return self

    def required_parameters(self) -> tuple[str, ...]:
        """The ModelParams fields a parameter file must give under this law: `parameters` less `derived`."""
        return tuple(k for k in self.parameters if k not in self.derived)

    def check_constants(self, values: Mapping[str, Any], source: str | None = None) -> None:
        """Raise ParameterError naming the first of the law's grip constants missing from `values` (absent or
        None)."""
        for key in self.parameters:
            if values.get(key) is None:
                raise ParameterError(key, None, f"is missing (the `{self.name}` contact law needs it)", source)

    def grip(self, params) -> tuple[float, ...]:
        raise NotImplementedError

    def vehicle_step(self, vehicle, state, torques: Sequence[float], grips, dt: float, load_transfer):
        raise NotImplementedError

    def regrip(self, force: float, grip: Sequence[float], beta: float) -> tuple[float, float, int]:
        raise NotImplementedError

    def quasi_static_force(self, slip_velocity, rolling_speed: float, params):
        raise NotImplementedError

    def stick_constants(self, vehicle, dt: float):
        return None

    def stick_step(self, constants, state, torques, grips, load_transfer):
        return None

    def compiled(self):
        return None

    def prepare(self, vehicle):
        return vehicle

    def record(self):
        return None


_LAWS: dict[str, "Callable[[], ContactLaw] | str"] = {}
_INSTANCES: dict[str, ContactLaw] = {}


def register(name: str, factory: "Callable[[], ContactLaw] | str") -> None:
    """Make a law available by name; `factory()` builds it (once, on first use).  `factory` may be the import
    path of the law's class, `module:Class` (`.polach:Polach`: relative to this package), imported on first use:
    so this module, the contract every law imports, imports no law."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"a contact law's name must be a non-empty string, got {name!r}")
    if isinstance(factory, str) and factory.count(":") != 1:
        raise ValueError(f"a contact law's import path must be `module:Class`, got {factory!r}")
    _LAWS[name] = factory
    _INSTANCES.pop(name, None)


def _build(factory: "Callable[[], ContactLaw] | str") -> ContactLaw:
    if isinstance(factory, str):
        module, _, cls = factory.partition(":")
        factory = getattr(importlib.import_module(module, __package__), cls)
    return factory()


def contact_law(law: "str | ContactLaw | None" = None) -> ContactLaw:
    """The law of that name (None: the default, `lewandowski`), or `law` itself if it is a ContactLaw."""
    if isinstance(law, ContactLaw):
        return law
    name = DEFAULT_LAW if law is None else law
    if name not in _LAWS:
        raise ParameterError("contact.model", name, f"is not a contact law (known: {', '.join(sorted(_LAWS))})")
    if name not in _INSTANCES:
        _INSTANCES[name] = _build(_LAWS[name])
    return _INSTANCES[name]


def contact_from_mapping(block: Any, source: str) -> ContactLaw | None:
    """The scenario key `contact: {model: <name>, ...}` (or just `contact: <name>`): the law, or None when the
    key is absent (the default law).  Errors are ScenarioErrors naming the field."""
    from ..errors import ScenarioError
    if block is None:
        return None
    if isinstance(block, str):
        block = {"model": block}
    if not isinstance(block, Mapping) or "model" not in block:
        raise ScenarioError(source, "contact", f"must be a mapping with a `model` (known: {', '.join(known_laws())}), "
                                               f"got {block!r}")
    try:
        law = contact_law(str(block["model"]))
    except ParameterError as err:
        raise ScenarioError(source, "contact.model", f"{err.reason}, got {err.value!r}") from None
    return law.configure(block, source)


def model_of(doc: Mapping[str, Any]) -> str | None:
    """The name of the contact law a scenario document asks for (its `contact`, else an axle's own block), or
    None for the default; known names only, so that the parameter file is read for the right law before the
    blocks are parsed (`contact_for_vehicle` names any error in them)."""
    blocks = [doc.get("contact")]
    vehicle = doc.get("vehicle")
    if isinstance(vehicle, Mapping) and isinstance(vehicle.get("axles"), list):
        blocks += [row.get("contact") for row in vehicle["axles"] if isinstance(row, Mapping)]
    for block in blocks:
        name = block if isinstance(block, str) else block.get("model") if isinstance(block, Mapping) else None
        if name in _LAWS:
            return name
    return None


def known_laws() -> tuple[str, ...]:
    return tuple(sorted(_LAWS))


def contact_for_vehicle(block: Any, axle_blocks: Sequence[Any], source: str) -> ContactLaw | None:
    """The law of a vehicle whose axle i may give its own `vehicle.axles[i].contact` block beside the vehicle's
    `contact` (`contact_from_mapping`).  An axle's block may omit `model` (the vehicle's); one law runs all axles.
    The law's `configure_axles` merges the blocks.  ScenarioErrors name the field."""
    from ..errors import ScenarioError
    if all(b is None for b in axle_blocks):
        return contact_from_mapping(block, source)
    vehicle = {"model": block} if isinstance(block, str) else block
    if vehicle is not None and not isinstance(vehicle, Mapping):
        return contact_from_mapping(vehicle, source)  # its error
    names = []
    for i, own in enumerate(axle_blocks):
        where = f"vehicle.axles[{i}].contact"
        if own is not None and not isinstance(own, Mapping):
            raise ScenarioError(source, where, f"must be a mapping of the axle's own contact constants, got {own!r}")
        name = (own or {}).get("model", (vehicle or {}).get("model", DEFAULT_LAW))
        if name not in _LAWS:
            raise ScenarioError(source, f"{where}.model", f"is not a contact law (known: {', '.join(known_laws())}), "
                                                          f"got {name!r}")
        if names and name != names[0]:
            raise ScenarioError(source, f"{where}.model", f"differs from axle 0's `{names[0]}`: one contact law runs "
                                                          f"all axles of a vehicle, got {name!r}")
        names.append(name)
    return contact_law(names[0]).configure_axles(vehicle or {"model": names[0]}, axle_blocks, source)


register("lewandowski", ".lewandowski:Lewandowski")
register("polach", ".polach:Polach")  # by name alone it has no constants: `configure` builds the law from a block
