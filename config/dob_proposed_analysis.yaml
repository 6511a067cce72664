# dob_controller, proposed model with the analysis value tau_n = 0.0265 s (table of
# docs/reference.md §2.1, inside the usable range 0.0163..0.0300 s), fQ 7.5 Hz.
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    nominal_model: proposed
    tau_n: 0.0265          # s
    q_cutoff_hz: 7.5       # Hz
    axes: [true, true, true]   # x, y, z
    enabled: true
    rate_hz: 500.0
    d_limit: 0.1
    max_command_speed: 0.25
    measurement_timeout_s: 0.1
