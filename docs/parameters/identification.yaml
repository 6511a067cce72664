# generated from the identification TABLE by test/unit/test_parameter_docs.py
identification:
  experiment:
    type: string
    default_value: multisine
    description: '''multisine'' (identification) or ''step'' (closed-loop reference step)'
    read_only: true
    validation:
      one_of<>:
      - - multisine
        - step
  output_dir:
    type: string
    default_value: recordings
    description: directory of the MCAP files (created)
    read_only: true
  file_prefix:
    type: string
    default_value: ''
    description: file name prefix; '' means 'ident' (multisine) or 'step_<axis>' (step)
    read_only: true
  emulator_node:
    type: string
    default_value: robot_emulator
    description: node whose parameters (limits, rate, figures) are read and recorded, in this node's
      namespace unless absolute; '' for a real robot
    read_only: true
  wait_timeout_s:
    type: double
    default_value: 30.0
    description: wall time to wait for measurements / the controller / the recorded topics to reach the
      end of a run [s]
    read_only: true
    validation:
      bounds<>:
      - 0.1
      - 3600.0
  poses:
    type: string_array
    default_value:
    - '1'
    - '2'
    - '3'
    - '4'
    - '5'
    - '6'
    description: poses (numbers or names of config/poses.yaml) visited in order
    read_only: true
  axes:
    type: bool_array
    default_value:
    - true
    - true
    - true
    description: 'axes excited at each pose, one boolean each for x, y, z (e.g. [true, false, false]:
      x only)'
    read_only: true
    validation:
      fixed_size<>:
      - 3
  repetitions:
    type: int
    default_value: 5
    description: experiments per pose and axis
    read_only: true
    validation:
      bounds<>:
      - 1
      - 1000
  rate_hz:
    type: double
    default_value: 500.0
    description: interface rate (taken from the emulator when it answers) [Hz]
    read_only: true
    validation:
      bounds<>:
      - 1.0
      - 10000.0
  period_samples:
    type: int
    default_value: 1000
    description: multisine period; resolution rate_hz/period_samples [samples]
    read_only: true
    validation:
      bounds<>:
      - 4
      - 1000000
  f_min_hz:
    type: double
    default_value: 0.5
    description: lowest excited line [Hz]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 5000.0
  f_max_hz:
    type: double
    default_value: 50.0
    description: highest excited line [Hz]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 5000.0
  amplitude:
    type: double
    default_value: 0.02
    description: multisine peak (see amplitude_kind) [m/s or m]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 10.0
  amplitude_kind:
    type: string
    default_value: velocity
    description: '''velocity'' (peak command velocity, m/s), ''position'' (peak excursion, m) or ''line''
      (per-line velocity amplitude, m/s)'
    read_only: true
    validation:
      one_of<>:
      - - velocity
        - position
        - line
  n_periods:
    type: int
    default_value: 3
    description: measured periods per experiment
    read_only: true
    validation:
      bounds<>:
      - 1
      - 10000
  transient_periods:
    type: int
    default_value: 1
    description: faded-in periods before them (discarded)
    read_only: true
    validation:
      bounds<>:
      - 0
      - 100
  fadeout_periods:
    type: int
    default_value: 1
    description: faded-out periods after them
    read_only: true
    validation:
      bounds<>:
      - 0
      - 100
  drift_velocity:
    type: double
    default_value: 0.0
    description: constant velocity under the multisine (keeps friction one-signed; the run is centred
      on the pose) [m/s]
    read_only: true
    validation:
      bounds<>:
      - -1.0
      - 1.0
  drift_alternate:
    type: bool
    default_value: true
    description: even repetitions drift the other way (-drift_velocity), so that direction-dependent
      effects average out
    read_only: true
  move_speed:
    type: double
    default_value: 0.1
    description: peak TCP speed of the moves between poses [m/s]
    read_only: true
    validation:
      bounds<>:
      - 0.0001
      - 10.0
  move_rot_speed:
    type: double
    default_value: 0.5
    description: peak rotation speed of the moves [rad/s]
    read_only: true
    validation:
      bounds<>:
      - 0.0001
      - 10.0
  settle_s:
    type: double
    default_value: 1.0
    description: hold time before each excitation [s]
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 3600.0
  max_speed:
    type: double
    default_value: 1.0
    description: speed limit used when no emulator answers [m/s]
    read_only: true
    validation:
      bounds<>:
      - 0.0001
      - 100.0
  workspace_min:
    type: double_array
    default_value:
    - 0.3
    - -0.7
    - 0.3
    description: workspace box, low corner (no emulator) [m]
    read_only: true
    validation:
      fixed_size<>:
      - 3
  workspace_max:
    type: double_array
    default_value:
    - 1.35
    - 0.7
    - 1.4
    description: workspace box, high corner (no emulator) [m]
    read_only: true
    validation:
      fixed_size<>:
      - 3
  frame_id:
    type: string
    default_value: base_link
    description: frame of the pose commands
    read_only: true
  step_direction:
    type: double_array
    default_value:
    - 1.0
    - 0.0
    - 0.0
    description: 'step: axis of the reference step as a unit vector: [1.0, 0.0, 0.0] x, [0.0, 1.0, 0.0]
      y, [0.0, 0.0, 1.0] z (the other way: a negative step_velocity)'
    read_only: true
    validation:
      fixed_size<>:
      - 3
  step_velocity:
    type: double
    default_value: 0.0393
    description: 'step: reference velocity after the step [m/s]'
    read_only: true
    validation:
      bounds<>:
      - -10.0
      - 10.0
  step_time_s:
    type: double
    default_value: 2.0
    description: 'step: time of the step [s]'
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 1000000.0
  duration_s:
    type: double
    default_value: 6.0
    description: 'step: the run ends after this time [s]'
    read_only: true
    validation:
      bounds<>:
      - 0.0
      - 1000000.0
  controller_node:
    type: string
    default_value: dob_controller
    description: 'step: node whose parameters are recorded, in this node''s namespace unless absolute'
    read_only: true
