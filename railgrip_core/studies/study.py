"""Every reference controller against open loop on the single-axle plant (the bridge), in two cases: a demand
ramped above the adhesion limit on good rail, and a patch of lower grip under a demand it cannot hold.  Prints
the metrics of docs/control.md:

    python -m railgrip_core.studies.study [PARAMS_FILE]

The whole-vehicle runs from bags replace this table once railgrip_core.model.plant exists; this one is the
reference the tests (tests/test_control.py) hold the controllers to.
"""

from __future__ import annotations

import sys

from ..runs.events import axle_metrics, holding_torque
from ..model.params import ModelParams, load_params_file
from ..model.profiles import TorqueProfile
from ..control import Controller, controller_from_mapping
from ..control.loop import profile_demand, run_closed_loop
from ..control.single_axle import SingleAxlePlant

PUBLISH_RATE = 1000.0  # [Hz]


class OpenLoop(Controller):
    """Passes the driver's demand: the plant without a controller."""

    name = "open_loop"

    def command(self, m):
        return m.demand


def cases(p: ModelParams) -> dict[str, tuple[TorqueProfile, float, list]]:
    """name -> (demand, duration [s], adhesion changes of the plant)."""
    patch_t0 = 15000.0
    return {
        "above the limit (ramp to 27 kN·m in 5 s)": (
            TorqueProfile.from_pairs([[0.0, 0.0], [5.0, 27000.0]]), 15.0, []),
        "patch 8-14 s (T0 15 kN) under 20 kN·m": (
            TorqueProfile.from_pairs([[0.0, 0.0], [4.0, 20000.0]]), 16.0,
            [(8.0, {"adhesion_force": patch_t0, "sliding_force": 0.6 * patch_t0}),
             (14.0, {"adhesion_force": p.adhesion_force, "sliding_force": p.sliding_force})]),
    }


def controllers(p: ModelParams) -> dict[str, dict]:
    """The reference laws as the exact-sensor study has them: the `exact_sensor` set of defaults (base.py; the
    registered defaults are the family's, for tooth wheels and a noisy speed reference)."""
    return {"reduce_on_slip": {"type": "reduce_on_slip", "defaults": "exact_sensor"},
            "slip_speed": {"type": "slip_speed", "defaults": "exact_sensor"},
            "observer": {"type": "observer", "defaults": "exact_sensor", "inertia": p.inertia}}


def run_metrics(p: ModelParams, run) -> list:
    """Axle 1's metrics (analysis.axle_metrics) of a closed-loop run on the single-axle plant."""
    s = run.samples
    slip_speed = p.wheel_radius * s.wheel_speed[:, 0] - s.vehicle_speed
    return axle_metrics(s.t, run.driver_demand[:, 0], holding_torque(p, s.adhesion_force[:, 0], s.vehicle_speed),
                        s.tangential_force[:, 0], s.adhesion_force[:, 0], s.slipped[:, 0], slip_speed,
                        s.slip_velocity[:, 0])


def run_case(p: ModelParams, controller: Controller, demand: TorqueProfile, duration: float, changes: list):
    """The closed-loop run of one case."""
    return run_closed_loop(SingleAxlePlant(p, adhesion_changes=changes), controller,
                           profile_demand(demand, 1.0 / PUBLISH_RATE), duration, PUBLISH_RATE)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = load_params_file(argv[0] if argv else "config/emu_bo2222bo.yaml")
    print("| case | controller | interval [s] | utilisation | slip events | longest stick-slip [s] | "
          "re-adhesion [s] | peak r·ω−v [m/s] | rms r·ω−v [m/s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case, (demand, duration, changes) in cases(p).items():
        ctrls = {"open loop": OpenLoop(), **{k: controller_from_mapping(d) for k, d in controllers(p).items()}}
        for name, ctrl in ctrls.items():
            for m in run_metrics(p, run_case(p, ctrl, demand, duration, changes)):
                print(f"| {case} | {name} | {m.start:.3f}–{m.end:.3f} | {100 * m.utilisation:.2f} % | "
                      f"{m.slip_events} | {m.longest_vibration:.2f} | {m.readhesion_time:.3f} | "
                      f"{m.peak_slip_speed:.3f} | {m.rms_slip_speed:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
