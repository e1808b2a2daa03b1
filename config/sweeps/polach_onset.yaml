# Loss of adhesion of the paper's EMU (one drive axle, the paper's 13.7 s run) over mu0 x the torque ramp,
# under Polach's creep-force law (docs/contact_models.md).
#   railgrip sweep config/sweeps/polach_onset.yaml --out /tmp/polach_onset --workers 2
# track.0.factor scales mu0 = 0.2608 (T0 = mu0 Q = 22 kN and T01 = 0.6 T0 together); torque_scale s multiplies the
# paper table (a rise of 5111 s N·m/s to 23 000 s N·m at 4.5 s).
scenario: ../scenarios/polach_paper_emu.yaml
grid:
  track.0.factor: [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2]
  torque_scale: [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]
metrics: [onset_time, onset_torque, peak_spin, slip_events]
map: {metric: [onset_torque, onset_time], x: track.0.factor, y: torque_scale}
