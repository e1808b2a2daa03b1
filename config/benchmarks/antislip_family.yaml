# The anti-slip benchmark family: the yardstick every controller runs on with its defaults,
#   railgrip bench-control observer --out /tmp/bench_observer
# 30 cases around one base (the four-axle EMU rolling onto a 200 m wet patch, 0.6 of the paper's adhesion as
# in config/scenarios/control/), each group varying a few axes (railgrip_core/sweep/family.py).
# The held-out family (antislip_held_out.yaml) has other seeds, patches and demands: defaults are judged on both.
parameters: ../emu_bo2222bo.yaml
duration: 16.0                # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 200.0           # [Hz]: controller rates 50, 100 and 200 Hz divide it
drive: {time_constant: 0.02, max_power: 500000.0}   # [s], [W] per axle, as the control scenarios
seed: 1                       # speed reference noise of case k: seed 1 + k
vehicles:
  # Bo'2'2'2'Bo' (config/scenarios/emu_full_load_transfer.yaml): 172 t on four driven axles [m behind the first]
  emu4: {mass: 172000.0, axles: [0.0, 2.5, 68.0, 70.5], load_transfer: [-0.0659, 0.0541, -0.0541, 0.0659]}
  # one drive axle carrying its share, 43 t (the paper's reduction); the leading axle's load transfer
  emu1: {mass: 43000.0, axles: [0.0], load_transfer: [-0.0659]}
starts:
  rest: {speed: 0.0, patch_from: 0.0, ramp: 3.0}        # the leading axle on the patch; demand ramped over 3 s
  rolling: {speed: 4.0, patch_from: 15.0, ramp: 0.5}    # 4 m/s, the patch 15 m ahead
conditions:
  # `wet` is the wet patch of the control bags, 0.6 of the paper's adhesion (T0 13.2 kN, T01 7.92 kN).  Polach's
  # `wet` preset (mu0 0.30: T0 25.3 kN at Q = 84.4 kN) is grippier than this EMU's own rail (22 kN), so it is
  # no low-adhesion case here.
  wet: {factor: 0.6}
  leaves: {preset: leaves}    # mu0 0.05, A 0.4 (T0 4.2 kN)
  oil: {preset: oil}          # mu0 0.08, A 0.4 (T0 6.7 kN)
  factor_0.3: {factor: 0.3}   # the factor series (with wet's 0.6): the paper's T0 = 22 kN, T01 = 0.6 T0, scaled
  factor_0.45: {factor: 0.45}
  factor_0.5: {factor: 0.5}
demands:                      # x the patch's holding torque at rest (analysis.holding_torque)
  just_above: 1.1
  far_above: 1.8
base: {vehicle: emu4, start: rolling, condition: wet, patch: 200.0, demand: just_above,
       load_transfer: false, pulses_per_rev: 100, speed_noise: 0.01, controller_rate: 100.0}
groups:
  - {condition: [wet, leaves, oil, factor_0.3, factor_0.45, factor_0.5], start: [rest, rolling]}   # 12
  - {patch: [5.0, 500.0], demand: [just_above, far_above]}                                         # 4
  - {load_transfer: [true], start: [rest, rolling], condition: [wet, leaves]}                       # 4
  - {pulses_per_rev: [60, 300], speed_noise: [0.0, 0.02]}                                          # 4
  - {vehicle: [emu1], start: [rest, rolling], condition: [wet, leaves]}                             # 4
  - {controller_rate: [50.0, 200.0]}                                                               # 2
