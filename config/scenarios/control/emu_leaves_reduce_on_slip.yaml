# issue 8: the four-axle EMU of ../emu_full_wet_patch.yaml on a leaf-film patch from 20 m to 200 m (track preset leaves),
# 16 kN·m per axle demanded from 1 m/s (above the patch's limit), under reduce_on_slip.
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
controller: {type: reduce_on_slip, rate: 100.0, defaults: exact_sensor, speed_tracking_time: 0.3, slip_filter_time: 0.05}
# speed_tracking_time: v_ref through a ramp tracker (0.3 s: 1 % radar noise down to ~0.2 %, no lag while
# accelerating); slip_filter_time: 50 ms on the slip acceleration (tooth-wheel edge timing at 26 ms per pulse at
# 1 m/s).  Other parameters: the defaults (docs/control.md).
