# The paper's EMU on a wet rail: Polach's wet set (Polach 2005, Table 2; params.POLACH_SETS["wet"]):
# T0 = mu0*Q = 0.30*84366 N, T01 = A*T0 with A = 0.4, v0s = 1/B = 5 m/s.  The larger drop T0 - T01 than the
# paper's (A = 0.6) gives harder stick-slip.  The quasi-static threshold rises with T0 to 24828 N·m at the
# axle; the torque ramps past it at the paper run's slope, then falls.
parameters: ../emu_bo2222bo.yaml
overrides: {adhesion_force: 25309.8, sliding_force: 10123.92, friction_decay_velocity: 5.0}
duration: 9.0                 # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 1000.0          # [Hz]
initial_state: {vehicle_speed: 0.0, wheel_speed: 0.0, tangential_force: 0.0}
torque: [[0.0, 0.0], [5.087, 26000.0], [6.0, 15000.0], [9.0, 9000.0]]   # axle torque M [s, N·m]
