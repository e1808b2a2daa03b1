# issue 8: the four-axle EMU of ../emu_full_wet_patch.yaml on a wet patch from 20 m to 200 m (0.6 of the paper's adhesion),
# 16 kN·m per axle demanded from 1 m/s (above the patch's limit), under the observer.
# Sensors as a real unit has them: a 100-pulse tooth wheel per axle (edge timing; railway practice 60-300) and
# a speed reference with 1 % noise (a 24 GHz Doppler radar, anchors.md "Sensors"; a trailer axle's tooth
# wheel would be better than that, so 1 % is the harder case).  24 s: the last axle (70.5 m back) meets the
# patch at ~14.5 s and has ~9 s on it, the leading one leaves it at ~22.8 s (200 m); longer, the drive reaches its
# 500 kW limit at ~16.5 m/s.  200 Hz publish rate keeps the 8 bags under 35 MB; control runs at 100 Hz.
parameters: ../../emu_bo2222bo.yaml
duration: 24.0                # [s] (18 s before: the rear bogie had < 2 s on the patch)
physics_rate: 10000.0         # [Hz]
publish_rate: 200.0           # [Hz]
initial_state: {vehicle_speed: 1.0, wheel_speed: 2.380952380952381, tangential_force: 0.0}   # omega = v / r
vehicle:
  mass: 172000.0              # [kg]
  axles: [{position: 0.0}, {position: 2.5}, {position: 68.0}, {position: 70.5}]   # [m] behind the leading axle
drive: {time_constant: 0.02, max_power: 500000.0}   # [s], [W] per axle
track:
  - {from: 20.0, to: 200.0, factor: 0.6}            # wet patch [m]: T0 13.2 kN, limit ~12.9 kN·m
sensors: {pulses_per_rev: 100, speed_noise: 0.01, seed: 1}
torque: [[0.0, 0.0], [0.5, 16000.0], [24.0, 16000.0]]   # driver's demand per axle [s, N·m]
controller:
  {type: observer, rate: 100.0, defaults: exact_sensor, speed_tracking_time: 0.3, filter_time: 0.015, min_speed: 3.0, spin_excess: 0.1,
   detection_delay: 0.08, hold_time: 0.2, resume_fraction: 0.85, probe_rate: 5000.0, probe_confirm_time: 0.15,
   dwell_fraction: 0.98, dwell_probe_rate: 15.0, slip_force_ratio: 0.85, force_backoff: 0.8,
   dwell_backoff: 0.75}
# inertia from the axle parameters (J = 1210 kg m^2); filter_time 15 ms on d omega/dt (the tooth wheel's edge
# timing; 10 ms lets the ripple pass as slips, 20 ms smooths the slip's own drop away: docs/control.md).
# The dwelling settings (docs/control.md, "observer on the whole vehicle"): no T_hat detection below 3 m/s
# (< 1 tooth-wheel edge per control period: the false cuts at 0.4-2.1 s of the 18 s bag); a slip also when the
# slip speed runs 0.1 m/s above its 0.5 s mean (a gradual stick-slip T_hat misses); the slip torque is the
# command 80 ms before detection; onto the patch the cut is 0.8 x 2r T_hat (below M*) and the limit at most
# 2r T_hat / 0.85; a slip found by a probe marks the limit: cut to 0.75 of it, back to 0.98 of it and dwell,
# probing at 15 N·m/s (one probe slip per ~15 s).
