# Identification node: the full multisine protocol of docs/reference.md §3 (six poses, x/y/z, five
# experiments each) with a 0.5 Hz resolution, 0.5..50 Hz, 0.02 m/s peak multisine.
# 90 experiments of ~10.5 s of robot time each (~16 min; in lockstep on the emulator roughly
# 2-5x faster than real time). On the emulator, whose pose is fixed at its start, run one
# emulator per pose with poses:=[N] (scripts/record_identification.sh does this).
# Usage: identification --ros-args --params-file config/identification.yaml
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    experiment: multisine
    output_dir: recordings
    file_prefix: ident
    poses: ['1', '2', '3', '4', '5', '6']
    axes: [true, true, true]   # x, y, z
    repetitions: 5
    period_samples: 1000      # 2 s period at 500 Hz: 0.5 Hz resolution
    f_min_hz: 0.5
    f_max_hz: 50.0
    amplitude: 0.02           # peak command velocity, m/s
    amplitude_kind: velocity
    n_periods: 3
    transient_periods: 1
    fadeout_periods: 1
    drift_velocity: 0.0       # > 0 on a robot with friction: see identification_realistic.yaml
    drift_alternate: true
    move_speed: 0.1           # m/s
    settle_s: 1.0
