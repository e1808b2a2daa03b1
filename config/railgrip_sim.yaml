# Node settings of railgrip_sim with their defaults (the model parameters are in emu_bo2222bo.yaml):
#   railgrip sim --params config/emu_bo2222bo.yaml --params config/railgrip_sim.yaml
# Floats are written with a decimal point: ROS parameter types are static.
railgrip_sim:
  ros__parameters:
    physics_rate: 10000.0          # [Hz] physics steps per second of sim time (read-only)
    publish_rate: 1000.0           # [Hz] output samples per second of sim time; divides physics_rate (read-only)
    real_time_factor: 1.0          # [-] sim s per wall s; 0.0 = as fast as possible (settable at run time)
    max_torque: 60000.0            # [N·m] commands beyond +-max_torque are clamped (settable)
    command_timeout: 0.5           # [s] of sim time without a valid torque_cmd before the torque ramps to 0; 0.0 = never (settable)
    timeout_ramp_rate: 50000.0     # [N·m/s] rate of that ramp (settable)
    record_path: ""                # bag file the node records itself to; "" = off; an existing file is refused (read-only)
    record_overwrite: false        # let record_path replace an existing file (read-only)
    initial_vehicle_speed: 0.0     # [m/s] v at sim time 0 and after ~/reset (read-only)
    initial_wheel_speed: 0.0       # [rad/s] omega at sim time 0 and after ~/reset (read-only)
    initial_tangential_force: 0.0  # [N] T at sim time 0 and after ~/reset (read-only)
    adhesion_preset: ""            # paper | dry | wet: fills adhesion_force/sliding_force/friction_decay_velocity not given
    stop_time: 0.0                 # [s] stop and finish the bag at this sim time; 0.0 = run until stopped
    lockstep: false                # queue torque_cmd, one per publish period; wait while none is queued (with real_time_factor 0)
    wait_for_command: false        # hold sim time 0 until the first torque_cmd
    scenario_file: ""              # provenance only: the scenario this run follows
    vehicle_file: ""               # YAML with vehicle/drive/track/sensors (a scenario qualifies): the whole vehicle; "" = one axle (read-only)
    per_axle_topics: true          # a vehicle's per-axle Float64/UInt8 topics; false: only its all-axle arrays (read-only)
    array_topics: false            # a vehicle's all-axle arrays axles/<output>, sensors/axles/wheel_speed (read-only)
    contact: ""                    # the single axle's contact law: a scenario `contact:` block as YAML, e.g. "{model: polach, preset: wet, contact_stiffness: 2.08575e13, semi_axes: [0.006, 0.006]}"; "" = lewandowski (read-only)
    realtime_priority: 0           # SCHED_FIFO priority of the loop thread, 1-99 (needs CAP_SYS_NICE); 0 = normal
