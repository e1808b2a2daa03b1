# The paper's EMU: four modules, Bo'2'2'2'Bo', 172 t, four 500 kW motors, z_p = 5.8, r = 0.420 m,
# reduced to one drive axle (Lewandowski et al. 2022, section III).  ROS 2 parameter file of the node
# `railgrip_sim`; the batch command and the tests read the same file.  SI units throughout.
railgrip_sim:
  ros__parameters:
    mass: 43000.0                 # m [kg], vehicle mass per drive axle
    inertia: 1210.0               # J [kg·m²], rotor + transmission + wheelset, reduced to the axle
    wheel_radius: 0.42            # r [m]
    gear_ratio: 5.8               # z_p [-]
    wheel_load: 84366.0           # Q [N], wheel load on one wheel
    adhesion_force: 22000.0       # T0 [N]  (mu0 = T0/Q = 0.261)
    sliding_force: 13200.0        # T01 [N] (mu1 = 0.156, i.e. Polach's A = T01/T0 = 0.6)
    # v0s is not given in the paper.  phi of eq. (5b) is Polach's falling friction with v0s = 1/B; his published
    # B are 0.6 s/m (dry, mu0 0.55) and 0.2 s/m (wet, mu0 0.30).  The paper's mu0 = 0.26 is nearest his wet set,
    # so v0s = 1/0.2 = 5.0 m/s.  The choice barely matters: the frictional slips of this model are impulses that
    # only see phi(0+) = T0 and phi(large) ~ T01 (docs/model.md, "How results depend on v0s", measured there).
    friction_decay_velocity: 5.0  # v0s [m/s]
    creep_alpha: 0.000001         # alpha [1/N]
    creep_beta: 0.0000007         # beta [m/N]
    resistance_force: 0.0         # F_opr [N]: "rolling resistance has been omitted"
    resistance_torque: 0.0        # M_opr [N·m]
