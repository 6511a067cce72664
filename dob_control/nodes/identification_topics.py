"""The `identification` node's topics and the settings it records (names only, no ROS)."""

TOPICS_ROBOT = ('/robot/pose', '/robot/velocity', '/robot/joint_states', '/diagnostics')
"""What a multisine run records of the robot (relative to the namespace but /diagnostics)."""
EVENTS_TOPIC = '/identification/events'
"""The node's own events (JSON strings), recorded with the run."""
GLOBAL_TOPICS = ('/diagnostics',)
"""Topics that stay global under a namespace."""
CONTROLLER_SETTINGS = ('nominal_model', 'tau_n', 'q_cutoff_hz', 'kpn', 'kin', 'mrn', 'brn',
                       'enabled', 'axes', 'reference_timeout_s')
"""Controller parameters also written as ``controller_<name>`` keys of a step recording."""
EMULATOR_SETTINGS = ('preset', 'pose', 'seed', 'lockstep', 'rate_hz', 'delay_s', 'kp', 'ki',
                     'm1', 'b1', 'm2', 'b2', 'k_spring')
"""Emulator parameters also written as ``emulator_<name>`` keys of every recording."""


def stamp_ns(msg) -> int:
    """Return the header stamp of `msg` in ns."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
