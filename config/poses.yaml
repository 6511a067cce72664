# Six named poses of the emulated arm (config/poses.yaml), selected by the `pose` parameter
# (its name or its number 1..6). Pose 1 is the nominal pose where the emulator reproduces
# docs/reference.md §1 exactly; the dynamics of poses 2..6 are relative to it
# (robot_emulator/emulator.py).
# Joint angles in rad (joint_1..joint_6 of robot_emulator/urdf/racer7_like.urdf), TCP (tool0)
# position in m and orientation quaternion (x, y, z, w) in base_link, from the URDF forward
# kinematics; the tool points down (joint_5 = pi/2 - joint_2 - joint_3).
# All are inside the joint limits by > 0.2 rad and away from singularities (smallest singular
# value of the 6x6 Jacobian given as sigma_min).
# Pose 1 sits where the arm has room along x: the fast step of reference §4 (0.1185 m/s along +x)
# needs about 0.3 m. Reach per pose along +-x, +-y, +-z (to the first of min_sigma, the joint
# limits minus their margin and the workspace box, defaults): `python -m robot_emulator.reach`
# prints it; the table is in robot_emulator/reach.py.
# Poses 2..6 agree with pose 1 within 1 dB below 5 Hz and spread above 13 Hz (reference §1.2):
# that bounds how far their link inertia may move from pose 1's (test_emulator_core.py).
poses:
  - name: nominal
    number: 1
    description: "pose 1, nominal: in front, near and high, upper arm about vertical (room along x both ways)"
    joints: [0.000000, -0.060000, -0.260000, 0.000000, 1.890796, 0.000000]
    position: [0.649445, 0.047250, 1.204196]
    orientation: [0.000000000, 0.707106781, 0.000000000, 0.707106781]
    sigma_min: 0.263
  - name: left_high
    number: 2
    description: "left, near and high"
    joints: [0.400000, 0.150000, -0.300000, 0.000000, 1.720796, 0.000000]
    position: [0.728734, 0.359403, 1.104240]
    orientation: [-0.140480431, 0.693011723, 0.140480431, 0.693011723]
    sigma_min: 0.254
  - name: right_high
    number: 3
    description: "right, near and high"
    joints: [-0.400000, 0.100000, -0.300000, 0.000000, 1.770796, 0.000000]
    position: [0.729778, -0.257246, 1.136335]
    orientation: [0.140480431, 0.693011723, -0.140480431, 0.693011723]
    sigma_min: 0.255
  - name: front_low
    number: 4
    description: "front, far reach and low"
    joints: [0.000000, 0.400000, -0.300000, 0.000000, 1.470796, 0.000000]
    position: [0.978689, 0.047250, 0.917032]
    orientation: [0.000000000, 0.707106781, 0.000000000, 0.707106781]
    sigma_min: 0.254
  - name: left_elbow_bent
    number: 5
    description: "left and high, elbow bent"
    joints: [0.200000, 0.200000, -0.650000, 0.000000, 2.020796, 0.000000]
    position: [0.737768, 0.197764, 1.260540]
    orientation: [-0.070592886, 0.703574193, 0.070592886, 0.703574193]
    sigma_min: 0.181
  - name: right_far_low
    number: 6
    description: "right, far and low"
    joints: [-0.200000, 0.350000, -0.250000, 0.000000, 1.470796, 0.000000]
    position: [0.941669, -0.142675, 0.927835]
    orientation: [0.070592886, 0.703574193, -0.070592886, 0.703574193]
    sigma_min: 0.264
