# The paper's scenario on the track row of polach_paper_emu.yaml under the paper's own law: the base of
# config/sweeps/polach_onset_paper_law.yaml, the map beside Polach's (docs/contact_models.md).  Only `contact`
# differs from polach_paper_emu.yaml: factor x mu0 is factor x T0 and x T01 of the parameter file here.
parameters: ../emu_bo2222bo.yaml
duration: 13.7                # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 1000.0          # [Hz]
initial_state: {vehicle_speed: 0.0, wheel_speed: 0.0, tangential_force: 0.0}
vehicle: {axles: [{position: 0.0}]}
track:
  - {from: 0.0, to: 100000.0, factor: 1.0}         # [m]: the whole run; factor x mu0
contact: lewandowski
torque: [[0.0, 0.0], [4.5, 23000.0], [5.5, 13500.0], [13.7, 8000.0]]   # axle torque M [s, N·m]
