# dob_controller with the full-order nominal model R = Rc Rd/(1 + Rc Rd) (the figures of
# docs/reference.md §1).
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    nominal_model: full
    full_kp: 2000.0        # N s/m
    full_ki: 40000.0       # N/m
    full_m1: 88.889        # kg
    full_b1: 222.42        # N s/m
    full_m2: 22.231        # kg
    full_b2: 722.47        # N s/m
    full_k: 222310.0       # N/m
    q_cutoff_hz: 15.0      # Hz
    rate_hz: 500.0
    d_limit: 0.1
    max_command_speed: 0.25
