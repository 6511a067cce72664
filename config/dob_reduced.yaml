# dob_controller with the reduced nominal model (kpn s + kin)/(Mrn s^2 + (kpn + Brn) s + kin)
# and the paper's experimental figures kpn 100, kin 400, Mrn 2.5, Brn 20 (docs/reference.md
# §4), fQ 7.5 Hz.
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    nominal_model: reduced
    kpn: 100.0             # N s/m
    kin: 400.0             # N/m
    mrn: 2.5               # kg
    brn: 20.0              # N s/m
    q_cutoff_hz: 7.5       # Hz
    axes: [true, true, true]   # x, y, z
    enabled: true
    rate_hz: 500.0
    d_limit: 0.1
    max_command_speed: 0.25
    measurement_timeout_s: 0.1
