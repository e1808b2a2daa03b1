# The paper's run (Lewandowski et al. 2022, Figs. 5-8): 13.7 s from rest, the axle torque rising past the
# adhesion limit, self-excited vibrations from t1 ~ 4.25 s until t2 ~ 6 s.
# Fig. 5 is not given as numbers; this table is chosen to match the paper's two stated times with its stated
# parameters: the rise of 5111 N·m/s crosses the model's adhesion limit (21.6 kN·m at the axle, not the paper's
# M0 = 18.5 kN·m: docs/model.md, "Thresholds") at 4.23 s, and the fall after 4.5 s works off the wheel spin the
# vibrations built up by ~6.0 s (docs/model.md, "What ends the vibrations").
parameters: ../emu_bo2222bo.yaml
duration: 13.7                # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 1000.0          # [Hz]
initial_state: {vehicle_speed: 0.0, wheel_speed: 0.0, tangential_force: 0.0}
torque: [[0.0, 0.0], [4.5, 23000.0], [5.5, 13500.0], [13.7, 8000.0]]   # axle torque M [s, N·m]
