# Six named poses of the emulated arm (config/poses.yaml), selected by the `pose` parameter
# (its name or its number 1..6). Pose 1 is the nominal pose where the emulator reproduces
# SPEC 1 exactly. Joint angles in rad (joint_1..joint_6 of robot_emulator/urdf/racer7_like.urdf),
# TCP (tool0) position in m and orientation quaternion (x, y, z, w) in base_link, from the
# URDF forward kinematics; the tool points down (joint_5 = pi/2 - joint_2 - joint_3).
# All are inside the joint limits by > 0.2 rad and away from singularities
# (smallest singular value of the 6x6 Jacobian given as sigma_min).
poses:
  - name: nominal
    number: 1
    description: "pose 1, nominal: in front, forearm about horizontal"
    joints: [0.000000, 0.300000, -0.350000, 0.000000, 1.620796, 0.000000]
    position: [0.912143, 0.047250, 1.026426]
    orientation: [0.000000000, 0.707106781, 0.000000000, 0.707106781]
    sigma_min: 0.244
  - name: left_high
    number: 2
    description: "left, near and high, elbow open"
    joints: [0.550000, 0.100000, -0.300000, 0.000000, 1.770796, 0.000000]
    position: [0.633747, 0.443977, 1.136335]
    orientation: [-0.192012681, 0.680537384, 0.192012681, 0.680537384]
    sigma_min: 0.255
  - name: right_high
    number: 3
    description: "right, near and high"
    joints: [-0.500000, 0.150000, -0.330000, 0.000000, 1.750796, 0.000000]
    position: [0.729636, -0.344761, 1.121348]
    orientation: [0.174941017, 0.685124544, -0.174941017, 0.685124544]
    sigma_min: 0.248
  - name: front_low
    number: 4
    description: "front, far reach and low"
    joints: [0.000000, 0.650000, -0.500000, 0.000000, 1.420796, 0.000000]
    position: [1.106714, 0.047250, 0.813329]
    orientation: [0.000000000, 0.707106781, 0.000000000, 0.707106781]
    sigma_min: 0.213
  - name: left_elbow_bent
    number: 5
    description: "left, elbow bent"
    joints: [0.200000, 0.500000, -0.700000, 0.000000, 1.770796, 0.000000]
    position: [0.967044, 0.244240, 1.067060]
    orientation: [-0.070592886, 0.703574193, 0.070592886, 0.703574193]
    sigma_min: 0.170
  - name: right_far_low
    number: 6
    description: "right, far and low, elbow bent"
    joints: [-0.300000, 0.900000, -0.700000, 0.000000, 1.370796, 0.000000]
    position: [1.170916, -0.312748, 0.680425]
    orientation: [0.105668717, 0.699166734, -0.105668717, 0.699166734]
    sigma_min: 0.169
