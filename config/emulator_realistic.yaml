# robot_emulator in real time with every effect of docs/reference.md §1.2 on (the defaults,
# written out).
#   ros2 run dob_control robot_emulator --ros-args --params-file config/emulator_realistic.yaml
# Units in the names; see robot_emulator/parameters.py (TABLE) or robot_emulator --help for
# each description and range.
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    rate_hz: 500.0              # read-only
    delay_s: 0.003              # read-only
    lockstep: false             # read-only
    preset: realistic           # read-only: sets the defaults of the switches below
    pose: nominal               # read-only: name or 1..6 from config/poses.yaml
    seed: 0                     # read-only
    kp: 2000.0
    ki: 40000.0
    m1: 88.889
    b1: 222.42
    m2: 22.231                  # at pose 1; scaled by the operational-space inertia
    b2: 722.47
    k_spring: 222310.0          # at pose 1; scaled by the joint stiffness through J
    friction: true
    cogging: true
    coupling: true
    disturbance: true
    noise: true
    quantisation: true
    velocity_filter: true
    pose_tracking: true
    friction_coulomb_nm: [12.0, 12.0, 6.0, 1.5, 1.5, 0.8]
    friction_static_nm: [15.0, 15.0, 7.5, 1.9, 1.9, 1.0]
    friction_stribeck_rad_s: 0.02
    friction_viscous_nms: [20.0, 20.0, 10.0, 1.0, 1.0, 0.5]
    cogging_nm: [1.2, 1.2, 0.8, 0.12, 0.12, 0.05]
    gear_ripple_nm: [2.5, 2.5, 1.2, 0.2, 0.2, 0.1]
    gear_ripple_per_motor_rev: 1
    disturbance_amplitude_m_s: 0.0003
    disturbance_frequency_hz: 0.4
    noise_position_m: 1.0e-7
    quantisation_m: 1.0e-7
    velocity_filter_hz: 150.0
    max_speed: 1.0
    workspace_min: [0.45, -0.7, 0.4]
    workspace_max: [1.25, 0.7, 1.45]
    fault_reaction: reject
    command_timeout_s: 0.1
