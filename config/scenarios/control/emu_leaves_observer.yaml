# issue 8: the four-axle EMU of ../emu_full_wet_patch.yaml on a leaf-film patch from 20 m to 200 m (track preset leaves),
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
  - {from: 20.0, to: 200.0, preset: leaves}         # leaf film [m]: mu0 0.05 (T0 4.2 kN), T01 0.4 T0, limit ~4.1 kN·m
sensors: {pulses_per_rev: 100, speed_noise: 0.01, seed: 1}
torque: [[0.0, 0.0], [0.5, 16000.0], [24.0, 16000.0]]   # driver's demand per axle [s, N·m]
controller:
  {type: observer, rate: 100.0, defaults: exact_sensor, speed_tracking_time: 0.3, filter_time: 0.015, min_speed: 3.0, spin_excess: 0.1,
   detection_delay: 0.15, hold_time: 0.2, resume_fraction: 0.85, probe_rate: 5000.0, probe_confirm_time: 0.15,
   dwell_fraction: 0.98, dwell_probe_rate: 15.0, slip_force_ratio: 0.85, force_backoff: 0.4,
   dwell_backoff: 0.55, backoff_factor: 0.65, min_drop: 800.0, recut_force_backoff: 0.2}
# inertia from the axle parameters (J = 1210 kg m^2); filter_time 15 ms on d omega/dt (the tooth wheel's edge
# timing; 10 ms lets the ripple pass as slips, 20 ms smooths the slip's own drop away: docs/control.md).
# The wet patch's dwelling settings (emu_wet_observer.yaml, docs/control.md) with two changes for the leaf film,
# where T01 = 0.4 T0: re-adhesion needs M < M* ~ 0.7 of the limit, so the cuts go to 0.65 (0.75 keeps it
# slipping), and the drop T0 -> T01 is 2.5 kN, so min_drop is 800 N (2000 N sees only part of the slips).
# With the wet settings unchanged the leaf film stick-slips 2.9-6.8 s per axle (measured, docs/control.md).
# The rear bogie (axles 3-4) needs four more (docs/control.md, "the rear bogie on leaves"): it meets the patch at
# ~10 m/s with the leading bogie already on it, so (1) its dry creep slip alpha V T is 0.36 m/s, twice the leading
# axles', and all of it above the leaf film's 0.08 m/s must be shed; (2) the vehicle accelerates at ~0.2 m/s^2 instead
# of ~0.5, so the wheel sheds the spin by its own deceleration r (2 r T_mean - M) / J alone; (3) T_hat at detection
# is still ~12-15 kN (the 15 ms filter over the jump from 18 kN), so a cut of 0.8 x 2 r T_hat left 8-10 kN·m, twice
# the patch's ~4 kN·m limit, spinning the wheel up by ~0.4 m/s over the hold.  Hence force_backoff 0.4 (the entry
# cut near the limit), recut_force_backoff 0.2 (a re-cut after the spin grew sheds it at ~0.8 m/s^2 instead of
# ~0.25), detection_delay 0.15 s (a slip seen late, on the spin, otherwise remembers a torque above the limit and
# the remembered limit ratchets up from slip to slip) and dwell_backoff 0.55 (0.65 of that torque stayed at M*
# once the whole vehicle is on the leaf film, where M*/M_lim -> 0.7: the spin neither grew nor fell).
