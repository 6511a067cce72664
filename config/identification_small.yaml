# Identification node, small protocol for CI and demos: one pose, x axis, one experiment,
# 1 Hz resolution, 1..50 Hz, 3 measured periods: ~5.5 s of robot time, ~0.6 MB per file.
# This is what bags/identification was recorded with (scripts/record_identification.sh).
# Usage: identification --ros-args --params-file config/identification_small.yaml -p poses:=[1]
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    experiment: multisine
    output_dir: recordings
    file_prefix: ident
    poses: ['1']
    axes: [true, false, false]   # x, y, z: x only
    repetitions: 1
    period_samples: 500       # 1 s period at 500 Hz: 1 Hz resolution
    f_min_hz: 1.0
    f_max_hz: 50.0
    amplitude: 0.02
    n_periods: 3
    settle_s: 0.5
