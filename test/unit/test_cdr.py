"""
The hot path's hand-written CDR (`dob_control.ros.cdr`) against rclpy's own serialization.

rclpy's ``serialize_message`` / ``deserialize_message`` (the middleware's type support) are
the independent reference: every frame id length (each alignment of the doubles), stamps
and values, both directions. Padding bytes are the only difference allowed: rclpy leaves
them uninitialised, ours are zero.
"""
import math
import struct

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.serialization import deserialize_message, serialize_message

from dob_control.ros import cdr

RNG = np.random.default_rng(7)


def _pose(frame, stamp_ns, values):
    m = PoseStamped()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    p, q = m.pose.position, m.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = values
    return m


def _twist(frame, stamp_ns, values):
    m = TwistStamped()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    lin, ang = m.twist.linear, m.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = values
    return m


def _same_but_padding(ours: bytes, theirs: bytes, frame: str):
    assert len(ours) == len(theirs)
    text_end = 16 + len(frame.encode()) + 1
    start = 4 + ((text_end - 4 + 7) & ~7)        # the doubles begin here
    assert ours[:text_end] == theirs[:text_end] and ours[start:] == theirs[start:]
    assert set(ours[text_end:start]) <= {0}


@pytest.mark.parametrize('frame', ['', 'a', 'base', 'base_link', 'world_frame_7', 'é' * 5])
@pytest.mark.parametrize('layout, make, n', [(cdr.POSE, _pose, 7), (cdr.TWIST, _twist, 6)])
def test_encode_and_decode_agree_with_rclpy(frame, layout, make, n):
    for _ in range(5):
        stamp = int(RNG.integers(0, 2 ** 31 - 1)) * 1_000_000_000 + int(RNG.integers(0, 10 ** 9))
        values = tuple(float(x) for x in RNG.normal(0, 3, n))
        theirs = serialize_message(make(frame, stamp, values))
        ours = cdr.StampedLayout(frame, layout).encode(stamp, values)
        _same_but_padding(ours, theirs, frame)
        assert cdr.decode(theirs, layout) == (frame, stamp, values)
        back = deserialize_message(ours, PoseStamped if layout is cdr.POSE else TwistStamped)
        assert serialize_message(back)[-8 * n:] == theirs[-8 * n:]


def test_non_finite_values_and_numpy_floats_pass_through():
    layout = cdr.StampedLayout('base_link', cdr.POSE)
    values = (np.float64(0.1), math.nan, math.inf, -math.inf, -0.0, 1e-300, 1.0)
    frame, stamp, got = cdr.decode(layout.encode(5, values), cdr.POSE)
    assert stamp == 5 and frame == 'base_link'
    assert struct.pack('<7d', *got) == struct.pack('<7d', *values)   # bit for bit


def test_decode_refuses_what_is_not_such_a_message():
    good = cdr.StampedLayout('base_link', cdr.POSE).encode(1, (0.0,) * 7)
    bad = {
        'empty': b'',
        'short': good[:40],
        'big endian': b'\x00\x00\x00\x00' + good[4:],
        'frame past the end': good[:12] + struct.pack('<I', 10 ** 6) + good[16:],
        'no NUL': good[:25] + b'x' + good[26:],
        'zero length': good[:12] + struct.pack('<I', 0) + good[16:],
    }
    for what, data in bad.items():
        with pytest.raises(ValueError):
            cdr.decode(data, cdr.POSE)
        print(what, 'refused')
    with pytest.raises(ValueError, match='too short'):   # a TwistStamped is not a PoseStamped
        cdr.decode(cdr.StampedLayout('base_link', cdr.TWIST).encode(1, (0.0,) * 6), cdr.POSE)
