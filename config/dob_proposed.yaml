# dob_controller with the proposed first-order nominal model Pn = 1/(tau_n s + 1)
# (docs/reference.md §2), tau_n from the paper's experimental reduced figures by the
# reference's rule (§2) tau_n = Brn/kin = 20/400 = 0.05 s. Q-filter cut-off fQ 7.5 Hz (the paper's slow-motion comparison).
# Usage: ros2 run dob_control dob_controller --ros-args --params-file config/dob_proposed.yaml
# Note: the paper's experimental tau_n values (2.25..3.18) are not on the same scale as its
# analysis values (0.0163..0.0300 s); 0.05 s here follows from the experimental kin/Brn.
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    nominal_model: proposed
    tau_n: 0.05            # s
    q_cutoff_hz: 7.5       # Hz
    axes: [true, true, true]   # x, y, z
    enabled: true
    rate_hz: 500.0         # Hz, must equal the robot's rate_hz
    d_limit: 0.1           # m/s
    max_command_speed: 0.25  # m/s, below the emulator's max_speed (1.0 m/s)
    measurement_timeout_s: 0.1  # s
