"""The ideal anti-slip controller of the benchmark: the yardstick a real one's distance is measured against.

It is not a controller a vehicle could have: it reads the plant's ground truth (the T0 under every axle with the
load transfer, and ahead of it on the track, and the true speed), which `Measurement` never carries.  So it is
not registered, and the bench builds it around the plant it runs on.

Law, per axle: command = min(demand, margin x M_hold(min(T0 now, T0 ahead), v)), M_hold the torque the contact
holds on a slow ramp (`analysis.holding_torque`, docs/model.md), "ahead" the grip `preview` [m/s x s] further on,
so a patch is met with the torque already down and the axle's ringing after the cut died out.  margin 0.98:
the contact is held 2 % below its limit, as close as a real controller could dwell (the observer's dwell
fraction).

Recovery: a contact that slips at 0.98 of its limit stays stick-slipping for as long as M > M* =
2 r (1 + J/(m r^2)) (T0 + T01)/2 (docs/model.md, ~0.8 of the limit for T01 = 0.6 T0, ~0.7 for leaves), so after
a slip onset on an axle (the plant's onset counter) the ideal commands at most `recovery_margin` x M* of the
T0, T01 under it until it has re-adhered: no onset for `recovery_time` and the true slip speed r omega - v back
within the creep slip alpha (r omega + v) T0 of adhesion; then the limit again.
"""

from __future__ import annotations

from ..runs.events import holding_torque
from ..control.base import Controller, Measurement, Param, clip_traction


class IdealController(Controller):
    name = "ideal"
    PARAMETERS = {
        "margin": Param(0.98, "-", "fraction of the holding torque commanded", "2 % below the limit", positive=True,
                        maximum=1.0),
        "preview_time": Param(1.0, "s", "the grip this far ahead (at the true speed) counts too",
                              "a cut just before a patch rings the axle (the 3.5 Hz contact mode) and the first "
                              "swing slipped at 0.1 s (measured); cut 1 s ahead, on the better rail, it has died"),
        "preview_distance": Param(0.05, "m", "and at least this far ahead", "the distance a start from rest "
                                  "covers in the first periods"),
        "recovery_margin": Param(0.9, "-", "after a slip, at most this fraction of M* until re-adhered",
                                 "below M*, where the spin stops growing (docs/model.md)", positive=True,
                                 maximum=1.0),
        "recovery_time": Param(0.25, "s", "re-adhered: no slip onset for this long (and the spin worked off)",
                               "the metrics' gap that ends a vibration interval (analysis.DEFAULT_MAX_GAP)",
                               positive=True),
    }

    def __init__(self, plant, rate: float | None = None, **params):
        self.plant = plant
        super().__init__(rate, **params)

    def reset(self) -> None:
        self._onsets = list(self.plant.onsets)
        self._slip_at: list[float | None] = [None] * self.plant.n_axles  #: last onset seen while recovering [s]

    def recovering(self, k: int, t: float, t0: float, v: float) -> bool:
        """Axle k slipped and has not re-adhered yet (class docstring), from the plant's ground truth."""
        plant, p = self.plant, self.plant.vehicle.axles[k].params
        if plant.onsets[k] > self._onsets[k]:
            self._onsets[k], self._slip_at[k] = plant.onsets[k], t
        if self._slip_at[k] is None:
            return False
        rw = p.wheel_radius * plant.state.wheel_speed[k]
        if t - self._slip_at[k] >= self.recovery_time - 1e-9 and rw - v <= p.creep_alpha * (rw + v) * t0:
            self._slip_at[k] = None
        return self._slip_at[k] is not None

    @staticmethod
    def re_adhesion_torque(p, t0: float, t01: float) -> float:
        """M* of docs/model.md for the grip (T0, T01) [N] under the axle: the torque below which a spin
        stops growing [N·m]."""
        r = p.wheel_radius
        return 2.0 * r * (1.0 + p.inertia / (p.mass * r * r)) * 0.5 * (t0 + t01)

    def command(self, m: Measurement) -> tuple[float, ...]:
        plant = self.plant
        v = plant.state.vehicle_speed
        out = []
        grips = plant.current_grips()
        base = plant._base_grips()
        ahead = self.preview_distance + abs(v) * self.preview_time
        for k, axle in enumerate(plant.vehicle.axles):
            t0_now, t01_now = grips[k]
            t0 = t0_now
            if plant.track is not None:
                share = t0 / base[k][0] if base[k][0] > 0.0 else 1.0  # load transfer on this axle now
                x = plant.position - axle.position
                t0 = min(t0, plant.track.grip(x + ahead, axle.params)[0] * share)
            limit = self.margin * float(holding_torque(axle.params, t0, v))
            if self.recovering(k, m.t, t0_now, v):
                limit = min(limit, self.recovery_margin * self.re_adhesion_torque(axle.params, t0_now, t01_now))
            out.append(clip_traction(min(limit, m.demand[k]), m.demand[k]))
        return tuple(out)
