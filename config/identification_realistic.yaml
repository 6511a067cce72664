# Identification node against a robot with friction (the realistic emulator, or a real arm):
# pose 1, x axis, four experiments (two in each direction) of a 1 Hz-resolution 1..50 Hz
# multisine of 0.02 m/s peak riding on a 0.04 m/s drift (twice the peak: the TCP never
# reverses, so the joints the axis moves keep their direction and Coulomb friction is a
# constant force on them; the wrist joint 5 turns slowly, near the friction model's
# smoothing speed, and stays a small nonlinearity), each run centred on the pose (about
# +-0.08 m of travel).
# This is what bags/identification/realistic_* were recorded with
# (scripts/record_identification.sh).
# Usage: identification --ros-args --params-file config/identification_realistic.yaml
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    experiment: multisine
    output_dir: recordings
    file_prefix: realistic
    poses: ['1']
    axes: [true, false, false]   # x, y, z: x only
    repetitions: 4
    period_samples: 500       # 1 s period at 500 Hz: 1 Hz resolution
    f_min_hz: 1.0
    f_max_hz: 50.0
    amplitude: 0.02           # peak multisine command velocity, m/s
    n_periods: 3
    transient_periods: 1
    fadeout_periods: 1
    drift_velocity: 0.04      # m/s
    drift_alternate: true
    settle_s: 0.5
