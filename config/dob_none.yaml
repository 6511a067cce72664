# dob_controller without observer: Vi = Vr (the "No DOB" baseline of docs/reference.md §4).
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    nominal_model: none
    q_cutoff_hz: 7.5       # Hz (used only to fade an estimate out when switching to none)
    rate_hz: 500.0
    max_command_speed: 0.25
    measurement_timeout_s: 0.1
