# Braking from 20 m/s in adhesion with the paper's EMU: the brake torque ramps past the braking threshold
# analysis.quasi_static_threshold(p, braking=True) = -21301 N·m at the axle (at any speed here: no Davis
# terms), the contact slips backwards in stick-slip vibrations, then the brake eases and grip returns.
# The run starts rolling without creep (r*omega = v, T = 0), which is the equilibrium of (7c) at T = 0.
# Measured (batch, 10 kHz): onset at 2.001 s, M = -22991 N·m, although the quasi-static threshold is crossed
# at 1.89 s: at V = r*omega + v = 40 m/s the creep term alpha*V*dT/dt of the fast ramp (15.3 kN·m/s) lets T lag M.
# Vibrations 2.00-3.15 s, 100 slip events.
parameters: ../emu_bo2222bo.yaml
duration: 6.0                 # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 1000.0          # [Hz]
initial_state: {vehicle_speed: 20.0, wheel_speed: 47.61904761904762, tangential_force: 0.0}   # omega = v / r
torque: [[0.0, 0.0], [0.5, 0.0], [2.0, -23000.0], [3.0, -13500.0], [6.0, -8000.0]]   # axle torque M [s, N·m]
