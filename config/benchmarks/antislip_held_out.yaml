# The held-out anti-slip family: the same axes as antislip_family.yaml with other seeds, patches, demands,
# speeds and sensors, never used to choose a default (the check against tuning to the family).
#   railgrip bench-control observer --family config/benchmarks/antislip_held_out.yaml --out /tmp/held_out
parameters: ../emu_bo2222bo.yaml
duration: 16.0                # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 200.0           # [Hz]
drive: {time_constant: 0.02, max_power: 500000.0}
seed: 101
vehicles:
  emu4: {mass: 172000.0, axles: [0.0, 2.5, 68.0, 70.5], load_transfer: [-0.0659, 0.0541, -0.0541, 0.0659]}
  emu1: {mass: 43000.0, axles: [0.0], load_transfer: [-0.0659]}
starts:
  rest: {speed: 0.0, patch_from: 0.3, ramp: 2.0}
  rolling: {speed: 6.0, patch_from: 25.0, ramp: 1.0}
conditions:
  wet: {factor: 0.55}         # a wetter patch than the family's (antislip_family.yaml: why not Polach's preset)
  leaves: {preset: leaves}
  oil: {preset: oil}
  factor_0.35: {factor: 0.35}
  factor_0.5: {factor: 0.5}
  factor_0.4: {factor: 0.4}
demands:
  just_above: 1.25
  far_above: 1.6
base: {vehicle: emu4, start: rolling, condition: factor_0.5, patch: 300.0, demand: just_above,
       load_transfer: false, pulses_per_rev: 120, speed_noise: 0.015, controller_rate: 100.0}
groups:
  - {condition: [wet, leaves, oil, factor_0.35, factor_0.5, factor_0.4], start: [rest, rolling]}   # 12
  - {patch: [40.0, 400.0], demand: [far_above]}                                                    # 2
  - {load_transfer: [true], start: [rest, rolling], condition: [factor_0.5, oil]}                   # 4
  - {pulses_per_rev: [80, 200], speed_noise: [0.005]}                                              # 2
  - {vehicle: [emu1], start: [rest, rolling], condition: [factor_0.4, oil]}                         # 4
  - {controller_rate: [50.0, 200.0]}                                                               # 2
