# The paper's scenario (paper_emu.yaml: the EMU reduced to one drive axle, 13.7 s from rest) under Polach's
# creep-force law (Polach 2005; docs/contact_models.md).  The rail's friction is the paper's in Polach's form,
# as in polach_emu_wet_patch.yaml: mu0 = T0/Q = 22000/84366 = 0.2608, A = T01/T0 = 0.6, B = 1/v0s = 0.2 s/m;
# Polach's wet reduction factors (k_A = 0.3, k_S = 0.1); steel, G = 8.1e10 Pa, Kalker's c11 = 4.12, semi-axes
# a = b = 6 mm, so C = 3 G c11 / (8 a) = 2.08575e13 N/m³ (polach.contact_stiffness).
# The track row covers the whole run with factor 1.0: the knob of the sweep config/sweeps/polach_onset.yaml,
# which scales mu0 (T0 = mu0 Q and T01 = A T0 together) for either contact law.
parameters: ../emu_bo2222bo.yaml
duration: 13.7                # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 1000.0          # [Hz]
initial_state: {vehicle_speed: 0.0, wheel_speed: 0.0, tangential_force: 0.0}
vehicle: {axles: [{position: 0.0}]}
track:
  - {from: 0.0, to: 100000.0, factor: 1.0}         # [m]: the whole run; factor x mu0
contact:
  model: polach
  preset: wet
  friction_coefficient: 0.2608     # mu0 [-]
  friction_ratio: 0.6              # A [-]
  contact_stiffness: 2.08575e13    # C [N/m³]
  semi_axes: [0.006, 0.006]        # [a, b] [m]
torque: [[0.0, 0.0], [4.5, 23000.0], [5.5, 13500.0], [13.7, 8000.0]]   # axle torque M [s, N·m]
