# robot_emulator in lockstep with the linear preset at pose 1: exactly docs/reference.md §1
# on every axis, for identification checks and tests.
#   ros2 run dob_control robot_emulator --ros-args --params-file config/emulator_lockstep_linear.yaml
/**:                      # any node name and namespace (-r __ns:=/arm1)
  ros__parameters:
    lockstep: true
    preset: linear
    pose: nominal
    lockstep_timeout_s: 0.0   # s; 0: wait for every answer (a run independent of the load)
    fault_reaction: reject
