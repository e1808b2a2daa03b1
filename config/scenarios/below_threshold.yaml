# The paper's EMU (Lewandowski et al. 2022) under a torque that stays below the adhesion limit: no slip expected.
# The ramp has the paper run's slope (5111 N·m/s) but stops at 19000 N·m, 0.88 of the model's quasi-static
# threshold of 21561 N·m at the axle (analysis.quasi_static_threshold; docs/model.md, "Thresholds"), so the
# peak tangential force stays near 0.88 T0.  8 s keep the bag small.
parameters: ../emu_bo2222bo.yaml
duration: 8.0                 # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 1000.0          # [Hz]
initial_state: {vehicle_speed: 0.0, wheel_speed: 0.0, tangential_force: 0.0}
torque: [[0.0, 0.0], [3.717, 19000.0], [5.0, 19000.0], [6.5, 8000.0], [8.0, 8000.0]]   # axle torque M [s, N·m]
